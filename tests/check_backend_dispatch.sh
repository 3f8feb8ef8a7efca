#!/bin/bash
# Holds drivers/template/template_driver.h to its word: a new backend touches
# its own file, its row in drivers/registry.cc and its test, because nothing
# above drivers/ opens a backend by itself. Fails when a backend's open
# function (as the registry's rows call it) is called in daemon/, cli/, rig/ or
# capture/, or when one of them (or the config's checks) picks a device by
# comparing driver names.
set -u
src=${1:?usage: check_backend_dispatch.sh SOURCE_DIR}
cd "$src" || exit 1
fail=0
# The entry points the rows call: adc::OpenUsbAdc(, tmi::OpenSimTmi(, ...
mapfile -t opens < <(grep -oE '\b(adc|tmi|platform|gnss)::(Open|Make)[A-Za-z]+\(' \
  drivers/registry.cc | sed -E 's/.*::([A-Za-z]+)\(/\1/' | sort -u)
if [ "${#opens[@]}" -lt 5 ]; then
  echo "found only ${#opens[@]} open functions in drivers/registry.cc: ${opens[*]}"
  exit 1
fi
# The replay backends open through drivers::Playback (capture/replay.cc).
opens+=(MakeReplayAdc MakeReplayTmi MakeReplayPlatform MakeReplayGnss)
pattern="\\b($(IFS='|'; echo "${opens[*]}"))\\("
# record-sim (and its survey of a config) builds a simulated rig on purpose: no
# driver name is involved.
hits=$(grep -rnE "$pattern" daemon cli rig capture --include='*.cc' --include='*.h' |
  grep -vE '^capture/replay\.(cc|h):' |
  grep -vE '^cli/(capture_tools|record_survey)\.cc:[0-9]+:.*drivers::adc::MakeSimAdc\(')
if [ -n "$hits" ]; then
  echo "backends opened outside drivers/registry.cc:"
  echo "$hits"
  fail=1
fi
# Picking a device by its driver's name, e.g. `c.tmi_driver == "serial"`.
# The simulated platform's server is the rig's peer, not a backend (device_set.cc).
# The config's checks ask the rows too (drivers/registry.h: check, plays_capture,
# simulated), so daemon/config.cc is held to the same rule.
names=$(grep -rnE '(driver|_driver)\s*[!=]=\s*"' daemon/device_set.cc daemon/daemon.cc \
  daemon/config.cc cli/device_tools.cc | grep -v 'platform_driver == "sim") {')
if [ -n "$names" ]; then
  echo "devices picked by name outside drivers/registry.cc:"
  echo "$names"
  fail=1
fi
[ "$fail" = 0 ] && echo "every backend opens through drivers/registry.cc (${opens[*]})"
exit "$fail"
