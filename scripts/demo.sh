#!/usr/bin/env bash
# The main job: a complete simulated rig with no hardware. tensorcald runs the
# simulated card, platform (a Modbus server on loopback) and magnetometer (a pty),
# runs a calibration session, and streams tensors; a client shows them raw, then
# calibrated. Then the paper's simulation is calibrated by every method and
# compared (the paper's Tables 1-3). The operator's console (docs/console.md)
# shows the rig throughout; at the end the rig runs on and the console stays up
# until Ctrl-C, unless --no-wait (or CI=true, as CI runs it) is given.
set -euo pipefail
cd "$(dirname "$0")/.."
wait_at_end=1
for arg in "$@"; do
  case "$arg" in
    --no-wait) wait_at_end=0 ;;
    *) echo "usage: bash scripts/demo.sh [--no-wait]" >&2; exit 2 ;;
  esac
done
[ "${CI:-}" = true ] && wait_at_end=0
bash scripts/deps.sh
bash scripts/build.sh
tc=build/cli/tensorcal
listen=${TENSORCAL_CONSOLE_LISTEN:-127.0.0.1:8080}
rm -rf /tmp/tensorcal-demo
build/daemon/tensorcald --config config/sim-rig-demo.toml &
daemon=$!
"$tc" console --connect 127.0.0.1:4850 --listen "$listen" --disk /tmp/tensorcal-demo \
  --sessions-dir /tmp/tensorcal-demo/sessions 2>/tmp/tensorcal-demo-console.log &
console=$!
trap 'kill $daemon $console 2>/dev/null || true' EXIT
for _ in $(seq 100); do "$tc" stream --seconds 0.2 >/dev/null 2>&1 && break; sleep 0.1; done
echo "== the operator's console: http://$listen/ (open it in a browser now to watch the"
echo "   session turn the platform, then the survey's track and targets)"
echo "== the stream: raw tensors while the session turns the platform (the rig stands"
echo "   still), then calibrated ones as it drives its first lines over buried targets,"
echo "   each reported live on a TARGET line a few metres after the rig passed it"
mkdir -p out/demo
"$tc" stream --connect 127.0.0.1:4850 --every 100 --after-calibration 1100 | tee out/demo/stream.txt
# The console as a tablet shows it now, the targets found (docs/console.png is one).
chromium --headless --no-sandbox --disable-gpu --no-first-run --disable-background-networking \
  --hide-scrollbars --force-device-scale-factor=1 --user-data-dir=/tmp/tensorcal-demo/chromium \
  --window-size=1200,1250 --screenshot=out/demo/console.png "http://$listen/" 2>/dev/null
[ -s out/demo/console.png ] || { echo "demo: the console's page did not render" >&2; exit 1; }
echo "the console's page now: out/demo/console.png"
kill -TERM $daemon && wait $daemon || true
echo "$(grep -c '"class":"TARGET"' out/demo/stream.txt || true) TARGET lines streamed live"
echo "== the session's files"
ls /tmp/tensorcal-demo/sessions/demo
echo "== the survey file (NetCDF-CF, docs/netcdf.md)"
survey=$(ls -t /tmp/tensorcal-demo/survey/*.nc 2>/dev/null | head -n 1 || true)
if [ -n "$survey" ] && grep -Eq '^\[gnss\]' config/sim-rig-demo.toml &&
   sed -n '/^\[gnss\]/,/^\[/p' config/sim-rig-demo.toml | grep -Eq '^driver *= *"sim"'; then
  live_targets=(); [ -f "${survey%.nc}.targets.geojson" ] && live_targets=(--targets "${survey%.nc}.targets.geojson")
  "$tc" survey-map --netcdf "$survey" "${live_targets[@]}" --truth config/sim-rig-demo.toml \
    --out out/demo/survey-live-map.png
  echo "the map of the tensor invariant along the lines, with the targets found live: out/demo/survey-live-map.png"
else
  echo "${survey:-no survey file}: no simulated GNSS configured ([gnss] driver = \"sim\"), no map"
fi
echo "== the paper's simulation, every method (docs/accuracy.md)"
out=out/demo
mkdir -p "$out"
"$tc" simulate --paper --seed 1 --out "$out/postures.csv"
"$tc" calibrate --postures "$out/postures.csv" --out "$out/calibration.json"
"$tc" report --calibration "$out/calibration.json" --postures "$out/postures.csv" --out "$out/report.html"
"$tc" compare --postures "$out/postures.csv" --presets paper
echo "== a survey over three buried targets (docs/targets.md): recorded, replayed with"
echo "   the calibration above, then located; the truth beside what was found"
rm -f "$out/survey.tcap"  # a capture is never overwritten
"$tc" record-sim --config config/sim-rig-demo.toml --seconds 83 --seed 1 --out "$out/survey.tcap"
"$tc" replay --capture "$out/survey.tcap" --calibration "$out/calibration.json" \
  --format netcdf --out "$out/survey.nc"
"$tc" targets --netcdf "$out/survey.nc" --out "$out/targets.geojson" --truth config/sim-rig-demo.toml
"$tc" survey-map --netcdf "$out/survey.nc" --targets "$out/targets.geojson" \
  --truth config/sim-rig-demo.toml --out "$out/survey-map.png"
echo "the targets (GeoJSON, opens in QGIS): $out/targets.geojson; their map: $out/survey-map.png"
if ((wait_at_end)); then
  # The rig again, calibrated from the start, driving its survey over the targets.
  build/daemon/tensorcald --config config/sim-rig-demo.toml &
  daemon=$!
  echo "== the rig runs on: the operator's console is at http://$listen/ (Ctrl-C stops it)"
  trap 'echo; echo "stopping"; kill $daemon $console 2>/dev/null || true; exit 0' INT TERM
  wait $console || true
else
  kill -TERM $console && wait $console || true
fi
trap - EXIT
