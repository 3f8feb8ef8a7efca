#!/usr/bin/env bash
# Builds the Debian package dist/tensorcal_<version>_<arch>.deb from build/,
# scripts/build.sh's tree, with CPack: what `cmake --install` installs is what
# the package holds (packaging/, docs/packaging.md). Depends are computed by
# dpkg-shlibdeps. Then lintian checks it and any error (E:) fails this script.
#
#   bash scripts/package.sh
set -euo pipefail
cd "$(dirname "$0")/.."
[[ -f build/CMakeCache.txt ]] || bash scripts/build.sh
# The package installs under /usr; the unit's ExecStart comes from the prefix.
cmake -S . -B build -DCMAKE_INSTALL_PREFIX=/usr >/dev/null
cmake --build build --parallel "$(nproc)" \
  --target tensorcal tensorcald man python_wheel debian_changelog
rm -rf build/cpack
cpack --config build/CPackConfig.cmake -B build/cpack >build/cpack.log 2>&1 ||
  { cat build/cpack.log >&2; exit 1; }
debs=(build/cpack/tensorcal_*.deb)
[[ -f ${debs[0]} ]] || { echo "package: cpack made no .deb (build/cpack.log)" >&2; exit 1; }
mkdir -p dist
rm -f dist/tensorcal_*.deb
cp "${debs[0]}" dist/
deb=dist/$(basename "${debs[0]}")
echo "package: $deb ($(du -h "$deb" | cut -f1))"
dpkg-deb --field "$deb" Depends
if command -v lintian >/dev/null; then
  # CI runs as root, which lintian refuses without --allow-root.
  lintian --allow-root "$deb" | tee build/lintian.log
  ! grep -q '^E:' build/lintian.log || { echo "package: lintian reports errors" >&2; exit 1; }
fi
