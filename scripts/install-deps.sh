#!/usr/bin/env bash
# Installs every Debian package sparsecap builds, tests and cross-compiles with. Run as root on
# Debian 12 (bookworm). Idempotent; safe to run again.
set -euo pipefail

if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps.sh: run as root (apt-get needs it)" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive

# Target architectures of the board builds, through Debian multiarch.
dpkg --add-architecture arm64
dpkg --add-architecture armhf
apt-get -o DPkg::Lock::Timeout=600 update -qq

host_packages=(
  cmake ninja-build g++ clang libclang-rt-14-dev pkg-config
  libeigen3-dev libnanoflann-dev libxxhash-dev nlohmann-json3-dev doctest-dev libcli11-dev libserialport-dev
  liblo-dev liblo-tools libtomlplusplus-dev
  g++-aarch64-linux-gnu g++-arm-linux-gnueabihf qemu-user
  valgrind python3 clang-format-14 git
  libcpp-httplib-dev chromium
)
# liblo-dev cannot be installed for two architectures at once: a cross build takes the host's
# (architecture-independent) liblo headers and the target's liblo7 library.
target_packages=(libserialport-dev:arm64 libserialport-dev:armhf liblo7:arm64 liblo7:armhf
                 libtomlplusplus-dev:arm64 libtomlplusplus-dev:armhf)

apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends "${host_packages[@]}" "${target_packages[@]}" >/dev/null
# node and npm for the console's browser test (tests/browser: playwright-core, driving the
# chromium above; never a downloaded browser). A machine with its own node (which brings npm)
# keeps it.
if ! command -v npm >/dev/null; then
  apt-get -o DPkg::Lock::Timeout=600 install -y -qq --no-install-recommends nodejs npm >/dev/null
fi
(cd "$(dirname "$0")/../tests/browser" && npm ci --no-audit --no-fund >/dev/null)
echo "install-deps.sh: packages installed"
