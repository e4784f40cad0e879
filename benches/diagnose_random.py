"""A seeded random diagnosis campaign: random trucks, tests, stiffness, effects, sizes.

Every case draws a vehicle (alpha or one of several variant trucks of tests/effects_injector.py's
variant_vehicle: other geometry, masses, track width), a test (a sweep most often, a lift-off ramp
at a swing angle of magnitude 110..165 deg, an impulse test sometimes), a true stiffness (the
nominal one x U(0.85, 1.2), kG fixed) and 0, 1 or 2 effects from the whole catalogue at a random
location with a random, physically plausible size (the nonlinear stiffenings are calibrated on the
force change they cause). It is diagnosed blind and judged as benches/diagnose_confusion.py does:
the findings must name exactly the effects put in, at their locations, with every parameter within
20 %; clean cases must come out clean.

    python benches/diagnose_random.py --n 30 --seed 1
    python benches/diagnose_random.py --n 20 --only-family soft_ground
Writes benches/results/diagnose_random.md and .json.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH))

import diagnose_confusion as conf  # noqa: E402
from diagnose_confusion import ALPHA_TOML, E, inj  # noqa: E402
from ladder_fast.diagnose import diagnose  # noqa: E402
from ladder_fast.io.sensors import noise_levels  # noqa: E402
from ladder_fast.model import sim  # noqa: E402
from ladder_fast.names import SENSOR_CHANNELS  # noqa: E402

CORNERS = ("RR", "RL", "FR", "FL")
#: variant trucks: name -> keyword arguments of variant_vehicle
VARIANTS = {
    "beta": {},  # the default variant: longer and heavier
    "short_light": {
        "length_factor": 0.92,
        "mass_factor": 0.85,
        "outrigger_length": 2.1,
        "pivot_y_factor": 1.0,
        "preload_factor": 0.85,
        "kL": "1.8e7",
        "kWR": "0.9e6",
        "kWF": "3.6e6",
    },
    "long_heavy": {
        "length_factor": 1.2,
        "mass_factor": 1.3,
        "outrigger_length": 2.8,
        "preload_factor": 1.35,
        "kL": "2.8e7",
        "cage_mass": "320.0",
    },
    "wide_track": {
        "length_factor": 1.0,
        "mass_factor": 1.05,
        "outrigger_length": 2.4,
        "pivot_y_factor": 1.0,
        "track_factor": 1.15,
        "preload_factor": 1.1,
        "h": "0.45",
    },
    "narrow_track": {
        "length_factor": 1.05,
        "mass_factor": 0.95,
        "outrigger_length": 2.3,
        "pivot_y_factor": 1.0,
        "track_factor": 0.88,
        "preload_factor": 1.0,
    },
}
STATIC_EFFECTS = (
    "sensor_offset",
    "sensor_gain",
    "sensor_drift",
    "sensor_lag",
    "setup_offset",
    "ground_step",
    "ground_slope",
    "soft_ground",
    "joint_friction",
    "joint_play",
    "joint_stiffening",
    "tyre_progressive",
    "payload_error",
)
#: effects that need a reversal of the load path (a sweep there and back) to show
SWEEP_ONLY = ("joint_friction", "joint_play")
LAG_GROUPS = {
    "inclinometers": list(SENSOR_CHANNELS[8:16]),
    "scales": list(SENSOR_CHANNELS[:8]),
    "phi": list(SENSOR_CHANNELS[8:12]),
    "psi": list(SENSOR_CHANNELS[12:16]),
}


def _signed(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi) * rng.choice([-1.0, 1.0]))


def _test_poses(case: dict) -> np.ndarray:
    """The test's static poses on a coarse grid (for calibrating sizes)."""
    o = case["opts"]
    if case["test"] == "sweep":
        t = np.arange(0.0, 360.0, 1.0)
        return inj.sweep_poses(t, math.radians(o["alpha_deg"]), o["length"], o["payload"])
    n = 121
    length = np.linspace(16.0, 28.0, n)
    return np.column_stack(
        [
            np.full(n, math.radians(o["theta_deg"])),
            np.full(n, math.radians(45.0)),
            length,
            np.full(n, 270.0),
            np.zeros(n),
        ]
    )


