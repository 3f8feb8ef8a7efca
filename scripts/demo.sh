#!/usr/bin/env bash
# The main job: a complete simulated rig with no hardware. tensorcald runs the
# simulated card, platform (a Modbus server on loopback) and magnetometer (a pty),
# runs a calibration session, and streams tensors; a client shows them raw, then
# calibrated. Then the paper's simulation is calibrated by every method and
# compared (the paper's Tables 1-3).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/deps.sh
bash scripts/build.sh
tc=build/cli/tensorcal
rm -rf /tmp/tensorcal-demo
build/daemon/tensorcald --config config/sim-rig-demo.toml &
daemon=$!
trap 'kill $daemon 2>/dev/null || true' EXIT
for _ in $(seq 100); do "$tc" stream --seconds 0.2 >/dev/null 2>&1 && break; sleep 0.1; done
echo "== the stream: raw tensors while the session turns the platform, then calibrated ones"
"$tc" stream --connect 127.0.0.1:4850 --every 20 --after-calibration 20
kill -TERM $daemon && wait $daemon || true
trap - EXIT
echo "== the session's files"
ls /tmp/tensorcal-demo/sessions/demo
echo "== the paper's simulation, every method (docs/accuracy.md)"
out=out/demo
mkdir -p "$out"
"$tc" simulate --paper --seed 1 --out "$out/postures.csv"
"$tc" calibrate --postures "$out/postures.csv" --out "$out/calibration.json"
"$tc" report --calibration "$out/calibration.json" --postures "$out/postures.csv" --out "$out/report.html"
"$tc" compare --postures "$out/postures.csv" --presets paper
