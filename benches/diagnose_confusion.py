"""Generated diagnosis cases (tests/effects_injector.py) -> confusion table (markdown).

Every case is a recording synthesised with the simulator and the sensor model, carrying zero,
one or two effects of INTERFACE.md's catalogue at locations and sizes the shared recordings do
not use, on the reference vehicle and on a variant truck (other geometry and masses). Each is
diagnosed blind; a case counts as right when the findings name exactly the effects put in, at
their locations, with every parameter within 20 %; clean cases must come out clean.

    python benches/diagnose_confusion.py                 # all cases (~10-15 min on 2 cores)
    python benches/diagnose_confusion.py --quick         # a third of them
    python benches/diagnose_confusion.py --clean 20      # plus 20 random clean cases
    python benches/diagnose_confusion.py --only ramp     # cases whose name contains "ramp"
    python benches/diagnose_confusion.py --families      # the families beyond the catalogue
Writes benches/results/diagnose_confusion.md and .json.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

import numpy as np

BENCH = Path(__file__).resolve().parent
REPO = BENCH.parent
sys.path.insert(0, str(REPO / "tests"))

import common as cm  # noqa: E402  (the benches folder is the script's own)
import effects_injector as inj  # noqa: E402
from ladder_fast.diagnose import diagnose  # noqa: E402
from ladder_fast.model import sim  # noqa: E402

SHARED = cm.SHARED  # LADDER_SHARED, ../shared, else tests/data
ALPHA_TOML = SHARED / "vehicles" / "alpha.toml"


def E(effect: str, **kw) -> dict:  # noqa: N802
    return {"effect": effect, **kw}


def cases() -> list[dict]:
    """(name, vehicle, test, effects, options)."""
    out = []

    def add(name, test, effects, vehicle="alpha", **opts):
        out.append(
            {"name": name, "vehicle": vehicle, "test": test, "effects": effects, "opts": opts}
        )

    # clean
    add("sweep clean a", "sweep", [], seed=101)
    add(
        "sweep clean b (alpha 40, L 24, 0 kg)",
        "sweep",
        [],
        seed=102,
        alpha_deg=40,
        length=24.0,
        payload=0.0,
    )
    add("ramp clean -135", "liftoff", [], seed=103, theta_deg=-135.0)
    add("ramp clean 160", "liftoff", [], seed=104, theta_deg=160.0)
    add("impulse clean (rigid ladder)", "impulse", [], seed=105)
    # sensor effects
    add(
        "sweep sensor_offset FO_FL",
        "sweep",
        [E("sensor_offset", channel="FO_FL", value=400.0)],
        seed=111,
    )
    add(
        "sweep sensor_offset phi2",
        "sweep",
        [E("sensor_offset", channel="phi2", value=-2e-4)],
        seed=112,
    )
    add("sweep sensor_gain psi3", "sweep", [E("sensor_gain", channel="psi3", value=0.95)], seed=113)
    add(
        "sweep sensor_gain FW_FR",
        "sweep",
        [E("sensor_gain", channel="FW_FR", value=1.05)],
        seed=114,
    )
    add(
        "sweep sensor_drift phi3", "sweep", [E("sensor_drift", channel="phi3", rate=1e-6)], seed=115
    )
    add(
        "sweep sensor_drift FW_RR",
        "sweep",
        [E("sensor_drift", channel="FW_RR", rate=2.0)],
        seed=116,
    )
    add("sweep sensor_lag phi1", "sweep", [E("sensor_lag", channels=["phi1"], tau=1.0)], seed=117)
    add(
        "sweep sensor_lag scales",
        "sweep",
        [E("sensor_lag", channels=list(inj.SENSOR_CHANNELS[:8]), tau=2.5)],
        seed=118,
    )
    add(
        "ramp sensor_offset psi1",
        "liftoff",
        [E("sensor_offset", channel="psi1", value=1.5e-4)],
        seed=119,
        theta_deg=120.0,
    )
    # ground and set-up
    add("sweep setup_offset RR", "sweep", [E("setup_offset", location="RR", value=0.003)], seed=121)
    add("sweep ground_step FL", "sweep", [E("ground_step", location="FL", value=0.004)], seed=122)
    add("sweep ground_step RR", "sweep", [E("ground_step", location="RR", value=-0.003)], seed=123)
    add("sweep ground_slope", "sweep", [E("ground_slope", slope_x=-0.003, slope_y=0.002)], seed=124)
    add(
        "sweep soft_ground FR",
        "sweep",
        [E("soft_ground", location="FR", stiffness_factor=0.2)],
        seed=125,
    )
    add(
        "ramp setup_offset RR",
        "liftoff",
        [E("setup_offset", location="RR", value=0.004)],
        seed=126,
        theta_deg=-150.0,
    )
    add(
        "ramp soft_ground FR",
        "liftoff",
        [E("soft_ground", location="FR", stiffness_factor=0.15)],
        seed=127,
        theta_deg=-150.0,
    )
    add(
        "ramp ground_step FL",
        "liftoff",
        [E("ground_step", location="FL", value=0.003)],
        seed=128,
        theta_deg=135.0,
    )
    # structure
    add(
        "sweep joint_stiffening RR",
        "sweep",
        [E("joint_stiffening", location="RR", k3=3e13)],
        seed=131,
    )
    add(
        "sweep joint_stiffening all",
        "sweep",
        [E("joint_stiffening", location="all", k3=1.5e13)],
        seed=132,
    )
    add(
        "sweep tyre_progressive rear",
        "sweep",
        [E("tyre_progressive", location="rear", k3=8e11)],
        seed=133,
    )
    add(
        "sweep tyre_progressive FL",
        "sweep",
        [E("tyre_progressive", location="FL", k3=1.5e12)],
        seed=134,
    )
    if inj.has_extension("play"):
        add("sweep joint_play RL", "sweep", [E("joint_play", location="RL", play=4e-4)], seed=135)
        add(
            "sweep joint_friction RL",
            "sweep",
            [E("joint_friction", location="RL", friction_torque=4000.0)],
            seed=136,
        )
        add(
            "sweep joint_friction FR small",
            "sweep",
            [E("joint_friction", location="FR", friction_torque=2500.0)],
            seed=137,
        )
    # load
    add("sweep payload_error -60", "sweep", [E("payload_error", value=-60.0)], seed=141)
    add(
        "ramp payload_error +120",
        "liftoff",
        [E("payload_error", value=120.0)],
        seed=142,
        theta_deg=135.0,
    )
    # dynamics
    add(
        "impulse ladder_mode",
        "impulse",
        [E("ladder_mode", freq_hz=0.786, damping_ratio=0.04)],
        seed=151,
    )
    add(
        "impulse unmodelled_mode 2.2 Hz",
        "impulse",
        [
            E("ladder_mode", freq_hz=0.786, damping_ratio=0.025),
            E("unmodelled_mode", freq_hz=2.2, damping_ratio=0.02, load=[0.0, 3.0e4, 0.0]),
        ],
        seed=152,
    )
    # pairs
    add(
        "sweep soft_ground FR + sensor_offset FW_RL",
        "sweep",
        [
            E("soft_ground", location="FR", stiffness_factor=0.2),
            E("sensor_offset", channel="FW_RL", value=300.0),
        ],
        seed=161,
    )
    add(
        "sweep ground_step RR + sensor_drift psi1",
        "sweep",
        [
            E("ground_step", location="RR", value=0.003),
            E("sensor_drift", channel="psi1", rate=5e-7),
        ],
        seed=162,
    )
    add(
        "sweep payload +120 + sensor_gain FO_FL",
        "sweep",
        [E("payload_error", value=120.0), E("sensor_gain", channel="FO_FL", value=0.96)],
        seed=163,
    )
    add(
        "ramp setup_offset FL + sensor_offset phi1",
        "liftoff",
        [
            E("setup_offset", location="FL", value=-0.003),
            E("sensor_offset", channel="phi1", value=2e-4),
        ],
        seed=164,
        theta_deg=150.0,
    )
    # the variant truck
    add("beta sweep clean", "sweep", [], vehicle="beta", seed=171)
    add(
        "beta sweep setup_offset FL",
        "sweep",
        [E("setup_offset", location="FL", value=-0.003)],
        vehicle="beta",
        seed=172,
    )
    add(
        "beta sweep sensor_lag inclinometers",
        "sweep",
        [E("sensor_lag", channels=list(inj.SENSOR_CHANNELS[8:]), tau=0.8)],
        vehicle="beta",
        seed=173,
    )
    add("beta ramp clean", "liftoff", [], vehicle="beta", seed=174, theta_deg=150.0)
    add(
        "beta ramp setup_offset RL",
        "liftoff",
        [E("setup_offset", location="RL", value=-0.003)],
        vehicle="beta",
        seed=175,
        theta_deg=-150.0,
    )
    add(
        "beta ramp soft_ground RR + payload",
        "liftoff",
        [E("soft_ground", location="RR", stiffness_factor=0.25), E("payload_error", value=80.0)],
        vehicle="beta",
        seed=176,
        theta_deg=-150.0,
    )
    return out


def family_cases() -> list[dict]:
    """The families beyond the first catalogue (issue 11: per-location splits of the hinge and
    tyre stiffness, a plate that settles during the test): each on two trucks, at three or more
    sizes and locations, alone and beside a catalogue effect, some on realistic noise."""
    out = []

    def add(name, test, effects, vehicle="alpha", **opts):
        out.append(
            {"name": name, "vehicle": vehicle, "test": test, "effects": effects, "opts": opts}
        )

    coloured = {"white": 1.0, "ar": 1.0, "rho": 0.95}
    # hinge_stiffness: one outrigger's hinge spring factor x kL
    add("hinge FL x1.5", "sweep", [E("hinge_stiffness", location="FL", factor=1.5)], seed=301)
    add(
        "hinge RR x0.6 beta",
        "sweep",
        [E("hinge_stiffness", location="RR", factor=0.6)],
        vehicle="beta",
        seed=302,
    )
    add(
        "hinge RL x2.5",
        "sweep",
        [E("hinge_stiffness", location="RL", factor=2.5)],
        seed=303,
        alpha_deg=40.0,
        length=24.0,
    )
    add(
        "hinge FR x0.7 ramp beta",
        "liftoff",
        [E("hinge_stiffness", location="FR", factor=0.7)],
        vehicle="beta",
        theta_deg=-150.0,
        seed=304,
    )
    add(
        "hinge FR x0.7 + incl offset",
        "sweep",
        [
            E("hinge_stiffness", location="FR", factor=0.7),
            E("sensor_offset", channel="psi2", value=3e-4),
        ],
        seed=305,
    )
    add(
        "hinge RL x1.8 + slope beta",
        "sweep",
        [
            E("hinge_stiffness", location="RL", factor=1.8),
            E("ground_slope", slope_x=0.004, slope_y=-0.005),
        ],
        vehicle="beta",
        seed=306,
    )
    add(
        "hinge FL x1.6 coloured noise",
        "sweep",
        [E("hinge_stiffness", location="FL", factor=1.6)],
        seed=307,
        noise=coloured,
    )
    # tyre_stiffness: one tyre's spring factor x its axle's kW
    add("tyre RR x0.6", "sweep", [E("tyre_stiffness", location="RR", factor=0.6)], seed=311)
    add(
        "tyre FL x1.6 beta",
        "sweep",
        [E("tyre_stiffness", location="FL", factor=1.6)],
        vehicle="beta",
        seed=312,
    )
    add(
        "tyre FR x0.4",
        "sweep",
        [E("tyre_stiffness", location="FR", factor=0.4)],
        seed=313,
        alpha_deg=65.0,
        length=30.0,
    )
    add(
        "tyre RL x0.6 ramp",
        "liftoff",
        [E("tyre_stiffness", location="RL", factor=0.6)],
        theta_deg=150.0,
        seed=314,
    )
    add(
        "tyre RL x0.7 + payload beta",
        "sweep",
        [E("tyre_stiffness", location="RL", factor=0.7), E("payload_error", value=90.0)],
        vehicle="beta",
        seed=315,
    )
    add(
        "tyre FL x1.5 + soft ground RR",
        "sweep",
        [
            E("tyre_stiffness", location="FL", factor=1.5),
            E("soft_ground", location="RR", stiffness_factor=0.2),
        ],
        seed=316,
    )
    add(
        "tyre RR x0.7 coloured noise beta",
        "sweep",
        [E("tyre_stiffness", location="RR", factor=0.7)],
        vehicle="beta",
        seed=317,
        noise=coloured,
    )
    # setup_settling: a plate that sinks (+) or rises steadily
    add("settling FR 5 um/s", "sweep", [E("setup_settling", location="FR", rate=5e-6)], seed=321)
    add(
        "settling RL 10 um/s beta",
        "sweep",
        [E("setup_settling", location="RL", rate=1e-5)],
        vehicle="beta",
        seed=322,
    )
    add(
        "settling RR -3 um/s",
        "sweep",
        [E("setup_settling", location="RR", rate=-3e-6)],
        seed=323,
        alpha_deg=40.0,
        length=24.0,
    )
    add(
        "settling FL 20 um/s ramp",
        "liftoff",
        [E("setup_settling", location="FL", rate=2e-5)],
        theta_deg=150.0,
        seed=324,
    )
    add(
        "settling FL 8 um/s + drift psi1 beta",
        "sweep",
        [
            E("setup_settling", location="FL", rate=8e-6),
            E("sensor_drift", channel="psi1", rate=5e-7),
        ],
        vehicle="beta",
        seed=325,
    )
    add(
        "settling RR 6 um/s + offset RR",
        "sweep",
        [
            E("setup_settling", location="RR", rate=6e-6),
            E("setup_offset", location="RR", value=0.003),
        ],
        seed=326,
    )
    add(
        "settling RL 6 um/s coloured noise",
        "sweep",
        [E("setup_settling", location="RL", rate=6e-6)],
        seed=327,
        noise=coloured,
    )
    # setup_creep: the plate settles towards value with a time constant
    add(
        "creep RL 3 mm tau 40 s",
        "sweep",
        [E("setup_creep", location="RL", value=0.003, tau=40.0)],
        seed=331,
    )
    add(
        "creep FR 2 mm tau 90 s beta",
        "sweep",
        [E("setup_creep", location="FR", value=0.002, tau=90.0)],
        vehicle="beta",
        seed=332,
    )
    add(
        "creep FL -4 mm tau 20 s ramp",
        "liftoff",
        [E("setup_creep", location="FL", value=-0.004, tau=20.0)],
        theta_deg=150.0,
        seed=333,
    )
    add(
        "creep RR 3 mm tau 60 s + gain FO_FL",
        "sweep",
        [
            E("setup_creep", location="RR", value=0.003, tau=60.0),
            E("sensor_gain", channel="FO_FL", value=1.04),
        ],
        seed=334,
    )
    # setup_slip: the plate slips at one time
    add(
        "slip FR 2 mm at 130 s",
        "sweep",
        [E("setup_slip", location="FR", value=0.002, time=130.0)],
        seed=341,
    )
    add(
        "slip RL -3 mm at 250 s beta",
        "sweep",
        [E("setup_slip", location="RL", value=-0.003, time=250.0)],
        vehicle="beta",
        seed=342,
    )
    add(
        "slip RR 3 mm at 40 s ramp",
        "liftoff",
        [E("setup_slip", location="RR", value=0.003, time=40.0)],
        theta_deg=-150.0,
        seed=343,
    )
    add(
        "slip FL 2 mm at 300 s + slope",
        "sweep",
        [
            E("setup_slip", location="FL", value=0.002, time=300.0),
            E("ground_slope", slope_x=-0.003, slope_y=0.004),
        ],
        seed=344,
    )
    return out


def random_clean(n: int, seed: int = 7) -> list[dict]:
    """n clean cases: random test kind, pose and stiffness (0.8..1.25 x nominal)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        test = "sweep" if i % 2 == 0 else "liftoff"
        vehicle = "alpha" if i % 3 else "beta"
        opts = {"seed": 1000 + i, "p_factor": rng.uniform(0.8, 1.25, 10).tolist()}
        if test == "sweep":
            opts.update(
                alpha_deg=float(rng.uniform(35, 65)),
                length=float(rng.uniform(20, 30)),
                payload=float(rng.choice([0.0, 90.0, 180.0, 270.0])),
            )
        else:
            opts.update(theta_deg=float(rng.choice([-150, -135, -120, 120, 135, 150])))
        out.append(
            {
                "name": f"random clean {i}",
                "vehicle": vehicle,
                "test": test,
                "effects": [],
                "opts": opts,
            }
        )
    return out


