#!/usr/bin/env bash
# Installs the Debian package into this (pristine) system and checks it the way
# a rig uses it: the config checks, systemd accepts the unit, the installed
# daemon runs the packaged simulated rig and the installed client receives its
# tensors; then remove keeps the data, purge removes the config and the user
# but still keeps the data, and a purge with TENSORCAL_PURGE_DATA=1 removes it. scripts/fresh-root.sh runs it in a fresh
# Debian 12 root after the main job; it changes the system it runs on.
#
#   bash scripts/package-test.sh dist/tensorcal_0.1.0_amd64.deb
set -euo pipefail
deb=$(realpath "$1")
export DEBIAN_FRONTEND=noninteractive
step() { echo "package-test: $*"; }
fail() { echo "package-test: FAILED: $*" >&2; exit 1; }

step "apt-get install $(basename "$deb") (its Depends from the mirror)"
apt-get update -qq
apt-get install -y -qq --no-install-recommends "$deb" >/var/tmp/package-install.log 2>&1 ||
  { tail -n 30 /var/tmp/package-install.log; fail "apt-get install"; }
step "$(dpkg-query -W -f='${Package} ${Version} ${Status}' tensorcal)"
getent passwd tensorcal >/dev/null || fail "postinst made no tensorcal user"
[[ $(stat -c %U /var/lib/tensorcal) == tensorcal ]] || fail "no /var/lib/tensorcal of tensorcal"
[[ -L /etc/systemd/system/multi-user.target.wants/tensorcald.service ]] ||
  fail "the unit is not enabled"
tensorcald --check-config /etc/tensorcal/tensorcal.toml
unit=/usr/lib/systemd/system/tensorcald.service
out=$(systemd-analyze verify "$unit" 2>&1) || fail "systemd-analyze verify: $out"
[[ -z "$out" ]] || fail "systemd-analyze verify: $out"
step "systemd-analyze verify $unit: clean"
for p in tensorcal.1 tensorcald.8 tensorcal.toml.5; do
  [[ -f /usr/share/man/man${p##*.}/$p.gz ]] || fail "no man page $p"
done

step "the installed tensorcald runs the packaged simulated rig"
tmp=$(mktemp -d)
port=$((20000 + RANDOM % 20000))  # chroot shares the host's network
sed "s|^state_dir = .*|state_dir = \"$tmp/state\"|" \
  /usr/share/doc/tensorcal/examples/sim-rig.toml >"$tmp/rig.toml"
printf '\n[stream]\nlisten = "127.0.0.1:%d"\n' "$port" >>"$tmp/rig.toml"
tensorcald --config "$tmp/rig.toml" >"$tmp/daemon.log" 2>&1 &
daemon=$!
for _ in $(seq 100); do
  tensorcal stream --connect "127.0.0.1:$port" --seconds 0.1 >/dev/null 2>&1 && break
  sleep 0.1
done
tensorcal stream --connect "127.0.0.1:$port" --seconds 3 >"$tmp/stream.txt" || true
kill "$daemon" && wait "$daemon" || true
tensors=$(grep -c 'Bxx' "$tmp/stream.txt" || true)
step "tensorcal stream --seconds 3: $tensors TENSOR lines"
((tensors >= 10)) || { cat "$tmp/daemon.log"; fail "expected at least 10 TENSOR lines"; }

step "apt-get remove"
touch /var/lib/tensorcal/calibrations/team-data.json
apt-get remove -y -qq tensorcal >/dev/null
[[ ! -e /usr/sbin/tensorcald && ! -e /usr/bin/tensorcal ]] || fail "binaries left after remove"
[[ -f /var/lib/tensorcal/calibrations/team-data.json ]] || fail "remove lost /var/lib/tensorcal"
[[ -f /etc/tensorcal/tensorcal.toml ]] || fail "remove took the conffile (only purge may)"
step "apt-get purge"
apt-get purge -y -qq tensorcal >/dev/null
[[ ! -e /etc/tensorcal ]] || fail "purge left /etc/tensorcal"
! getent passwd tensorcal >/dev/null || fail "purge left the tensorcal user"
! getent group tensorcal >/dev/null || fail "purge left the tensorcal group"
[[ ! -e /etc/systemd/system/multi-user.target.wants/tensorcald.service ]] ||
  fail "purge left the unit's enable link"
[[ -f /var/lib/tensorcal/calibrations/team-data.json ]] || fail "purge lost /var/lib/tensorcal"
status=$(dpkg-query -W -f='${db:Status-Status}' tensorcal 2>/dev/null || true)
[[ -z $status || $status == not-installed ]] || fail "dpkg still has tensorcal: $status"

step "install again over the kept data, then purge with TENSORCAL_PURGE_DATA=1"
apt-get install -y -qq --no-install-recommends "$deb" >/var/tmp/package-install.log 2>&1 ||
  { tail -n 30 /var/tmp/package-install.log; fail "apt-get install after purge"; }
[[ -f /var/lib/tensorcal/calibrations/team-data.json ]] || fail "a reinstall lost the data"
TENSORCAL_PURGE_DATA=1 apt-get purge -y -qq tensorcal >/dev/null
[[ ! -e /var/lib/tensorcal ]] || fail "TENSORCAL_PURGE_DATA=1 purge left /var/lib/tensorcal"
rm -rf "$tmp"
echo "package-test: ok"
