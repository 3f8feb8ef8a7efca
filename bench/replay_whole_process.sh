#!/usr/bin/env bash
# `tensorcal replay` of a 2-minute 2 kHz survey capture (240 000 frames) with a
# calibration, the whole process, to NDJSON and to NetCDF, with the new binary
# and a baseline binary side by side in the same run (docs/performance.md,
# "Replay throughput"). Reports frames/s (by wall clock) and peak RSS.
#   bash bench/replay_whole_process.sh BASELINE_BIN [WORK_DIR] [RUNS]
#   BASELINE=/tmp/tensorcal-replay-before bash bench/replay_whole_process.sh
# TENSORCAL_BIN (default build/cli/tensorcal) is the new binary; CPU pins both
# to one core (default 1, as bench/targets_whole_process.sh; CPU= for none).
# On a shared machine the wall clock includes waiting for the core: the CPU
# column (user + system) is the process's own time.
set -euo pipefail
cd "$(dirname "$0")/.."
baseline=${1:-${BASELINE:-}}
work=${2:-/tmp/tensorcal-replay-bench}
runs=${3:-3}
new=${TENSORCAL_BIN:-build/cli/tensorcal}
cpu=${CPU-1}
pin=()
[ -n "$cpu" ] && pin=(taskset -c "$cpu")
if [ -z "$baseline" ] || [ ! -x "$baseline" ]; then
  echo "usage: $0 BASELINE_BIN [WORK_DIR] [RUNS]  (or BASELINE=… $0)" >&2
  exit 2
fi
frames=240000
mkdir -p "$work"
if [ ! -f "$work/survey.tcap" ]; then
  # The simulated rig driving survey lines at 2 m/s with a GNSS fix (every
  # TENSOR frame then carries its position, as in the field) at 2 kHz.
  printf '[adc]\ndriver = "sim"\nrate_hz = 2000\n[gnss]\ndriver = "sim"\n%s\n' \
    'sim_line_length_m = 40' >"$work/survey.toml"
  printf 'sim_line_spacing_m = 2\nsim_speed_m_s = 2\n[geometry]\nheight_m = 0.4\n' \
    >>"$work/survey.toml"
  "$new" simulate --paper --seed 1 --out "$work/postures.csv" >/dev/null
  "$new" calibrate --postures "$work/postures.csv" --out "$work/cal.json" >/dev/null
  "$new" record-sim --config "$work/survey.toml" --seconds 120 --seed 1 \
    --out "$work/survey.tcap"
fi
ls -l "$work/survey.tcap"

# One timed replay: "wall user system peak_kB" on stdout. The wall clock is
# taken in nanoseconds around the process (GNU time's own is to 10 ms, a tenth
# of a NetCDF replay); user, system and peak RSS come from GNU time.
replay() {  # BIN FORMAT OUT
  rm -f "$3"  # not timed: unlinking the previous run's file
  local t0 t1
  t0=$(date +%s%N)
  /usr/bin/time -f "%U %S %M" -o "$work/time.txt" "${pin[@]}" "$1" replay \
    --capture "$work/survey.tcap" --calibration "$work/cal.json" --format "$2" \
    --out "$3" 2>/dev/null
  t1=$(date +%s%N)
  echo "$(awk -v d=$((t1 - t0)) 'BEGIN { printf "%.4f", d / 1e9 }') $(cat "$work/time.txt")"
}

printf '%-8s %-7s %4s %7s %10s %7s %7s %12s %8s\n' binary format run "wall s" \
  "frames/s" "user s" "sys s" "frames/CPU-s" "peak MB"
for run in $(seq "$runs"); do
  for format in ndjson netcdf; do
    for which in baseline new; do
      bin=$baseline
      [ "$which" = new ] && bin=$new
      read -r wall user sys kb < <(replay "$bin" "$format" "$work/$which.$format")
      awk -v w="$which" -v f="$format" -v r="$run" -v wall="$wall" -v u="$user" \
        -v s="$sys" -v kb="$kb" -v n="$frames" 'BEGIN {
          cpu = u + s; per_cpu = cpu > 0 ? sprintf("%.0f", n / cpu) : "-"
          printf "%-8s %-7s %4s %7s %10.0f %7s %7s %12s %8.1f\n",
                 w, f, r, wall, n / wall, u, s, per_cpu, kb / 1024 }'
    done
  done
done
if cmp -s "$work/baseline.ndjson" "$work/new.ndjson"; then
  echo "NDJSON: the two binaries' outputs are the same, byte for byte"
else
  echo "NDJSON: the outputs DIFFER" >&2
  exit 1
fi
uptime
