#!/usr/bin/env bash
# The README's test command: installs what is missing, checks the formatting and
# the docs' pointers, builds with -Werror, runs every test (CTest) and a short
# fuzz of each parser, and prints how long each step took. CI (.ci/run) runs this
# and then the whole suite again under ASan and UBSan (scripts/test-sanitize.sh).
#
# The inner loop, once build/ exists (docs/ci.md):
#   cmake --build build && ctest --test-dir build -R 'Replay\.'   # tests by name
#   ctest --test-dir build -L mqtt                                # one label
set -euo pipefail
cd "$(dirname "$0")/.."
steps=()
step() {  # step NAME CMD...: runs CMD, remembers how long it took
  local start=$SECONDS
  "${@:2}"
  steps+=("$(printf '%5d s  %s' $((SECONDS - start)) "$1")")
}
report() { printf 'test.sh: %s\n' "${steps[@]}"; }
trap report EXIT
step deps bash scripts/deps.sh
step format bash scripts/check-format.sh
step build bash scripts/build.sh
# Most tests wait on a real daemon, broker or gpsd (a session's postures take
# seconds of its clock), not on the CPU, so CTest runs four per core.
step tests ctest --test-dir build --output-on-failure --parallel $((4 * $(nproc))) --timeout 900
step fuzz bash scripts/fuzz.sh
