"""Benchmark: the dynamic outreach envelope of 36 swing angles under each of the given maneuvers
(issue 14: at most 10 s on 2 cores; default the elevation start/stop and the slew start/stop),
wall and CPU time, with the load average beside them."""

from __future__ import annotations

import argparse
import json
import os
import time

import common as cm
import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--maneuver", nargs="+", default=["elevation_start_stop", "slew_start_stop"])
    ap.add_argument("--workers", type=int, nargs="+", default=[2], help="thread counts to time")
    ap.add_argument("--alpha-deg", type=float, default=45.0)
    ap.add_argument("--payload", type=float, default=0.0)
    ap.add_argument("--tol", type=float, default=0.01)
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args()

    from ladder_fast.dynamics.envelope import dynamic_envelope
    from ladder_fast.dynamics.maneuvers import get_maneuver
    from ladder_fast.model import sim

    info = cm.machine_info()
    print(cm.machine_line(info))
    if warning := cm.busy_warning(info):
        print(warning)
    vehicle = sim.load_vehicle(cm.VEHICLE_PATH)
    thetas = list(np.arange(0.0, 360.0, 10.0))
    rows = []
    for workers, name in [(w, m) for m in args.maneuver for w in args.workers]:
        maneuver = get_maneuver(name, vehicle)
        load0 = os.getloadavg()[0]
        w0, c0 = time.perf_counter(), time.process_time()
        env = dynamic_envelope(
            vehicle,
            thetas,
            maneuver,
            alpha_deg=args.alpha_deg,
            payload=args.payload,
            tol=args.tol,
            workers=workers,
        )
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
        load1 = os.getloadavg()[0]
        loss = [r.loss_pct for r in env.rows if r.loss_pct is not None]
        row = {
            "workers": workers,
            "angles": len(thetas),
            "maneuver": maneuver.name,
            "wall_s": wall,
            "cpu_s": cpu,
            "dynamic_runs": env.runs,
            "steps": env.steps,
            "ms_per_run_cpu": 1e3 * cpu / env.runs,
            "loss_pct_range": [min(loss), max(loss)] if loss else None,
            "loadavg_before": load0,
            "loadavg_after": load1,
            "target_10s_on_2_cores": (wall <= 10.0) if workers == 2 else None,
        }
        rows.append(row)
        print(
            f"{len(thetas)} angles, {maneuver.name}, tol {args.tol:g} m, {workers} worker(s): "
            f"wall {wall:.2f} s, CPU {cpu:.2f} s, {env.runs} dynamic runs in {env.steps} steps "
            f"({row['ms_per_run_cpu']:.1f} ms CPU per run); margin lost "
            f"{row['loss_pct_range'][0]:.1f}-{row['loss_pct_range'][1]:.1f} %; load "
            f"{load0:.2f} -> {load1:.2f}"
            + (f"; target <= 10 s: {'met' if wall <= 10.0 else 'MISSED'}" if workers == 2 else "")
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"machine": info, "runs": rows}, fh, indent=2)


if __name__ == "__main__":
    main()
