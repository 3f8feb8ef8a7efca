#!/usr/bin/env bash
# Scores the unit's hardening with systemd-analyze security (offline, on the
# file): the exposure must be at most 2.5 (docs/daemon.md#systemd). Exit 77 (skipped)
# only when systemd-analyze is absent.
set -euo pipefail
unit=$1
command -v systemd-analyze >/dev/null || { echo "systemd-analyze not found"; exit 77; }
out=$(systemd-analyze security --offline=true --no-pager "$unit" 2>&1 || true)
level=$(sed -n 's/.*Overall exposure level for [^:]*: \([0-9.]*\).*/\1/p' <<<"$out")
if [[ -z "$level" ]]; then echo "$out"; echo "no exposure level in the output"; exit 1; fi
if ! awk -v l="$level" 'BEGIN { exit !(l <= 2.5) }'; then
  grep '✗' <<<"$out" || true
  echo "exposure $level > 2.5"
  exit 1
fi
echo "exposure $level ≤ 2.5"