# ---------------------------------------------------------------------------------------------


def _key_location(e: dict):
    if "location" in e:
        return e["location"]
    if "channel" in e:
        return e["channel"]
    if "channels" in e:
        return ",".join(sorted(e["channels"]))
    return None


def _label(effect: str, loc) -> str:
    if isinstance(loc, list):
        loc = ",".join(sorted(loc))
    return effect if loc is None else f"{effect}@{loc}"


def _params(e: dict) -> dict:
    return {
        k: v
        for k, v in e.items()
        if k not in ("effect", "location", "channel", "channels", "load", "note")
    }


def make_recording(case: dict, vehicles: dict) -> tuple:
    veh = vehicles[case["vehicle"]]
    opts = dict(case["opts"])
    p = veh.nominal_p.copy()
    if "p_factor" in opts:
        p = p * np.asarray(opts.pop("p_factor"))
        p[1] = veh.nominal_p[1]
    maker = {"sweep": inj.make_sweep, "liftoff": inj.make_liftoff, "impulse": inj.make_impulse}[
        case["test"]
    ]
    rec = maker(veh, case["effects"], p=p, name=case["name"].replace(" ", "_"), **opts)
    return veh, rec, p


def judge(case: dict, d) -> dict:
    truth = {_label(e["effect"], _key_location(e)): e for e in case["effects"]}
    # the finding `unexplained` (what is left, located and described) names no effect: judged
    # as before it came, by the effects found
    found = {_label(f.effect, f.location): f for f in d.findings if f.effect != "unexplained"}
    params_ok = True
    for lab, e in truth.items():
        if lab in found:
            for k, v in _params(e).items():
                got = found[lab].params.get(k)
                if got is None or abs(got - v) > 0.2 * abs(v):
                    params_ok = False
    exact = set(truth) == set(found) and params_ok
    if not truth:
        exact = d.verdict == "clean"
    return {
        "truth": sorted(truth) or ["clean"],
        "found": sorted(found) or [d.verdict],
        "verdict": d.verdict,
        "right": bool(exact),
        "params_ok": params_ok,
        "found_params": {k: f.params for k, f in found.items()},
    }


