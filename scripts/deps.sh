#!/usr/bin/env bash
# Installs the Debian 12 packages tensorcal builds, tests, fuzzes, reports and
# demonstrates with, if missing. Proven on a pristine root: scripts/fresh-root.sh.
set -euo pipefail
packages=(
  # the build
  cmake ninja-build g++ pkg-config git ccache
  libeigen3-dev libceres-dev libgoogle-glog-dev
  nlohmann-json3-dev libtomlplusplus-dev libcli11-dev libspdlog-dev
  libpcre2-dev libmodbus-dev libusb-1.0-0-dev libsystemd-dev zlib1g-dev
  # the tests and benches
  libgtest-dev libgmock-dev libbenchmark-dev libpng-dev clang-format
  socat libumockdev-dev umockdev systemd
  # the NetCDF-CF survey output (its tests read the files back with python3-netcdf4)
  libnetcdf-dev
  # the gpsd GNSS driver (libgps), and its tests: a real gpsd fed by gpsfake
  libgps-dev gpsd gpsd-clients python3-gps
  # the MQTT output's tests: a real broker, and a CA made by openssl
  libmosquitto-dev mosquitto mosquitto-clients openssl
  # the fuzz targets (libFuzzer is in clang's runtime, a mere recommend of clang)
  clang libclang-rt-14-dev
  # the targets file's test reads it back as QGIS would, with GDAL's ogrinfo
  gdal-bin
  # the report, and its screenshot test
  gnuplot-nox fonts-dejavu-core chromium
  # the operator's web console (tensorcal console; docs/console.md) and its tests
  libcpp-httplib-dev
  # the Python client and its tests (and its wheel, which the Debian package holds)
  python3-pytest python3-numpy python3-pandas python3-netcdf4 python3-pip python3-setuptools
  python3-wheel
  # the manual pages' test (man --warnings), and the Debian package: CPack's
  # dpkg-shlibdeps and file, then lintian
  man-db groff-base dpkg-dev file lintian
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
