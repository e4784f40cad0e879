"""Lift-off benchmark (issue 4): evaluations/s on 1 and 2 cores, Monte Carlo peak memory."""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import common as cm  # the benches folder is the script's own
import numpy as np

BENCH_DIR = Path(__file__).resolve().parent
SHARED = cm.SHARED  # LADDER_SHARED, ../shared, else tests/data
VEHICLE_PATH = Path(os.environ.get("LADDER_BENCH_VEHICLE", SHARED / "vehicles" / "alpha.toml"))
#: The study of the throughput and memory runs: the ramps' pose (alpha 45 deg, 270 kg) around the
#: rear of the vehicle, default spread (5 % stiffness, 10 kg, 1 mm ground, 0.5 deg).
THETAS_DEG = (90.0, 120.0, 150.0, 180.0)
ALPHA_DEG = 45.0
PAYLOAD = 270.0
TARGET_2CORE = 10_000.0  # lift-off evaluations per second on 2 cores (issue 4)


def _vehicle():
    from ladder_fast.model import sim

    return sim.load_vehicle(VEHICLE_PATH)


def _samples(vehicle, n: int, seed: int = 0):
    """n Monte Carlo samples of the study (poses (n, 3), p (n, 10), e (n, NE)), angles cycling."""
    from ladder_fast.liftoff import montecarlo as mc
    from ladder_fast.model import sim

    plan = mc.StudyPlan(
        vehicle_toml=VEHICLE_PATH.read_text(),
        vehicle_source=str(VEHICLE_PATH),
        p0=vehicle.nominal_p,
        e0=sim.Extensions().vector(),  # the nominal extension vector (its layout: names.py)
        spread=mc.DEFAULT_SPREAD,
        theta=np.radians(THETAS_DEG),
        alpha=math.radians(ALPHA_DEG),
        payload=PAYLOAD,
        length_range=(vehicle.ladder["length_min"], vehicle.ladder["length_max"]),
        seed=seed,
        samples=n,
        block_size=n,
        n_bins=20,
        varied=(),
    )
    p, e, payload, jitter, _ = mc.draw_block(plan, 0)
    theta = np.radians(np.resize(THETAS_DEG, n)) + jitter
    poses = np.column_stack([theta, np.full(n, plan.alpha), payload])
    return poses, p, e


