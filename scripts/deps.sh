#!/usr/bin/env bash
# Installs the Debian 12 packages tensorcal builds and tests with, if missing.
set -euo pipefail
packages=(
  cmake ninja-build g++ pkg-config clang-format
  libeigen3-dev libceres-dev libgoogle-glog-dev
  nlohmann-json3-dev libtomlplusplus-dev libcli11-dev libspdlog-dev
  libgtest-dev libgmock-dev libbenchmark-dev libpng-dev libpcre2-dev
  libmodbus-dev socat libusb-1.0-0-dev libumockdev-dev umockdev zlib1g-dev
  libmosquitto-dev mosquitto mosquitto-clients openssl
  gnuplot-nox fonts-dejavu-core chromium
)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "deps: installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
