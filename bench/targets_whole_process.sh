#!/usr/bin/env bash
# `tensorcal targets` over a one-hour survey at 1 kHz, the whole process, as a
# team runs it after a day in the field (docs/performance.md, "Buried targets").
# Makes the survey once: a lawnmower of 200 m lines at 2 m/s with a target every
# 25 m, recorded by record-sim --config, replayed with a calibration to NetCDF
# (3.6 M frames), then times `targets` on it (wall, CPU and peak memory).
#   bash bench/targets_whole_process.sh [BUILD_DIR] [WORK_DIR]
# With TENSORCAL_BASELINE=/path/to/an/older/tensorcal, each run times that binary
# too, just before the build's, on the same file and core, and checks that both
# wrote the same targets: a before-and-after measured side by side.
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
work=${2:-/tmp/tensorcal-targets-bench}
tc=${TENSORCAL_BIN:-$build/cli/tensorcal}
mkdir -p "$work"
if [ ! -f "$work/hour.nc" ]; then
  {
    printf '[adc]\ndriver = "sim"\nrate_hz = 1000\n'
    printf '[gnss]\ndriver = "sim"\nsim_line_length_m = 200\nsim_line_spacing_m = 2\n'
    printf 'sim_speed_m_s = 2\n[geometry]\nheight_m = 0.4\n'
    # A target every 25 m along every other line, 1 m east of it, 1 m deep.
    python3 - <<'PY'
import math
R = 6371008.8; d = math.pi / 180
for line in range(0, 36, 2):
    for north in range(25, 200, 25):
        lat = 52 + north / R / d
        lon = 5 + (2 * line + 1) / (R * math.cos(52 * d)) / d
        print(f"[[sim.target]]\nlat = {lat:.9f}\nlon = {lon:.9f}\ndepth_m = 1.0\n"
              f"moment_Am2 = [0.5, 0.5, -1.0]")
PY
  } >"$work/hour.toml"
  "$tc" simulate --paper --seed 1 --out "$work/postures.csv"
  "$tc" calibrate --postures "$work/postures.csv" --out "$work/cal.json"
  "$tc" record-sim --config "$work/hour.toml" --seconds 3600 --seed 1 --out "$work/hour.tcap"
  "$tc" replay --capture "$work/hour.tcap" --calibration "$work/cal.json" \
    --format netcdf --out "$work/hour.nc"
fi
ls -l "$work/hour.nc"
frames=3600000
# One timed run: wall, CPU, peak memory and frames per second of wall.
timed() {
  local label=$1 bin=$2 out=$3
  # Both cores, as a user runs it (the file is read on a second thread);
  # CPUS=1 pins it to one core.
  /usr/bin/time -f "%e %U %S %M" -o "$work/time.txt" \
    taskset -c "${CPUS:-0,1}" "$bin" targets --netcdf "$work/hour.nc" --out "$out" >/dev/null
  read -r wall user sys kb <"$work/time.txt"
  awk -v l="$label" -v w="$wall" -v u="$user" -v s="$sys" -v k="$kb" -v f="$frames" \
    'BEGIN { printf "%s: %.2f s wall, %.2f s user, %.2f s system, %.0f MB peak, %.2f M frames/s\n", l, w, u, s, k / 1000, f / w / 1e6 }'
}
for run in 1 2 3; do
  if [ -n "${TENSORCAL_BASELINE:-}" ]; then
    timed "run $run baseline" "$TENSORCAL_BASELINE" "$work/hour-baseline.geojson"
  fi
  timed "run $run" "$tc" "$work/hour.geojson"
  if [ -n "${TENSORCAL_BASELINE:-}" ]; then
    cmp -s "$work/hour-baseline.geojson" "$work/hour.geojson" ||
      { echo "run $run: the baseline's targets differ" >&2; exit 1; }
  fi
done
