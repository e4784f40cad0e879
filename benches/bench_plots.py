"""What the figures of `identify --plots` cost (issue 10): the whole command on the bundled
`alpha_sweep_clean` with and without --plots (interleaved runs, wall and CPU time of the child
process), and in one process the figure stage alone (matplotlib import, then the four
residual-panel figures from an identification done beforehand).

    python benches/bench_plots.py                 # ~1 min
    python benches/bench_plots.py --repeats 5
Writes benches/results/bench_plots.json. Aim: the figures under 1 s, well below the
identification's own time.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def run_cli(args: list[str], cwd: Path) -> tuple[float, float]:
    """Wall and CPU seconds (user + system, all threads) of `python -m ladder_fast ARGS`."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "ladder_fast", *args], cwd=cwd, check=True,
                   capture_output=True)  # fmt: skip
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def figure_stage(folder: Path) -> dict:
    """The figure stage alone, in this process: import, then the identify figures."""
    import numpy as np
    from ladder_fast.cli.framework import import_sim, load_recording_arg, load_vehicle
    from ladder_fast.identify import identify
    from ladder_fast.io.sensors import noise_levels, sensor_view
    from ladder_fast.io.vehicles import find_vehicle

    rec = load_recording_arg("alpha_sweep_clean")
    sim = import_sim()
    vehicle = load_vehicle(sim, find_vehicle(None, name=rec.vehicle, recording_path=rec.path))
    result = identify([rec], vehicle, seed=1)
    c0, t0 = time.process_time(), time.perf_counter()
    from ladder_fast.plots.channels import plot_channels

    out = {"import_wall_s": time.perf_counter() - t0, "import_cpu_s": time.process_time() - c0}
    walls, cpus = [], []
    for _ in range(3):
        c0, t0 = time.process_time(), time.perf_counter()
        approx = result.approximations[0]
        fine = np.radians(np.linspace(0.0, 360.0, 361))
        overlays = [(str(d), np.degrees(fine), approx.evaluate(fine, d)) for d in approx.directions]
        rows = np.flatnonzero(~np.isnan(rec.y).all(axis=1))
        plot_channels(
            folder, "bench", np.degrees(np.mod(rec.theta[rows], 2 * np.pi)), "theta (deg)",
            sensor_view(result.simulated[0], rec.sensors), rec.y[rows],
            sigma=noise_levels(rec.sensors.with_vehicle_noise(vehicle.sensors)),
            overlays=overlays,
        )  # fmt: skip
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    out.update({"figures_wall_s": walls, "figures_cpu_s": cpus})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    load_before = os.getloadavg()
    runs: dict[str, list[tuple[float, float]]] = {"without": [], "with": []}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        base = ["identify", "alpha_sweep_clean", "--seed", "1", "--quiet", "--json", "p.json"]
        for _ in range(args.repeats):
            runs["without"].append(run_cli(base, folder))
            runs["with"].append(run_cli([*base, "--plots", "figs"], folder))
        stage = figure_stage(folder)
    summary = {}
    for key, values in runs.items():
        summary[key] = {
            "wall_s": [round(w, 3) for w, _ in values],
            "cpu_s": [round(c, 3) for _, c in values],
            "median_wall_s": round(statistics.median(w for w, _ in values), 3),
            "median_cpu_s": round(statistics.median(c for _, c in values), 3),
        }
    out = {
        "identify_cli": summary,
        "figures_cost_median_cpu_s": round(
            summary["with"]["median_cpu_s"] - summary["without"]["median_cpu_s"], 3
        ),
        "figure_stage": {k: v if isinstance(v, list) else round(v, 3) for k, v in stage.items()},
        "loadavg_before": load_before,
        "loadavg_after": os.getloadavg(),
        "cpus": os.cpu_count(),
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "bench_plots.json").write_text(json.dumps(out, indent=2) + "\n")
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
