#!/usr/bin/env python3
"""Sweeps one plant parameter over log-spaced values with `eha sim` and says, per value and scenario,
whether the run stays finite and well-behaved at the parameter file's step.

    tools/param_sweep.py hydraulic.bulk_modulus_pa --from 1e8 --to 1e11 --per-decade 4 \
        --scenario paper-case --scenario corner-0km-800kmh

Each run is the scenario (`eha check NAME --resolved`) with `[params.plant] KEY = VALUE` added (with
`--both`, the controller's nominal model gets the same value), run in process with a full-rate trace
(`--decimate 1`). Per run it prints:

- `verdict`: `ok` (finite, the scenario's expectations met, no Nyquist ringing); `ringing` (finite and met,
  but a chamber pressure or the q current alternates tick to tick, the Nyquist signature of a mode the step
  no longer resolves, for more than `--ring` ticks in a row); `fails` (finite, an expectation missed or an
  unexpected trip); `non-finite` (a plant state became NaN or infinite); `refused` (the scenario, the
  parameter ranges or the trim refused the value: the message is shown);
- the first non-finite tick, the interlock's reason and tick, the largest |p1|, |p2|, |isq| and the longest
  alternation (`ring`, ticks).

Only the standard library; the run directories are removed unless `--keep DIR` is given. Values outside
the parameter ranges are refused: the sweeps of docs/PARAMETER-RANGES.md beyond today's range ends ran on
the build before the ranges were narrowed (commit 7a4b08c). A scenario that already overrides KEY is refused
(a duplicate TOML key).
"""

import argparse
import csv
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile

STATE = ["elevator_angle_deg", "x_jack_m", "x_rod_m", "x_body_m", "omega_motor_rad_s", "isd_a",
         "isq_a", "p1_pa", "p2_pa", "v_bus_v", "mode_valve_position"]
RING = ["p1_pa", "p2_pa", "isq_a"]


def resolved(eha, scenario):
    out = subprocess.run([eha, "check", scenario, "--resolved"], capture_output=True, text=True)
    if out.returncode != 0 or "[params.plant]\n" not in out.stdout:
        sys.exit(f"cannot resolve scenario {scenario}: {out.stderr.strip()}")
    return out.stdout


def with_value(text, key, value, both):
    line = f"{key} = {value!r}\n"
    text = text.replace("[params.plant]\n", "[params.plant]\n" + line, 1)
    if both:
        text = text.replace("[params.controller]\n", "[params.controller]\n" + line, 1)
    return text


def analyse(run_dir):
    report = json.load(open(os.path.join(run_dir, "report.json")))
    first_bad = None
    peak = {"p1_pa": 0.0, "p2_pa": 0.0, "isq_a": 0.0}
    # Nyquist ringing: the longest run of ticks whose first differences alternate in sign (each above a
    # floor), per signal. A resolved oscillation (>= 3 ticks per period) alternates for 1-2 ticks at most.
    floor = {"p1_pa": 100.0, "p2_pa": 100.0, "isq_a": 0.01}
    alt = {k: 0 for k in RING}
    run_len = {k: 0 for k in RING}
    last = {k: None for k in RING}
    last_d = {k: 0.0 for k in RING}
    trip = report["interlock"].get("trip_tick")
    with open(os.path.join(run_dir, "trace.csv")) as f:
        rows = csv.reader(f)
        head = next(rows)
        idx = {k: head.index(k) for k in STATE + ["tick"]}
        for row in rows:
            tick = int(row[idx["tick"]])
            vals = {k: float(row[idx[k]]) for k in STATE}
            if first_bad is None and not all(math.isfinite(v) for v in vals.values()):
                first_bad = tick
            if first_bad is not None:
                continue
            for k in peak:
                peak[k] = max(peak[k], abs(vals[k]))
            if trip is not None and tick >= trip:
                continue
            for k in RING:
                if last[k] is not None:
                    d = vals[k] - last[k]
                    if abs(d) > floor[k] and d * last_d[k] < 0.0:
                        run_len[k] += 1
                        alt[k] = max(alt[k], run_len[k])
                    else:
                        run_len[k] = 0
                    last_d[k] = d if abs(d) > floor[k] else 0.0
                last[k] = vals[k]
    return {
        "result": report["result"],
        "failures": report["failures"],
        "trip": report["interlock"].get("reason"),
        "trip_tick": trip,
        "first_non_finite_tick": first_bad,
        "peak": peak,
        "alternation_ticks": alt,
    }


