#!/usr/bin/env bash
# The one list of Debian 12 packages this project needs. Idempotent: installs only what is missing.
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
  # tests and benchmarks
  libgtest-dev libgmock-dev libbenchmark-dev clang-format
  # private network namespaces for the multiprocess tests and the launcher
  iproute2 util-linux procps
)

missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi
echo "install-deps: installing ${missing[*]}"
SUDO=""
[ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
