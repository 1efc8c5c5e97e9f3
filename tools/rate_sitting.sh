#!/usr/bin/env bash
# One sitting of the rate measurement (issue 14, "20 kHz and 50 kHz"): at each rate, alternately, the bare
# clock_nanosleep loop (`eha bench --loop`) and the two-process system (`eha run --rate`, real time), ROUNDS
# times, printing per pair the bare loop's and the plant's missed periods, the controller's overruns and the
# interlock. A rate holds when the plant's missed periods are within 1.1x of the bare loop's (same sitting),
# with no trip and no controller overrun. Run as root (SCHED_FIFO, mlock) on a quiet machine, after
# `cargo build --release --workspace`:
#   tools/rate_sitting.sh [RATES] [SECONDS] [ROUNDS]     e.g. tools/rate_sitting.sh "10kHz 20kHz 50kHz" 10 3
set -euo pipefail

RATES=${1:-"10kHz 20kHz 50kHz"}
SECONDS_PER_ARM=${2:-10}
ROUNDS=${3:-3}
ROOT=$(cd "$(dirname "$0")/.." && pwd)
EHA=${EHA:-$ROOT/target/release/eha}
OUT=${OUT:-$(mktemp -d /tmp/rate-sitting.XXXXXX)}
mkdir -p "$OUT"

# A scenario of SECONDS_PER_ARM seconds holding the paper's flight condition with one step, so the run
# measures the loops, not a transient.
SCEN=$OUT/hold.toml
cat >"$SCEN" <<TOML
name = "rate-hold"
description = "paper flight condition, 4 -> 8 deg at 0.5 s, held"
duration_s = $SECONDS_PER_ARM
seed = 1

[flight]
altitude_m = 5000.0
airspeed_kmh = 500.0

[setpoint]
initial_deg = 4.0
segments = [{ kind = "step", t_s = 0.5, target_deg = 8.0 }]

[expect]
interlock = "none"
TOML

echo "rate sitting: $RATES, ${SECONDS_PER_ARM}s per arm, $ROUNDS rounds, output in $OUT"
echo "$(uname -r), $(nproc) CPUs, load $(cut -d' ' -f1-3 /proc/loadavg)"
printf '%-7s %-5s %14s %14s %7s %10s %10s %s\n' rate round bare_missed plant_missed ratio ctl_overrun late_cmds interlock
for rate in $RATES; do
  for r in $(seq 1 "$ROUNDS"); do
    b=$OUT/bench-$rate-$r
    "$EHA" bench --loop --rate "$rate" --duration "${SECONDS_PER_ARM}s" --out "$b" --json >"$b.json" 2>"$b.err" || true
    d=$OUT/run-$rate-$r
    "$EHA" run "$SCEN" --rate "$rate" --out "$d" --json >"$d.json" 2>"$d.err" || true
    python3 - "$b.json" "$d/report.json" "$rate" "$r" <<'PY'
import json, sys
bench_file, run_file, rate, rnd = sys.argv[1:5]
def load(p):
    try:
        return json.load(open(p))
    except Exception as e:
        return {"_error": str(e)}
b, r = load(bench_file), load(run_file)
bare = None
for arm in (b.get("parts", {}).get("loop", {}).get("arms") or []):
    if arm.get("name") == "bare":
        w = arm.get("wake_latency", {})
        bare = (w.get("missed", 0), w.get("count", 0) + w.get("missed", 0))
p = r.get("timing", {}).get("processes", {})
plant = p.get("plant", {}).get("overruns")
ctl = p.get("control", {}).get("overruns")
late = r.get("counters", {}).get("late_commands")
ticks = r.get("ticks") or r.get("timing", {}).get("ticks")
il = r.get("interlock", {})
trip = "tripped: " + str(il.get("reason")) if il.get("tripped") else "none"
bm = "n/a" if bare is None else f"{bare[0]}/{bare[1]}"
pm = "n/a" if plant is None else f"{plant}/{ticks}"
ratio = "n/a"
if bare is not None and plant is not None and bare[1] and ticks:
    fb, fp = bare[0] / bare[1], plant / ticks
    ratio = "inf" if fb == 0 and fp > 0 else ("1.00" if fb == 0 else f"{fp / fb:.2f}")
print(f"{rate:<7} {rnd:<5} {bm:>14} {pm:>14} {ratio:>7} {str(ctl):>10} {str(late):>10} {trip}")
PY
  done
done
echo "holds: plant missed <= 1.1 x bare (per round and summed), controller overruns 0, interlock none"
