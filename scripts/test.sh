#!/usr/bin/env bash
# Installs what is missing, checks the formatting, builds with -Werror and runs
# every test (CTest), fuzzes the parsers, then builds and runs every test again
# under the sanitizers. This is what CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
bash scripts/check-format.sh
bash scripts/build.sh
ctest --test-dir build --output-on-failure --parallel "$(nproc)" --timeout 900
# Short runs of the libFuzzer targets (clang), one per parser.
bash scripts/fuzz.sh
# The whole suite again under ASan and UBSan (build-asan/): a report fails its test.
bash scripts/test-sanitize.sh
