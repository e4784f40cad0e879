"""Wall time of `diagnose` on rotation-sweep recordings against the whole effect library
(issue 6's target: under 60 s per sweep on this 2-core machine), with the stages and the
simulator calls, beside the load of the machine.

    python benches/bench_diagnose.py                  # every shared sweep
    python benches/bench_diagnose.py alpha_sweep_slope --repeat 3
Writes benches/results/bench_diagnose.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import common as cm  # the benches folder is the script's own
from ladder_fast.diagnose import diagnose, library
from ladder_fast.io.recording import read_recording
from ladder_fast.model import sim

BENCH = Path(__file__).resolve().parent
SHARED = cm.SHARED  # LADDER_SHARED, ../shared, else tests/data
TARGET_S = 60.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("names", nargs="*", help="shared recordings (default: every sweep)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--out", default=str(BENCH / "results" / "bench_diagnose.json"))
    args = ap.parse_args(argv)
    folder = SHARED / "recordings"
    names = args.names or sorted(p.stem for p in folder.glob("*_sweep_*.json"))
    vehicle = sim.load_vehicle(SHARED / "vehicles" / "alpha.toml")
    n_pairs = None
    rows = []
    print(
        f"load average before: {os.getloadavg()}  cores: {os.cpu_count()}  {platform.processor()}"
    )
    for name in names:
        rec = read_recording(folder / f"{name}.json")
        walls, cpus = [], []
        d = None
        for _ in range(args.repeat):
            load = os.getloadavg()[0]
            t0, c0 = time.perf_counter(), time.process_time()
            d = diagnose(rec, vehicle)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        if n_pairs is None:
            from ladder_fast.diagnose.candidates import Context
            from ladder_fast.diagnose.data import RecordingData

            ctx = Context.build(vehicle, [RecordingData.build(rec, vehicle.sensors)])
            n_pairs = sum(len(c.locations(ctx)) for c in library() if c.applicable(ctx))
        row = {
            "recording": name,
            "wall_s": statistics.median(walls),
            "wall_all_s": walls,
            "process_cpu_s": statistics.median(cpus),
            "load_average_1min": load,
            "stages_s": d.timings,
            "simulator_calls": d.extra.get("plant_calls"),
            "verdict": d.verdict,
            "findings": [(f.effect, f.location) for f in d.findings],
            "under_target": statistics.median(walls) < TARGET_S,
        }
        rows.append(row)
        print(
            f"{name:<28} {row['wall_s']:6.1f} s wall, {row['process_cpu_s']:6.1f} s cpu (load "
            f"{load:.1f}), {row['simulator_calls']} simulator calls, {d.verdict} "
            f"{row['findings']}"
        )
    summary = {
        "candidate_location_pairs": n_pairs,
        "target_s": TARGET_S,
        "max_wall_s": max(r["wall_s"] for r in rows),
        "median_wall_s": statistics.median(r["wall_s"] for r in rows),
        "rows": rows,
        "machine": {"cores": os.cpu_count(), "platform": platform.platform()},
    }
    print(
        f"{len(rows)} sweeps against {n_pairs} candidate/location pairs: median "
        f"{summary['median_wall_s']:.1f} s, max {summary['max_wall_s']:.1f} s "
        f"(target < {TARGET_S:.0f} s)"
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(summary, indent=1, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