def _calibrated_k3(veh, case, p, effect, location, rng) -> float:
    """k3 such that the largest change of a scale reading is U(8, 30) noise sigmas."""
    poses = _test_poses(case)
    y0 = np.asarray(sim.simulate_static(veh, poses, p, inj._extensions(veh, [])).y)
    k_ref = 1e13 if effect == "joint_stiffening" else 1e12
    ext = inj._extensions(veh, [E(effect, location=location, k3=k_ref)])
    y1 = np.asarray(sim.simulate_static(veh, poses, p, ext).y)
    sigma = noise_levels(inj.sensors_for(veh, 0.1))[:8]
    dev = float(np.max(np.abs(y1[:, :8] - y0[:, :8]) / sigma[None, :]))
    target = rng.uniform(8.0, 30.0)
    k3 = k_ref * target / max(dev, 1e-9)
    # the cubic term is not quite linear in its effect: one correction step
    ext = inj._extensions(veh, [E(effect, location=location, k3=k3)])
    y2 = np.asarray(sim.simulate_static(veh, poses, p, ext).y)
    dev2 = float(np.max(np.abs(y2[:, :8] - y0[:, :8]) / sigma[None, :]))
    return float(k3 * target / max(dev2, 1e-9))


def draw_effect(name: str, rng, veh, case: dict, p: np.ndarray) -> dict:
    sigma = noise_levels(inj.sensors_for(veh, 0.1))
    duration = 360.0 if case["test"] == "sweep" else 120.0
    if case["test"] == "impulse":
        duration = 20.0
    if name in ("sensor_offset", "sensor_gain", "sensor_drift"):
        chan = str(rng.choice(SENSOR_CHANNELS[:16]))
        s = float(sigma[SENSOR_CHANNELS.index(chan)])
        if name == "sensor_offset":
            return E(name, channel=chan, value=_signed(rng, 5.0, 30.0) * s)
        if name == "sensor_gain":
            return E(name, channel=chan, value=1.0 + _signed(rng, 0.02, 0.06))
        return E(name, channel=chan, rate=_signed(rng, 8.0, 40.0) * s / duration)
    if name == "sensor_lag":
        if rng.uniform() < 0.5:
            chans = LAG_GROUPS[str(rng.choice(list(LAG_GROUPS)))]
        else:
            chans = [str(rng.choice(SENSOR_CHANNELS[:16]))]
        return E(name, channels=chans, tau=float(rng.uniform(0.5, 3.0)))
    corner = str(rng.choice(CORNERS))
    if name == "setup_offset":
        return E(name, location=corner, value=_signed(rng, 0.001, 0.005))
    if name == "ground_step":
        return E(name, location=corner, value=_signed(rng, 0.002, 0.005))
    if name == "ground_slope":
        return E(name, slope_x=_signed(rng, 0.002, 0.008), slope_y=_signed(rng, 0.002, 0.008))
    if name == "soft_ground":
        return E(name, location=corner, stiffness_factor=float(rng.uniform(0.05, 0.4)))
    if name == "joint_friction":
        return E(name, location=corner, friction_torque=float(rng.uniform(2000.0, 8000.0)))
    if name == "joint_play":
        return E(name, location=corner, play=float(rng.uniform(2e-4, 8e-4)))
    if name == "joint_stiffening":
        loc = "all" if rng.uniform() < 0.25 else corner
        return E(name, location=loc, k3=_calibrated_k3(veh, case, p, name, loc, rng))
    if name == "tyre_progressive":
        loc = str(rng.choice(["rear", "front", *CORNERS]))
        return E(name, location=loc, k3=_calibrated_k3(veh, case, p, name, loc, rng))
    if name == "payload_error":
        payload = case["opts"].get("payload", 270.0)
        v = _signed(rng, 40.0, 150.0)
        if payload + v < 0:
            v = -v
        return E(name, value=v)
    raise ValueError(name)


