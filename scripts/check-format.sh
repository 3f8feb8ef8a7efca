#!/usr/bin/env bash
# Fails when a C++ file differs from .clang-format (fix: scripts/check-format.sh --fix),
# or when any tracked file points outside the repository (an outside specification,
# an issue number) or at a docs/ page or section that does not exist
# (scripts/check-pointers.py), or when a function outside tests/ is over 60 lines
# (scripts/check-function-length.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cc' '*.h')
if [[ "${1:-}" == "--fix" ]]; then
  clang-format -i "${files[@]}"
else
  clang-format --dry-run -Werror "${files[@]}"
fi
python3 scripts/check-pointers.py
# No function over 60 lines outside tests/ (declarative tables aside).
bash scripts/check-function-length.sh
