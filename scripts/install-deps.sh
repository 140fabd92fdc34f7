#!/usr/bin/env bash
# The one list of Debian 12 packages this project needs, then the web page's npm packages (from
# their lockfile). Idempotent: installs only what is missing.
set -euo pipefail

PACKAGES=(
  # toolchain
  build-essential cmake pkg-config ninja-build git
  # message bus (C++ library, lcm-gen, Java classes for lcm-spy and TCPService)
  liblcm-dev liblcm-bin liblcm-java libglib2.0-dev default-jdk-headless libjchart2d-java
  # maths and optimisation
  libeigen3-dev libnlopt-cxx-dev libnlopt-dev coinor-libipopt-dev
  # physics engines
  libmujoco-dev libqhull-dev libbox2d-dev
  # command line, JSON, logging, hashing (XXH3 sample-set checksums)
  libcli11-dev nlohmann-json3-dev libspdlog-dev libfmt-dev libxxhash-dev
  # message authentication (HMAC-SHA512-256 over every LCM message, bus/auth.hpp)
  libsodium-dev
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev clang-format
  # sanitizer builds and libFuzzer (scripts/sanitize.sh, scripts/fuzz.sh): clang, its runtimes
  # (libclang_rt.asan/tsan/ubsan/fuzzer), llvm-symbolizer for the stack traces
  clang libclang-rt-dev llvm
  # private network namespaces for the multiprocess tests and the launcher
  iproute2 util-linux procps
  # the fault tests: random and total packet loss inside the simulated hosts (nft, input hook)
  nftables
  # dempref-web: HTTP + server-sent events; the page's npm packages (npm ci); the browser of its tests
  libcpp-httplib-dev nodejs chromium
  # dempref reproduce: the figures (matplotlib)
  python3-matplotlib
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
else
  echo "install-deps: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi

# The web page's npm packages (three, sortablejs; playwright-core for its tests), exactly as
# interface/web/package-lock.json pins them; skipped while node_modules matches the lockfile.
web="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/interface/web"
stamp="$web/node_modules/.dempref-lock.sha256"
want="$(sha256sum "$web/package-lock.json" | cut -d' ' -f1)"
if [ "$(cat "$stamp" 2>/dev/null)" = "$want" ]; then
  echo "install-deps: the page's npm packages match package-lock.json"
else
  command -v npm >/dev/null || { echo "install-deps: npm not found (Node.js 20 with npm is needed for the web page)" >&2; exit 2; }
  echo "install-deps: npm ci in $web"
  (cd "$web" && npm ci --no-audit --no-fund --loglevel=error)
  echo "$want" >"$stamp"
fi
