#!/usr/bin/env bash
# Installs into a scratch DESTDIR and checks that every file is in place, that
# the unit reads the config where it was installed (/etc/tensorcal, systemd's
# ConfigurationDirectory=, whatever the prefix), that an operator's config
# survives a reinstall, and that systemd accepts the unit (systemd-analyze
# prints nothing for a clean one).
set -euo pipefail
build=$1
dest=$(mktemp -d)
trap 'rm -rf "$dest"' EXIT
DESTDIR=$dest cmake --install "$build" >/dev/null
prefix=$(sed -n 's/^CMAKE_INSTALL_PREFIX:PATH=//p' "$build/CMakeCache.txt")
for f in bin/tensorcal sbin/tensorcald lib/systemd/system/tensorcald.service \
         lib/udev/rules.d/60-tensorcal.rules lib/sysusers.d/tensorcal.conf \
         lib/tmpfiles.d/tensorcal.conf; do
  [[ -e "$dest$prefix/$f" ]] || { echo "not installed: $f"; exit 1; }
done
config=$dest/etc/tensorcal/tensorcal.toml
[[ -e "$config" ]] || { echo "not installed: /etc/tensorcal/tensorcal.toml"; exit 1; }
installed=$dest$prefix/lib/systemd/system/tensorcald.service
grep -qx 'ConfigurationDirectory=tensorcal' "$installed" &&
  grep -q '^ExecStart=.* --config ${CONFIGURATION_DIRECTORY}/tensorcal.toml$' "$installed" ||
  { echo "the unit does not read the config from ConfigurationDirectory=:"; grep -E '^(ExecStart|ConfigurationDirectory)=' "$installed"; exit 1; }
"$dest$prefix/sbin/tensorcald" --check-config "$config" >/dev/null
echo "# the operator's edit" >> "$config"
DESTDIR=$dest cmake --install "$build" >/dev/null
grep -q "the operator's edit" "$config" || { echo "a reinstall overwrote $config"; exit 1; }
if command -v systemd-analyze >/dev/null; then
  unit=$dest/tensorcald.service
  sed "s|$prefix/sbin/tensorcald|$dest$prefix/sbin/tensorcald|" "$installed" > "$unit"
  out=$(systemd-analyze verify "$unit" 2>&1 || true)
  if [[ -n "$out" ]]; then echo "systemd-analyze verify: $out"; exit 1; fi
fi
echo "install ok"
