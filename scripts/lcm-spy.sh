#!/usr/bin/env bash
# lcm-spy.sh [--check] [--jar TYPES.jar] [--url URL] [-- SPY ARGS...]
#
# Starts lcm-spy (a GUI) with Java 17 and the project's types jar, so dempref_lcm messages are
# decoded: java -cp lcm.jar:jchart2d.jar:TYPES.jar lcm.spy.Spy --lcm-url=URL. (Debian's lcm-spy
# wrapper passes -Xincgc, which Java 17 rejects.)
#
#   --jar   the types jar; default $DEMPREF_LCMTYPES_JAR, else the newest build*/lcmtypes/dempref_lcmtypes.jar
#   --url   LCM URL; default $LCM_DEFAULT_URL, else LCM's default udpm
#   --check only verify: lcm.spy.Spy starts on this java (headless --help), jchart2d.jar has its
#           classes, and every type of lcmtypes/*.lcm loads from the jar (lcm.util.ClassDiscoverer,
#           what lcm-spy itself uses to find types)
#
# lcm-spy must run in the same network namespace as the session it watches: udpm traffic exists only
# inside the namespace of private-net.sh / three-hosts.sh. Run it there, e.g.
#   scripts/netns/private-net.sh bash -c 'coordinator ... & scripts/lcm-spy.sh'
#   "$DEMPREF_ON_HOST" 1 scripts/lcm-spy.sh            (inside a three-hosts.sh run)
#   nsenter --net=/proc/PID/ns/net env DEMPREF_NETNS="$(readlink /proc/PID/ns/net)" scripts/lcm-spy.sh
# (the X display works through its socket file /tmp/.X11-unix, not the abstract one). A udpm URL
# outside such a namespace is refused; tcpq://127.0.0.1:PORT works wherever that hub is reachable.
set -euo pipefail
here="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")" && pwd)"
repo="$(cd "$here/.." && pwd)"
# shellcheck source=netns/common.sh
source "$here/netns/common.sh"

check=0
jar="${DEMPREF_LCMTYPES_JAR:-}"
url="${LCM_DEFAULT_URL:-}"
spy_args=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --check) check=1; shift ;;
    --jar) [[ $# -ge 2 ]] || dempref_die "--jar needs a file"; jar="$2"; shift 2 ;;
    --url) [[ $# -ge 2 ]] || dempref_die "--url needs a URL"; url="$2"; shift 2 ;;
    -h|--help) dempref_usage "${BASH_SOURCE[0]}"; exit 0 ;;
    --) shift; spy_args=("$@"); break ;;
    *) dempref_die "unknown argument '$1' (see --help)" ;;
  esac
done

# Java 17 where Debian puts it, else whatever java is on PATH (it must be >= 11).
java_bin="${JAVA:-}"
if [[ -z "$java_bin" ]]; then
  for candidate in /usr/lib/jvm/java-17-openjdk-*/bin/java; do
    [[ -x "$candidate" ]] && java_bin="$candidate" && break
  done
fi
[[ -n "$java_bin" ]] || java_bin="$(command -v java || true)"
[[ -n "$java_bin" && -x "$java_bin" ]] || dempref_die "no java found: install default-jdk-headless (Java 17)"
java_major="$("$java_bin" -version 2>&1 | sed -n 's/.*version "\([0-9]*\).*/\1/p' | head -1)"
[[ "$java_major" =~ ^[0-9]+$ && "$java_major" -ge 11 ]] || dempref_die "$java_bin is Java '$java_major'; need 11 or later (17 is tested)"

lcm_jar="$(pkg-config --variable=classpath lcm-java 2>/dev/null || true)"
[[ -n "$lcm_jar" ]] || lcm_jar=/usr/share/java/lcm.jar
[[ -f "$lcm_jar" ]] || dempref_die "lcm.jar not found ($lcm_jar): install liblcm-java"
jchart_jar=/usr/share/java/jchart2d.jar
[[ -f "$jchart_jar" ]] || dempref_die "$jchart_jar not found: install libjchart2d-java"
if [[ -z "$jar" ]]; then
  jar="$(ls -t "$repo"/build*/lcmtypes/dempref_lcmtypes.jar 2>/dev/null | head -1 || true)"
fi
[[ -n "$jar" && -f "$jar" ]] || dempref_die "types jar not found ('$jar'): build target dempref_lcmtypes_jar or pass --jar"
classpath="$lcm_jar:$jchart_jar:$jar"

if [[ "$check" -eq 1 ]]; then
  unzip_list() { "$(dirname "$java_bin")/jar" tf "$1" 2>/dev/null || unzip -Z1 "$1"; }
  unzip_list "$lcm_jar" | grep -qx 'lcm/spy/Spy.class' || dempref_die "$lcm_jar has no lcm/spy/Spy.class"
  unzip_list "$jchart_jar" | grep -q 'info/monitorenter/gui/chart/Chart2D.class' || dempref_die "$jchart_jar has no Chart2D class"
  # Spy's main runs on this JVM with these options (the reason this script exists: -Xincgc).
  usage="$(cd / && "$java_bin" -Djava.awt.headless=true -cp "$classpath" lcm.spy.Spy --help 2>&1 || true)"
  grep -q 'usage: lcm-spy' <<< "$usage" || dempref_die "lcm.spy.Spy does not start with $java_bin: $usage"
  found="$(cd / && "$java_bin" -cp "$classpath" lcm.util.ClassDiscoverer 2>/dev/null | awk '{print $2, $3}')"
  missing=0
  count=0
  for lcm_file in "$repo"/lcmtypes/*.lcm; do
    package="$(sed -n 's/^[[:space:]]*package[[:space:]]\{1,\}\([A-Za-z0-9_.]*\)[[:space:]]*;.*/\1/p' "$lcm_file" | head -1)"
    for type in $(sed -n 's/^[[:space:]]*struct[[:space:]]\{1,\}\([A-Za-z0-9_]*\).*/\1/p' "$lcm_file"); do
      count=$((count + 1))
      if ! grep -qx "class $package.$type" <<< "$found"; then
        echo "lcm-spy.sh: $package.$type (from $lcm_file) does not load from $jar" >&2
        missing=$((missing + 1))
      fi
    done
  done
  [[ "$count" -gt 0 ]] || dempref_die "no struct found in $repo/lcmtypes/*.lcm"
  [[ "$missing" -eq 0 ]] || exit 1
  echo "lcm-spy.sh: OK: java $java_major, $count types load from $jar"
  exit 0
fi

effective_url="${url:-udpm://239.255.76.67:7667?ttl=0}"
if [[ "$effective_url" == udpm://* ]] && ! dempref_in_private_netns; then
  dempref_die "udpm ($effective_url) only inside a private namespace: see --help for how to run lcm-spy in the session's namespace"
fi
if [[ "$effective_url" == tcpq://* && ! "$effective_url" =~ ^tcpq://(127\.0\.0\.1|localhost)(:|/|$) ]]; then
  dempref_die "tcpq only on 127.0.0.1 ($effective_url)"
fi
exec "$java_bin" -cp "$classpath" lcm.spy.Spy --lcm-url="$effective_url" "${spy_args[@]}"
