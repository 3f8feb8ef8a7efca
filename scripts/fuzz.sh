#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs them; a crash fails this script
# and names the reproducer (kept under build-fuzz/artifacts/).
#   bash scripts/fuzz.sh               # every target for TENSORCAL_FUZZ_SECONDS (15) via CTest
#   bash scripts/fuzz.sh capture 600   # one target (capture, tmi_line, modbus_reply, posture_csv) for 600 s
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S fuzz -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ >/dev/null
cmake --build build-fuzz --parallel "$(nproc)"
artifacts=build-fuzz/artifacts
rm -rf "$artifacts" && mkdir -p "$artifacts"
rc=0
if [[ $# -ge 1 ]]; then
  "build-fuzz/$1_fuzz" -max_total_time="${2:-60}" -artifact_prefix="$artifacts/$1-" \
    "build-fuzz/corpus/$1" || rc=$?
else
  ctest --test-dir build-fuzz --output-on-failure --parallel "$(nproc)" || rc=$?
fi
if ((rc != 0)); then
  for f in "$artifacts"/*; do
    [[ -e $f ]] || continue
    target=${f##*/}
    target=${target%%-*}
    echo "fuzz: reproducer $f (run it again: build-fuzz/${target}_fuzz $f)" >&2
  done
  exit "$rc"
fi