def draw_case(i: int, rng, vehicles: dict, only_family: str | None = None) -> dict:
    vname = "alpha" if rng.uniform() < 0.4 else str(rng.choice(list(VARIANTS)))
    veh = vehicles[vname]
    u = rng.uniform()
    test = "sweep" if u < 0.6 else ("liftoff" if u < 0.9 else "impulse")
    if only_family in SWEEP_ONLY:
        test = "sweep"
    elif only_family in ("ladder_mode", "unmodelled_mode"):
        test = "impulse"
    opts: dict = {"seed": 5000 + i}
    if test == "sweep":
        opts.update(
            alpha_deg=float(rng.uniform(35, 65)),
            length=float(rng.uniform(20, 30)),
            payload=float(rng.choice([90.0, 180.0, 270.0])),
        )
    elif test == "liftoff":
        opts.update(theta_deg=_signed(rng, 110.0, 165.0))
    factor = rng.uniform(0.85, 1.2, 10)
    factor[1] = 1.0
    p = veh.nominal_p * factor
    case = {"vehicle": vname, "test": test, "opts": opts}
    effects: list[dict] = []
    if test == "impulse":
        n_eff = int(rng.choice([0, 1, 1, 2])) if only_family is None else 1
        f_lad = _ladder_freq(veh, 24.0) * rng.uniform(0.85, 1.15)
        lad = E("ladder_mode", freq_hz=float(f_lad), damping_ratio=float(rng.uniform(0.015, 0.05)))
        if n_eff >= 1 and only_family != "unmodelled_mode":
            effects.append(lad)
        if n_eff == 2 or only_family == "unmodelled_mode":
            if not effects:
                effects.append(lad)
            effects.append(
                E(
                    "unmodelled_mode",
                    freq_hz=float(rng.uniform(1.5, 4.0)),
                    damping_ratio=float(rng.uniform(0.01, 0.04)),
                    load=[0.0, _signed(rng, 1.5e4, 4e4), 0.0],
                )
            )
    else:
        if only_family is not None:
            n_eff = 1 if rng.uniform() < 0.6 else 2
        else:
            n_eff = int(rng.choice([0, 1, 1, 2], p=[0.33, 0.27, 0.2, 0.2]))
        pool = [e for e in STATIC_EFFECTS if test == "sweep" or e not in SWEEP_ONLY]
        names: list[str] = []
        if only_family is not None:
            names.append(only_family)
        while len(names) < n_eff:
            cand = str(rng.choice(pool))
            if cand not in names:
                names.append(cand)
        effects = [draw_effect(nm, rng, veh, case, p) for nm in names]
    labels = [conf._label(e["effect"], conf._key_location(e)) for e in effects]
    case.update(
        name=f"r{i:03d} {vname} {test} " + (" + ".join(labels) if labels else "clean"),
        effects=effects,
    )
    case["opts"]["p_factor"] = factor.tolist()
    return case


def _ladder_freq(veh, length: float) -> float:
    lad = veh.ladder
    return float(lad["mode_freq_ref"]) * (float(lad["mode_length_ref"]) / length) ** float(
        lad["mode_freq_exponent"]
    )


def _classify(case: dict, res: dict) -> str:
    if res["right"]:
        return "right"
    if not case["effects"]:
        return "false alarm"
    truth, found = set(res["truth"]), set(res["found"]) - {"clean", "unexplained", "explained"}
    if truth == found:
        return "wrong size"
    t_eff = {lab.split("@")[0] for lab in truth}
    f_eff = {lab.split("@")[0] for lab in found}
    if not found:
        return "missed"
    if t_eff == f_eff:
        return "wrong location"
    if t_eff & f_eff or truth & found:
        return "partly"
    return "wrong effect"


