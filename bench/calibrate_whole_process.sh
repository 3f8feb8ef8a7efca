#!/usr/bin/env bash
# `tensorcal calibrate` with the default options, the whole process, on every
# posture scenario of config/ (sim-*.toml but the daemon's rig configs) as a user
# makes a file from it: its own plan (183 postures for most), and the same
# scenario with 100 000 random postures (one-axis: 100 000 about its axis). Each
# file is calibrated on one core by this tree's binary and, when given, by a
# baseline binary in the same run, side by side (docs/performance.md).
#
#   bash bench/calibrate_whole_process.sh [BASELINE_TENSORCAL]
#
# Prints one row per scenario and size: the solve (the calibration's solve_ms)
# and the wall time and peak memory of the process (/usr/bin/time), each for
# the baseline and for this tree.
set -euo pipefail
cd "$(dirname "$0")/.."
tc=$PWD/build/cli/tensorcal
base=${1:-}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# The scenario with its plan replaced by n postures (random, or about the one
# axis of a one-axis plan).
with_plan() {  # file n out
  python3 - "$1" "$2" "$3" <<'EOF'
import re, sys
src, n, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
text = open(src).read()
one_axis = re.search(r'kind\s*=\s*"sweep"', text) and 'random' not in text
axis = re.search(r'axis\s*=\s*"(\w)"', text)
# Drop [plan] and every [[plan.step]] table, up to the next table.
text = re.sub(r'(?ms)^\[\[?plan(\.step)?\]\]?\n.*?(?=^\[|\Z)', '', text)
step = (f'kind = "sweep"\naxis = "{axis.group(1)}"\nstep_deg = {360 / n}\ncount = {n}\n'
        if one_axis else f'kind = "random"\ncount = {n}\n')
open(out, 'w').write(text + '\n[plan]\nbuiltin = "none"\n\n[[plan.step]]\n' + step)
EOF
}

# solve_ms of a calibration JSON, and "wall_s peak_MB" of the run.
run() {  # binary postures out
  rm -f "$3"
  /usr/bin/time -f '%e %M' -o "$work/time" taskset -c 0 "$1" calibrate --postures "$2" \
    --out "$3" >/dev/null 2>&1 || true  # a failing verdict (exit 3) is a result too
  local solve wall rss
  solve=$(python3 -c "import json,sys; print('%.0f' % json.load(open(sys.argv[1]))['fit']['solve_ms'])" "$3" 2>/dev/null || echo "-")
  read -r wall rss < <(tail -n 1 "$work/time")  # after "Command exited with …"
  printf '%s ms, %s s, %s MB' "$solve" "$wall" $((rss / 1024))
}

printf '| scenario | postures | baseline: solve, whole, peak | this tree: solve, whole, peak |\n|---|---:|---|---|\n'
for f in config/sim-*.toml; do
  name=$(basename "$f" .toml)
  [[ $name == sim-rig* ]] && continue
  for n in own 100000; do
    csv=$work/$name-$n.csv
    if [[ $n == own ]]; then
      "$tc" simulate --config "$f" --out "$csv" >/dev/null 2>&1
    else
      with_plan "$f" "$n" "$work/$name-$n.toml"
      "$tc" simulate --config "$work/$name-$n.toml" --out "$csv" >/dev/null 2>&1
    fi
    count=$(($(grep -vc '^#' "$csv") - 1))
    b="-"
    [[ -n $base ]] && b=$(run "$base" "$csv" "$work/base.json")
    printf '| %s | %s | %s | %s |\n' "$name" "$count" "$b" "$(run "$tc" "$csv" "$work/new.json")"
  done
done
