"""Identification benchmark (issue 3): population evaluations per second of the Rust batch
(static path) on 1 and 2 cores, the wall time of a whole two-run identification of
`alpha_sweep_clean`, and beside it the same identification with CasADi-integrated simulations,
extrapolated from the measured CasADi sweep (benches/results/casadi_baseline.json: one
simulation of the sweep per evaluated parameter set, as a CasADi user would run the cost).

    python benches/bench_identify.py              # ~1-2 min
    python benches/bench_identify.py --repeats 5
Writes benches/results/bench_identify.json. Targets: a whole identification under 10 s on this
2-core machine; 2-core throughput >= 1.8x the 1-core one (issue 2's batch target).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import common as cm  # noqa: E402
from ladder_fast.identify import identify  # noqa: E402
from ladder_fast.io.preprocess import DEFAULT_GRID_STEP_DEG  # noqa: E402
from ladder_fast.io.recording import read_recording  # noqa: E402
from ladder_fast.model import sim  # noqa: E402

TARGET_IDENTIFY_S = 10.0
POPULATION = 30  # differential evolution: popsize 10 x 3 parameters of Run 1


def grid_poses(rec) -> np.ndarray:
    """The identification's pose grid: every DEFAULT_GRID_STEP_DEG over both turn directions at
    the sweep's elevation, length and payload."""
    up = np.arange(0.0, 360.0 + 1e-9, DEFAULT_GRID_STEP_DEG)
    theta = np.radians(np.concatenate([up, up[::-1]]))
    med = np.median(rec.pose, axis=0)
    n = len(theta)
    return np.column_stack([theta, np.full(n, med[1]), np.full(n, med[2]), np.full(n, med[3])])


def throughput(vehicle, poses, workers: int, repeats: int) -> dict:
    """Parameter sets per second of static_outputs_batch for a population of POPULATION sets."""
    rng = np.random.default_rng(1)
    p_sets = vehicle.nominal_p * rng.uniform(0.8, 1.25, (POPULATION, 10))
    p_sets[:, 1] = vehicle.nominal_p[1]
    sim.static_outputs_batch(vehicle, poses, p_sets, workers=workers)  # warm-up
    walls, cpus = [], []
    for _ in range(repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        for _ in range(10):
            _, ok, _ = sim.static_outputs_batch(vehicle, poses, p_sets, workers=workers)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        assert ok.all()
    wall = statistics.median(walls)
    return {
        "workers": workers,
        "sets_per_s": 10 * POPULATION / wall,
        "median_wall_s_per_10_generations": wall,
        "median_cpu_s": statistics.median(cpus),
        "repeats": repeats,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--repeats", type=int, default=3, help="repeats of each timing (3)")
    ap.add_argument("--json", metavar="PATH", help="write the results (default benches/results/)")
    args = ap.parse_args(argv)

    info = cm.machine_info()
    print(cm.machine_line(info))
    if (w := cm.busy_warning(info)) is not None:
        print(w)
    vehicle = sim.load_vehicle(cm.VEHICLE_PATH)
    rec = read_recording(cm.SHARED / "recordings" / "alpha_sweep_clean.json")
    poses = grid_poses(rec)

    one = throughput(vehicle, poses, 1, args.repeats)
    two = throughput(vehicle, poses, 2, args.repeats)
    scaling = two["sets_per_s"] / one["sets_per_s"]
    print(
        f"population throughput ({POPULATION} sets x {len(poses)} poses): "
        f"1 core {one['sets_per_s']:.0f} sets/s, 2 cores {two['sets_per_s']:.0f} sets/s "
        f"(x{scaling:.2f}; target 1.8)"
    )

    runs = []
    for i in range(args.repeats):
        c0, t0 = time.process_time(), time.perf_counter()
        res = identify([rec], vehicle, seed=i)
        runs.append(
            {
                "wall_s": time.perf_counter() - t0,
                "cpu_s": time.process_time() - c0,
                "evaluations": res.evaluations,
                "stages": [
                    {k: r.get(k) for k in ("name", "evaluations", "wall_s")} for r in res.runs
                ],
            }
        )
        print(
            f"identification {i + 1}: {runs[-1]['wall_s']:.2f} s wall, "
            f"{res.evaluations} parameter sets evaluated"
        )
    wall = statistics.median(r["wall_s"] for r in runs)
    evals = statistics.median(r["evaluations"] for r in runs)

    casadi = cm.load_result("casadi_baseline") or {}
    est = casadi.get("estimates", {})
    rows = {}
    for key, label in (("cvodes_sx", "CasADi CVODES (SX)"), ("cvodes_mx", "CasADi CVODES (MX)")):
        if key in est:
            per_sim = est[key]["estimate_s"]
            rows[key] = {
                "label": label,
                "per_simulation_s": per_sim,
                "identification_s": per_sim * evals,
                "ratio_vs_rust": per_sim * evals / wall,
                "source": f"{est[key]['method']}, measured {casadi['machine']['date']}",
            }
    print(
        f"whole two-run identification: median {wall:.2f} s (target {TARGET_IDENTIFY_S:.0f} s), "
        f"{evals:.0f} evaluations"
    )
    for r in rows.values():
        print(
            f"  same identification with {r['label']} sweeps: {r['per_simulation_s']:.0f} s x "
            f"{evals:.0f} = {r['identification_s'] / 3600:.0f} h (x{r['ratio_vs_rust']:.0f}); "
            f"{r['source']}"
        )
    result = {
        "machine": info,
        "population": POPULATION,
        "poses": len(poses),
        "throughput": {"1": one, "2": two, "scaling": scaling},
        "identification": {"runs": runs, "median_wall_s": wall, "median_evaluations": evals},
        "casadi_extrapolation": rows,
        "loadavg_1min_end": os.getloadavg()[0],
    }
    out = cm.save_result("bench_identify", result, Path(args.json) if args.json else None)
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