def markdown(results: list[dict], args) -> str:
    n = len(results)
    right = sum(r["right"] for r in results)
    clean = [r for r in results if r["truth"] == ["clean"]]
    fa = sum(1 for r in clean if r["verdict"] != "clean")
    kinds = defaultdict(int)
    for r in results:
        kinds[r["class"]] += 1
    lines = [
        "# Random diagnosis campaign",
        "",
        f"`python benches/diagnose_random.py --n {args.n} --seed {args.seed}"
        + (f" --only-family {args.only_family}" if args.only_family else "")
        + "`",
        "",
        f"**{right} of {n} right** (effects exactly as put in, at their locations, parameters "
        f"within 20 %; clean ones clean). False alarms on clean cases: {fa} of {len(clean)}.",
        "",
        "| outcome | cases |",
        "|---|---|",
    ]
    for k in ("right", "false alarm", "missed", "wrong location", "wrong size", "partly"):
        lines.append(f"| {k} | {kinds.get(k, 0)} |")
    lines.append(f"| wrong effect | {kinds.get('wrong effect', 0)} |")
    lines += ["", "## Per effect family (cases containing it)", "", "| family | right | of |"]
    lines.append("|---|---|---|")
    fam = defaultdict(lambda: [0, 0])
    for r in results:
        for lab in r["truth"]:
            f = lab.split("@")[0]
            fam[f][1] += 1
            fam[f][0] += int(r["right"])
    for f in sorted(fam):
        lines.append(f"| {f} | {fam[f][0]} | {fam[f][1]} |")
    lines += ["", "## Every case", "", "| case | truth | diagnosed | outcome | s |"]
    lines.append("|---|---|---|---|---|")
    for r in results:
        lines.append(
            f"| {r['name']} | {', '.join(r['truth'])} | {', '.join(r['found'])} | "
            f"{r['class'] if r['right'] else '**' + r['class'] + '**'} | {r['wall_s']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--n", type=int, default=30, help="number of cases")
    ap.add_argument("--seed", type=int, default=1, help="campaign seed")
    ap.add_argument("--only-family", metavar="EFFECT", help="every case carries this effect")
    ap.add_argument("--start", type=int, default=0, help="skip the first cases (still drawn)")
    ap.add_argument("--out", default=str(BENCH / "results" / "diagnose_random"), help="stem")
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="diag_random_"))
    vehicles = {"alpha": sim.load_vehicle(ALPHA_TOML)}
    for name, kw in VARIANTS.items():
        vehicles[name] = sim.load_vehicle(inj.variant_vehicle(ALPHA_TOML, tmp, name, **kw))
    rng = np.random.default_rng(args.seed)
    cases = [draw_case(i, rng, vehicles, args.only_family) for i in range(args.n)]
    results = []
    started = time.perf_counter()
    for case in cases[args.start :]:
        veh, rec, _ = conf.make_recording(case, vehicles)
        t0 = time.perf_counter()
        d = diagnose(rec, veh)
        res = conf.judge(case, d)
        res.update(
            name=case["name"],
            vehicle=case["vehicle"],
            test=case["test"],
            effects=case["effects"],
            wall_s=time.perf_counter() - t0,
        )
        res["class"] = _classify(case, res)
        results.append(res)
        flag = "ok " if res["right"] else "BAD"
        truth_p = {
            conf._label(e["effect"], conf._key_location(e)): conf._params(e)
            for e in case["effects"]
        }
        print(
            f"{flag} {case['name']:<64} {res['wall_s']:6.1f} s  found {res['found']} "
            + (
                "" if res["right"] else f"[{res['class']}] true {truth_p} got {res['found_params']}"
            ),
            flush=True,
        )
    md = markdown(results, args)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text(md)
    out.with_suffix(".json").write_text(json.dumps(results, indent=1, default=float))
    print(md)
    print(f"total {time.perf_counter() - started:.0f} s; written {out}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
