#!/usr/bin/env bash
# Three simulated hosts (scripts/netns/three-hosts.sh): host 1 sends a 1.6 MB LCM message and a
# 50,000 x 4 sample set over udpm ttl=1; hosts 2 and 3 each verify both bit for bit.
# Usage: three_hosts_test.sh BUS_PROBE
set -euo pipefail
probe="$1"
repo="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/../.." && pwd)"

# ip netns add needs real root (it mounts under /run/netns).
[[ "$(id -u)" -eq 0 ]] || { echo "needs root for ip netns: skipped"; exit 77; }
"$repo/scripts/netns/private-net.sh" true >/dev/null 2>&1 || { echo "cannot make a network namespace here: skipped"; exit 77; }

url='udpm://239.255.76.67:7667?ttl=1&recv_buf_size=4194304'
exec "$repo/scripts/netns/three-hosts.sh" -n 3 bash -c '
  probe="$1"
  url="$2"
  "$DEMPREF_ON_HOST" 2 "$probe" recv --url "$url" --id host2 --timeout-ms 30000 &
  r2=$!
  "$DEMPREF_ON_HOST" 3 "$probe" recv --url "$url" --id host3 --timeout-ms 30000 &
  r3=$!
  s=0; "$DEMPREF_ON_HOST" 1 "$probe" send --url "$url" --expect 2 --timeout-ms 30000 || s=$?
  a=0; wait "$r2" || a=$?
  b=0; wait "$r3" || b=$?
  echo "sender $s, host2 $a, host3 $b"
  [[ $s -eq 0 && $a -eq 0 && $b -eq 0 ]]
' three-hosts-test "$probe" "$url"