def _family(labels: list[str]) -> str:
    return " + ".join(sorted(lab.split("@")[0] for lab in labels))


def markdown(results: list[dict]) -> str:
    lines = ["# Diagnosis on generated cases", ""]
    n = len(results)
    right = sum(r["right"] for r in results)
    clean = [r for r in results if r["truth"] == ["clean"]]
    fa = sum(1 for r in clean if r["verdict"] != "clean")
    lines.append(
        f"{right} of {n} cases right (effects exactly as put in, at their locations, parameters "
        f"within 20 %; clean ones clean). False alarms on clean cases: {fa} of {len(clean)}."
    )
    lines.append("")
    # confusion: true family (rows) x predicted family (columns)
    rows = sorted({_family(r["truth"]) for r in results})
    cols = sorted({_family(r["found"]) for r in results})
    table = Counter((_family(r["truth"]), _family(r["found"])) for r in results)
    lines.append("## Confusion table (effect families: true rows, diagnosed columns)")
    lines.append("")
    lines.append("| true \\ diagnosed | " + " | ".join(cols) + " |")
    lines.append("|---|" + "---|" * len(cols))
    for rname in rows:
        lines.append(
            f"| {rname} | " + " | ".join(str(table.get((rname, c), "")) for c in cols) + " |"
        )
    lines.append("")
    lines.append("## Every case")
    lines.append("")
    lines.append("| case | truth | diagnosed | verdict | right | s |")
    lines.append("|---|---|---|---|---|---|")
    for r in results:
        lines.append(
            f"| {r['name']} | {', '.join(r['truth'])} | {', '.join(r['found'])} | {r['verdict']} "
            f"| {'yes' if r['right'] else '**no**'} | {r['wall_s']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="every third case")
    ap.add_argument("--clean", type=int, default=0, metavar="N", help="add N random clean cases")
    ap.add_argument("--only", metavar="TEXT", help="cases whose name contains TEXT")
    ap.add_argument(
        "--families",
        action="store_true",
        help="the families beyond the first catalogue instead (hinge_stiffness, "
        "tyre_stiffness, setup_settling, setup_creep, setup_slip); writes diagnose_families.md",
    )
    ap.add_argument(
        "--out", default=str(BENCH / "results" / "diagnose_confusion"), help="output stem"
    )
    args = ap.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="diag_bench_"))
    vehicles = {
        "alpha": sim.load_vehicle(ALPHA_TOML),
        "beta": sim.load_vehicle(inj.variant_vehicle(ALPHA_TOML, tmp, "beta")),
    }
    todo = family_cases() if args.families else cases()
    if args.families and args.out == str(BENCH / "results" / "diagnose_confusion"):
        args.out = str(BENCH / "results" / "diagnose_families")
    if args.quick:
        todo = todo[::3]
    todo += random_clean(args.clean)
    if args.only:
        todo = [c for c in todo if args.only in c["name"]]
    results = []
    started = time.perf_counter()
    for case in todo:
        veh, rec, _ = make_recording(case, vehicles)
        t0 = time.perf_counter()
        d = diagnose(rec, veh)
        res = judge(case, d)
        res.update(
            name=case["name"],
            vehicle=case["vehicle"],
            test=case["test"],
            wall_s=time.perf_counter() - t0,
        )
        results.append(res)
        flag = "ok " if res["right"] else "BAD"
        print(
            f"{flag} {case['name']:<48} {res['wall_s']:6.1f} s  truth {res['truth']}  "
            f"found {res['found']} {res['found_params'] if not res['right'] else ''}",
            flush=True,
        )
    md = markdown(results)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.with_suffix(".md").write_text(md)
    out.with_suffix(".json").write_text(json.dumps(results, indent=1, default=float))
    print(md)
    print(f"total {time.perf_counter() - started:.0f} s; written {out}.md")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
