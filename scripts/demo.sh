#!/usr/bin/env bash
# The main job on a simulated rig: simulate the paper's posture set, calibrate it,
# apply the calibration, and print every method against the paper's Tables 1-3.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
bash scripts/build.sh
out=out/demo
mkdir -p "$out"
tc=build/cli/tensorcal
set -x
"$tc" simulate --paper --seed 1 --out "$out/postures.csv"
"$tc" calibrate --postures "$out/postures.csv" --out "$out/calibration.json"
"$tc" apply --calibration "$out/calibration.json" --postures "$out/postures.csv" \
  --out "$out/corrected.csv"
"$tc" compare --postures "$out/postures.csv" --presets paper