def throughput(n: int, repeats: int, log=print) -> dict:
    """critical_load_batch on n samples with workers=1 and workers=2: median evaluations/s."""
    from ladder_fast.liftoff import liftoff

    vehicle = _vehicle()
    poses, p, e = _samples(vehicle, n)
    liftoff.critical_load_batch(vehicle, poses[:256], p[:256], e[:256], workers=2)  # warm up
    out: dict = {"samples": n, "repeats": repeats}
    for workers in (1, 2):
        rates, cpu = [], []
        for _ in range(repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            res = liftoff.critical_load_batch(vehicle, poses, p, e, workers=workers)
            dt = time.perf_counter() - t0
            cpu.append((time.process_time() - c0) / dt)
            rates.append(n / dt)
        counts = np.bincount(res.status, minlength=4)
        out[f"{workers}_core"] = {
            "evaluations_per_s": statistics.median(rates),
            "evaluations_per_cpu_s": statistics.median(
                r / c for r, c in zip(rates, cpu, strict=True)
            ),
            "us_per_evaluation_per_core": 1e6 * workers / statistics.median(rates),
            "cpu_utilisation": statistics.median(cpu),
        }
        log(
            f"  {workers} core(s): {statistics.median(rates):10,.0f} lift-off evaluations/s "
            f"(median of {repeats}; CPU {statistics.median(cpu):.2f} cores busy)"
        )
    out["statuses"] = dict(zip(liftoff.STATUSES, counts.tolist(), strict=True))
    out["ratio_2_over_1"] = out["2_core"]["evaluations_per_s"] / out["1_core"]["evaluations_per_s"]
    return out


def _status_mb(key: str) -> float:
    """VmRSS (current) or VmHWM (peak) of this process from /proc (MB)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
    return math.nan


def child_memory(n: int) -> None:
    """(In a fresh process) one Monte Carlo study of n samples at one angle; prints JSON: the
    resident set after the imports and at its peak, and the peak of the heap that tracemalloc
    sees during the study (numpy arrays included; the Rust batch allocates per chunk, not per
    sample)."""
    import tracemalloc

    from ladder_fast.liftoff import montecarlo as mc

    vehicle = _vehicle()
    mc.run_montecarlo(vehicle, [120.0], 64, payload=PAYLOAD, seed=0)  # warm caches
    base = _status_mb("VmRSS")
    tracemalloc.start()
    t0 = time.perf_counter()
    r = mc.run_montecarlo(vehicle, [120.0], n, alpha_deg=ALPHA_DEG, payload=PAYLOAD, seed=1)
    wall = time.perf_counter() - t0
    traced = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    print(
        json.dumps(
            {
                "samples": n,
                "rss_after_imports_mb": base,
                "peak_rss_mb": _status_mb("VmHWM"),
                "traced_peak_mb": traced,
                "wall_s": wall,
                "samples_per_s": r.samples_per_s,
                "median_L_crit": r.per_theta[0]["L_crit_quantiles"]["0.5"],
            }
        )
    )


def memory(sizes: list[int], log=print) -> list[dict]:
    rows = []
    for n in sizes:
        log(f"  Monte Carlo study, {n:,} samples (fresh process) ...")
        proc = subprocess.run(
            [sys.executable, __file__, "--child-memory", str(n)],
            capture_output=True,
            text=True,
            check=True,
        )
        row = json.loads(proc.stdout.strip().splitlines()[-1])
        log(
            f"    peak RSS {row['peak_rss_mb']:.1f} MB (after imports "
            f"{row['rss_after_imports_mb']:.1f} MB), peak traced heap of the study "
            f"{row['traced_peak_mb']:.2f} MB, {row['samples_per_s']:,.0f} samples/s, "
            f"median L_crit {row['median_L_crit']:.3f} m"
        )
        rows.append(row)
    return rows


def markdown(tp: dict, mem: list[dict], load: tuple) -> str:
    one, two = tp["1_core"]["evaluations_per_s"], tp["2_core"]["evaluations_per_s"]
    ok = "meets" if two >= TARGET_2CORE else "misses"
    lines = [
        f"Lift-off search (Rust event of the static path), {tp['samples']:,} Monte Carlo samples "
        f"(alpha {ALPHA_DEG:g} deg, {PAYLOAD:g} kg, theta {', '.join(f'{t:g}' for t in THETAS_DEG)}"
        f" deg, default spread); load average at start {load[0]:.2f}:",
        "",
        "| cores | lift-off evaluations/s | per CPU-second | CPU busy (cores) |",
        "|---|---:|---:|---:|",
        f"| 1 | {one:,.0f} | {tp['1_core']['evaluations_per_cpu_s']:,.0f} | "
        f"{tp['1_core']['cpu_utilisation']:.2f} |",
        f"| 2 | {two:,.0f} | {tp['2_core']['evaluations_per_cpu_s']:,.0f} | "
        f"{tp['2_core']['cpu_utilisation']:.2f} |",
        "",
        f"2 cores / 1 core: {tp['ratio_2_over_1']:.2f}x; target >= {TARGET_2CORE:,.0f}/s on 2 "
        f"cores: {ok} it ({two / TARGET_2CORE:.1f}x).",
    ]
    if mem:
        lines += [
            "",
            "Monte Carlo peak memory (one angle, fresh process each; streamed statistics):",
            "",
            "| samples | peak RSS (MB) | RSS after imports (MB) | peak traced heap (MB) | "
            "samples/s |",
            "|---:|---:|---:|---:|---:|",
        ]
        for r in mem:
            lines.append(
                f"| {r['samples']:,} | {r['peak_rss_mb']:.1f} | {r['rss_after_imports_mb']:.1f} | "
                f"{r['traced_peak_mb']:.2f} | {r['samples_per_s']:,.0f} |"
            )
        growth = mem[-1]["peak_rss_mb"] - mem[0]["peak_rss_mb"]
        lines.append("")
        lines.append(
            f"Peak RSS from {mem[0]['samples']:,} to {mem[-1]['samples']:,} samples: "
            f"{growth:+.1f} MB."
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--samples", type=int, default=20_000, help="throughput samples (20000)")
    ap.add_argument("--repeats", type=int, default=3, help="throughput repeats (3)")
    ap.add_argument("--full", action="store_true", help="also the 1e6-sample memory run")
    ap.add_argument("--no-memory", action="store_true", help="skip the memory runs")
    ap.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    ap.add_argument("--child-memory", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child_memory:
        child_memory(args.child_memory)
        return 0
    load = os.getloadavg()
    print(f"{platform.node()}: {os.cpu_count()} cores, load average {load[0]:.2f}")
    if load[0] > 0.5:
        print("warning: other work shares the cores; figures are lower bounds")
    print("throughput:")
    tp = throughput(args.samples, args.repeats)
    mem = [] if args.no_memory else memory([10_000, 100_000] + ([1_000_000] if args.full else []))
    print()
    print(markdown(tp, mem, load))
    if args.json:
        Path(args.json).write_text(
            json.dumps({"load_average": load, "throughput": tp, "memory": mem}, indent=2) + "\n"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
