#!/usr/bin/env bash
# The sanitizer build: configures build-asan/ with TENSORCAL_SANITIZE=ON (ASan and
# UBSan, any report fails its test), builds it and runs its tests. Extra
# arguments go to ctest, e.g. `-R 'Stream|Daemon'` for a subset. CI (.ci/run)
# runs it after the README's test command; docs/ci.md has its cost.
set -euo pipefail
cd "$(dirname "$0")/.."
launcher=()
if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
# -O1 -g1: half the compile time of -O2 -g (27 against 52 s for calib/calibrate.cc
# under ASan), which is most of this script's cost; line tables are all the
# reports need.
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTENSORCAL_WERROR=ON \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DTENSORCAL_SANITIZE=ON -DTENSORCAL_BUILD_BENCH=OFF "${launcher[@]}" >/dev/null
cmake --build build-asan --parallel "$(nproc)"
# Leaks are bugs here too; a report aborts so that the test fails with its stack.
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
# One test per core: under the sanitizers the forked daemons need several times
# the CPU they do in build/, where CTest runs four tests per core.
ctest --test-dir build-asan --output-on-failure --parallel "$(nproc)" --timeout 1800 "$@"
