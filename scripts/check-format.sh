#!/usr/bin/env bash
# Fails when a C++ file differs from .clang-format (fix: scripts/check-format.sh --fix),
# or when any tracked file points outside the repository (an outside specification,
# an issue number) or at a docs/ page or section that does not exist
# (scripts/check-pointers.py).
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cc' '*.h')
if [[ "${1:-}" == "--fix" ]]; then
  clang-format -i "${files[@]}"
else
  clang-format --dry-run -Werror "${files[@]}"
fi
python3 scripts/check-pointers.py
