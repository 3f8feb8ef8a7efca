#!/usr/bin/env bash
# Builds the libFuzzer targets with clang and runs them.
#   bash scripts/fuzz.sh               # every target for TENSORCAL_FUZZ_SECONDS (15) via CTest
#   bash scripts/fuzz.sh capture 600   # one target (capture, tmi_line, modbus_reply) for 600 s
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S fuzz -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++ >/dev/null
cmake --build build-fuzz --parallel "$(nproc)"
if [[ $# -ge 1 ]]; then
  exec "build-fuzz/$1_fuzz" -max_total_time="${2:-60}" "build-fuzz/corpus/$1"
fi
ctest --test-dir build-fuzz --output-on-failure --parallel "$(nproc)"
