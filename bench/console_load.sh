#!/usr/bin/env bash
# The console's cost under load (docs/performance.md, "The operator's console"):
# a tensorcald streaming every frame of its simulated card (output_rate_hz =
# adc.rate_hz), its CPU measured over equal windows: alone; with a console
# connected and no page; with N live pages on the console (each an SSE client
# of /events, as a browser's page is; default 20); and the console's own CPU
# in that last window.
# CPU is utime+stime from /proc, in % of one core.
#   bash bench/console_load.sh [BUILD_DIR] [SECONDS] [PAGES] [RATE_HZ]
set -euo pipefail
cd "$(dirname "$0")/.."
build=${1:-build}
secs=${2:-20}
pages=${3:-20}
rate=${4:-2000}
work=$(mktemp -d /tmp/tensorcal-console-bench-XXXXXX)
pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; rm -rf "$work"; }
trap cleanup EXIT
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
web=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
cat > "$work/rig.toml" <<TOML
[daemon]
state_dir = "$work/state"
[adc]
driver = "sim"
rate_hz = $rate
[platform]
driver = "sim"
endpoint = "tcp://127.0.0.1:0"
[tmi]
driver = "sim"
[stream]
listen = "127.0.0.1:$port"
output_rate_hz = $rate
client_queue = 65536
[gnss]
driver = "sim"
[capture]
enabled = false
TOML
ticks() { awk '{ print $14 + $15 }' "/proc/$1/stat"; }
hz=$(getconf CLK_TCK)
# % of one core used by PID over `secs` seconds.
measure() {
  local a b
  a=$(ticks "$1"); sleep "$secs"; b=$(ticks "$1")
  python3 -c "print(f'{100 * ($b - $a) / $hz / $secs:.1f}')"
}
"$build/daemon/tensorcald" --config "$work/rig.toml" 2>"$work/daemon.log" &
daemon=$!; pids+=("$daemon")
for _ in $(seq 100); do grep -q "ready:" "$work/daemon.log" && break; sleep 0.1; done
sleep 3  # past the start
alone=$(measure "$daemon")
"$build/cli/tensorcal" console --connect "127.0.0.1:$port" --listen "127.0.0.1:$web" \
  2>"$work/console.log" &
console=$!; pids+=("$console")
for _ in $(seq 100); do grep -q "connected" "$work/console.log" && break; sleep 0.1; done
sleep 2
none=$(measure "$daemon")  # the console connected, no page open
for _ in $(seq "$pages"); do
  curl -sN "http://127.0.0.1:$web/events" >/dev/null &
  pids+=("$!")
done
sleep 3
da=$(ticks "$daemon"); ca=$(ticks "$console")
sleep "$secs"
db=$(ticks "$daemon"); cb=$(ticks "$console")
with=$(python3 -c "print(f'{100 * ($db - $da) / $hz / $secs:.1f}')")
cons=$(python3 -c "print(f'{100 * ($cb - $ca) / $hz / $secs:.1f}')")
sent=$(curl -s "http://127.0.0.1:$web/api/state" | python3 -c \
  'import json,sys; print(json.load(sys.stdin)["rigs"][0]["lines"])')
rss=$(awk '/VmRSS/ { print $2 }' "/proc/$console/status")
grep -o "ready: .*" "$work/daemon.log"
echo "| card rate | pages | daemon alone | daemon + console, no page | daemon + console + pages | console | console RSS |"
echo "|---:|---:|---:|---:|---:|---:|---:|"
echo "| $rate Hz | $pages | $alone % | $none % | $with % | $cons % | $((rss / 1024)) MB |"
echo "(console parsed $sent lines in all; ${secs} s windows; % of one core)"
