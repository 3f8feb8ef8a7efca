#!/usr/bin/env bash
# Installs into a scratch DESTDIR and checks that every file is in place and
# that systemd accepts the unit (systemd-analyze prints nothing for a clean one).
set -euo pipefail
build=$1
dest=$(mktemp -d)
trap 'rm -rf "$dest"' EXIT
DESTDIR=$dest cmake --install "$build" >/dev/null
prefix=$(sed -n 's/^CMAKE_INSTALL_PREFIX:PATH=//p' "$build/CMakeCache.txt")
for f in bin/tensorcal sbin/tensorcald lib/systemd/system/tensorcald.service \
         lib/udev/rules.d/60-tensorcal.rules lib/sysusers.d/tensorcal.conf \
         lib/tmpfiles.d/tensorcal.conf etc/tensorcal/tensorcal.toml; do
  [[ -e "$dest$prefix/$f" ]] || { echo "not installed: $f"; exit 1; }
done
"$dest$prefix/sbin/tensorcald" --check-config "$dest$prefix/etc/tensorcal/tensorcal.toml" >/dev/null
if command -v systemd-analyze >/dev/null; then
  unit=$dest/tensorcald.service
  sed "s|$prefix/sbin/tensorcald|$dest$prefix/sbin/tensorcald|" \
    "$dest$prefix/lib/systemd/system/tensorcald.service" > "$unit"
  out=$(systemd-analyze verify "$unit" 2>&1 || true)
  if [[ -n "$out" ]]; then echo "systemd-analyze verify: $out"; exit 1; fi
fi
echo "install ok"