def run(eha, text, keep, tag):
    work = tempfile.mkdtemp(prefix="sweep-")
    try:
        path = os.path.join(work, "scenario.toml")
        open(path, "w").write(text)
        out_dir = os.path.join(keep, tag) if keep else os.path.join(work, "run")
        if keep and os.path.exists(out_dir):
            shutil.rmtree(out_dir)
        p = subprocess.run([eha, "sim", path, "--out", out_dir, "--decimate", "1"],
                           capture_output=True, text=True)
        if not os.path.exists(os.path.join(out_dir, "report.json")):
            msg = (p.stderr.strip() or p.stdout.strip()).splitlines()
            return {"refused": msg[-1] if msg else f"exit {p.returncode}"}
        return analyse(out_dir)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def values(lo, hi, per_decade):
    n = max(1, round(math.log10(hi / lo) * per_decade))
    return [float(f"{lo * (hi / lo) ** (i / n):.3g}") for i in range(n + 1)]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("key", help="parameter key, e.g. hydraulic.bulk_modulus_pa")
    ap.add_argument("--from", dest="lo", type=float, required=True)
    ap.add_argument("--to", dest="hi", type=float, required=True)
    ap.add_argument("--per-decade", type=float, default=4)
    ap.add_argument("--value", type=float, action="append", default=[], help="extra values")
    ap.add_argument("--scenario", action="append", default=[], help="built-in name or file (repeat)")
    ap.add_argument("--both", action="store_true", help="the controller's nominal model gets the value too")
    ap.add_argument("--ring", type=int, default=8, help="ringing: this many ticks of alternation")
    ap.add_argument("--eha", default="target/release/eha")
    ap.add_argument("--keep", help="keep the run directories under this folder")
    ap.add_argument("--json", action="store_true", help="one JSON object per run instead of the table")
    a = ap.parse_args()
    scenarios = a.scenario or ["paper-case", "corner-0km-800kmh"]
    vals = sorted(set(values(a.lo, a.hi, a.per_decade) + a.value))
    if not a.json:
        print(f"{'key':<44} {'value':>10} {'scenario':<24} {'verdict':<10} {'nonfin':>6} "
              f"{'trip':<24} {'|p1|max':>9} {'|isq|max':>9} {'ring':>8}")
    for sc in scenarios:
        base = resolved(a.eha, sc)
        for v in vals:
            tag = f"{sc}-{a.key}-{v:g}".replace("/", "_")
            r = run(a.eha, with_value(base, a.key, v, a.both), a.keep, tag)
            if "refused" in r:
                verdict, ring = "refused", -1
            else:
                ring = max(r["alternation_ticks"].values())
                if r["first_non_finite_tick"] is not None:
                    verdict = "non-finite"
                elif r["result"] != "pass":
                    verdict = "fails"
                elif ring > a.ring:
                    verdict = "ringing"
                else:
                    verdict = "ok"
            r.update({"key": a.key, "value": v, "scenario": sc, "verdict": verdict, "ring": ring})
            if a.json:
                print(json.dumps(r), flush=True)
            elif verdict == "refused":
                print(f"{a.key:<44} {v:>10.3g} {sc:<24} {verdict:<10} {r['refused']}", flush=True)
            else:
                nf = r["first_non_finite_tick"]
                trip = f"{r['trip']}@{r['trip_tick']}" if r["trip"] else "-"
                print(f"{a.key:<44} {v:>10.3g} {sc:<24} {verdict:<10} {nf if nf is not None else '-':>6} "
                      f"{trip:<24} {r['peak']['p1_pa']:>9.3g} {r['peak']['isq_a']:>9.3g} {ring:>8}",
                      flush=True)


if __name__ == "__main__":
    main()
