"""Test-side effect injector: synthesises recordings that carry effects of the catalogue, with the
simulator and sensors.synthesize_recording. Written separately from the diagnosis (it must not
import ladder_fast.diagnose): each effect is implemented here from INTERFACE.md's table on its
own, so that a shared mistake cannot make a test pass.

An effect is a dict as in KEYS.json: {"effect": name, "location"/"channel"/"channels": ...,
parameters...}. `make_sweep`, `make_liftoff` and `make_impulse` return a Recording.

Realistic noise (`noise=` of make_sweep / make_liftoff, see `REALISTIC_NOISE_KEYS`): instead of
the sensor model's white noise, coloured (autoregressive) noise, a level other than the declared
one, a slow wander per sensor, spikes on one channel and quantisation, as real recordings have
them. The sidecar still declares the vehicle file's noise.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
from ladder_fast.io.recording import Recording, SensorSettings
from ladder_fast.io.sensors import synthesize_recording
from ladder_fast.model import sim
from ladder_fast.names import SENSOR_CHANNELS

CORNERS = ("RR", "RL", "FR", "FL")
AXLES = {"rear": (0, 1), "front": (2, 3)}
PLANT_EFFECTS = {
    "setup_offset",
    "ground_step",
    "ground_slope",
    "soft_ground",
    "joint_friction",
    "joint_play",
    "joint_stiffening",
    "tyre_progressive",
    "payload_error",
    "hinge_stiffness",
    "tyre_stiffness",
    "setup_settling",
    "setup_creep",
    "setup_slip",
    "hinge_damping",
    "ground_damping",
    "tyre_damping",
}
#: a plate's set-up that changes during the test: its ground height at time s from the start
TIMED_SETUP = {
    "setup_settling": lambda e, s: e["rate"] * s,
    "setup_creep": lambda e, s: e["value"] * (1.0 - np.exp(-s / e["tau"])),
    "setup_slip": lambda e, s: np.where(s >= e["time"], e["value"], 0.0),  # a sharp step
}
SENSOR_EFFECTS = {"sensor_offset", "sensor_gain", "sensor_drift", "sensor_lag"}


def has_extension(name: str) -> bool:
    """Does the simulator's Extensions have this field (friction and play arrive with H11)?"""
    return name in {f.name for f in dataclasses.fields(sim.Extensions)}


# ---------------------------------------------------------------------------------------------
# Vehicles


def variant_vehicle(
    base_toml: Path,
    folder: Path,
    name: str = "beta",
    *,
    length_factor: float = 1.1,
    mass_factor: float = 1.15,
    outrigger_length: float = 2.6,
    pivot_y_factor: float = 1.2,
    preload_factor: float = 1.2,
    track_factor: float = 1.0,
    **changes,
) -> Path:
    """A variant of a vehicle file written into folder/NAME.toml: other geometry and masses.

    Changes by default (a heavier, longer truck): chassis lengths x1.1 (length_factor), body
    masses x1.15 (mass_factor), outrigger length 2.6 m (outrigger_length) and pivots 0.1 m
    further out (pivot_y_factor), tyre preloads x1.2 (preload_factor), front tyres further
    forward, nominal stiffness scaled; track_factor scales the lateral (y) positions of the
    wheels and pivots (default 1: unchanged). Keyword arguments override single scalars by
    key path, e.g. `h=0.4`.
    """
    text = Path(base_toml).read_text()
    text = re.sub(r'^name = ".*"', f'name = "{name}"', text, count=1, flags=re.M)

    def scale_list(match, factor):
        values = [float(v) * factor for v in match.group(2).split(",")]
        return match.group(1) + ", ".join(f"{v:.6g}" for v in values) + "]"

    text = re.sub(
        r"^(lengths = \[)([^\]]*)\]", lambda m: scale_list(m, length_factor), text, flags=re.M
    )
    text = re.sub(
        r"^(mass = )([0-9.]+)(\s*#?.*)$",
        lambda m: f"{m.group(1)}{float(m.group(2)) * mass_factor:.6g}{m.group(3)}",
        text,
        flags=re.M,
    )
    text = re.sub(r"^length = 2\.3", f"length = {outrigger_length:g}", text, flags=re.M)
    text = re.sub(
        r"^(pivot = \[)([^,]+), ([^,]+), ([^\]]+)\]",
        lambda m: (
            f"{m.group(1)}{m.group(2)}, "
            f"{float(m.group(3)) * pivot_y_factor * track_factor:.6g}, {m.group(4)}]"
        ),
        text,
        flags=re.M,
    )
    text = re.sub(
        r"^(preload = )([0-9.]+)",
        lambda m: f"{m.group(1)}{float(m.group(2)) * preload_factor:.6g}",
        text,
        flags=re.M,
    )
    text = text.replace("point = [0.3, -1.0, -0.9]", "point = [0.45, -1.05, -0.9]")
    text = text.replace("point = [0.3, 1.0, -0.9]", "point = [0.45, 1.05, -0.9]")
    if track_factor != 1.0:
        text = re.sub(
            r"^(point = \[)([^,]+), ([^,]+), ([^\]]+)\]",
            lambda m: (
                f"{m.group(1)}{m.group(2)}, {float(m.group(3)) * track_factor:.6g}, {m.group(4)}]"
            ),
            text,
            flags=re.M,
        )
    text = re.sub(r"^kL = [0-9.e+]+", "kL = 2.4e7", text, flags=re.M)
    text = re.sub(r"^kWR = [0-9.e+]+", "kWR = 1.3e6", text, flags=re.M)
    text = re.sub(r"^kWF = [0-9.e+]+", "kWF = 4.6e6", text, flags=re.M)
    for key, value in changes.items():
        text = re.sub(rf"^{key} = [^#\n]+", f"{key} = {value} ", text, flags=re.M)
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / f"{name}.toml"
    out.write_text(text)
    return out


# ---------------------------------------------------------------------------------------------
# Effects


#: damping effects (dynamic tests) -> the simulator's factor per location
DAMPINGS = {
    "hinge_damping": "hinge_damping_factor",
    "ground_damping": "ground_damping_factor",
    "tyre_damping": "tyre_damping_factor",
}


def _corner(effect: dict) -> int:
    return CORNERS.index(effect["location"])


def _extensions(vehicle: sim.Vehicle, effects: list[dict]) -> sim.Extensions:
    """The plant effects as the simulator's model extensions (MODEL.md + INTERFACE.md)."""
    ground = np.zeros(8)  # plates RR RL FR FL, tyres RR RL FR FL (m, up)
    kg = np.ones(4)
    jk3 = np.zeros(4)
    tk3 = np.zeros(4)
    friction = np.zeros(4)
    stick = None
    play = np.zeros(4)
    hinge = np.ones(4)
    tyre = np.ones(4)
    damping = {k: np.ones(4) for k in DAMPINGS.values()}
    for e in effects:
        kind = e["effect"]
        if kind == "setup_offset":
            # the plate was set `value` lower = pressed harder: as if the ground were higher
            ground[_corner(e)] += e["value"]
        elif kind == "ground_step":
            ground[4 + _corner(e)] += e["value"]
        elif kind == "ground_slope":
            pts = vehicle.contact_points()
            ground += e.get("slope_x", 0.0) * pts[:, 0] + e.get("slope_y", 0.0) * pts[:, 1]
        elif kind == "soft_ground":
            kg[_corner(e)] *= e["stiffness_factor"]
        elif kind == "joint_stiffening":
            idx = range(4) if e["location"] == "all" else [_corner(e)]
            for m in idx:
                jk3[m] += e["k3"]
        elif kind == "tyre_progressive":
            loc = e["location"]
            idx = AXLES[loc] if loc in AXLES else [_corner(e)]
            for j in idx:
                tk3[j] += e["k3"]
        elif kind == "joint_friction":
            friction[_corner(e)] = e["friction_torque"]
            stick = e.get("stick_stiffness")
        elif kind == "joint_play":
            play[_corner(e)] = e["play"]
        elif kind == "hinge_stiffness":
            hinge[_corner(e)] *= e["factor"]
        elif kind == "tyre_stiffness":
            tyre[_corner(e)] *= e["factor"]
        elif kind in DAMPINGS:
            idx = range(4) if e["location"] == "all" else [_corner(e)]
            for m in idx:
                damping[DAMPINGS[kind]][m] *= e["factor"]
    fields = {
        "ground_outrigger": ground[:4],
        "ground_wheel": ground[4:],
        "kG_factor": kg,
        "joint_k3": jk3,
        "tyre_k3": tk3,
    }
    if np.any(hinge != 1.0) or np.any(tyre != 1.0):
        fields["hinge_factor"] = hinge
        fields["tyre_factor"] = tyre
    for name, factors in damping.items():
        if np.any(factors != 1.0):
            fields[name] = factors
    if np.any(friction):
        if not has_extension("friction_torque"):
            raise RuntimeError("the simulator has no joint friction yet (H11)")
        fields["friction_torque"] = friction
        if stick is not None and has_extension("stick_stiffness"):
            fields["stick_stiffness"] = np.full(4, float(stick))
    if np.any(play):
        if not has_extension("play"):
            raise RuntimeError("the simulator has no joint play yet (H11)")
        fields["play"] = play
    return sim.Extensions(**fields)


def _plant_outputs(
    vehicle: sim.Vehicle, poses: np.ndarray, t: np.ndarray, p, effects: list[dict]
) -> np.ndarray:
    """Model outputs (m, 16) along the poses at times t with the plant effects; a plate whose
    set-up changes during the test (TIMED_SETUP) as a ground height under it that changes with
    the time from t[0] (+ = pressed harder, as setup_offset)."""
    plant = [e for e in effects if e["effect"] in PLANT_EFFECTS]
    ext = _extensions(vehicle, plant)
    timed = [e for e in plant if e["effect"] in TIMED_SETUP]
    rows = None
    if timed:
        rows = np.repeat(ext.vector()[None, :], len(t), axis=0)
        for e in timed:  # e[0..4]: ground height under plate m (docs/CONTRACT.md)
            rows[:, _corner(e)] += TIMED_SETUP[e["effect"]](e, t - t[0])
    return np.asarray(sim.simulate_static(vehicle, poses, p, ext, ext_rows=rows).y)


def _sensor_effects(y: np.ndarray, t: np.ndarray, effects: list[dict], plate: float) -> np.ndarray:
    """Sensor effects on the model outputs y (m, 16) at times t, before noise and rounding.
    Order: lag (the sensing element), then gain, offset and drift (the electronics)."""
    y = y.copy()
    y[:, :4] += plate  # a scale weighs the plate too
    for e in effects:
        if e["effect"] != "sensor_lag":
            continue
        tau = float(e["tau"])
        cols = [SENSOR_CHANNELS.index(c) for c in e["channels"]]
        out = y[:, cols].copy()
        # exact response of dx/dt = (u - x)/tau to u held constant over each step (ZOH):
        # a different discretisation from the diagnosis on purpose
        for k in range(1, len(t)):
            a = math.exp(-(t[k] - t[k - 1]) / tau)
            out[k] = a * out[k - 1] + (1.0 - a) * y[k - 1, cols]
        y[:, cols] = out
    for e in effects:
        kind = e["effect"]
        if kind not in ("sensor_gain", "sensor_offset", "sensor_drift"):
            continue
        c = SENSOR_CHANNELS.index(e["channel"])
        if kind == "sensor_gain":
            y[:, c] *= e["value"]
        elif kind == "sensor_offset":
            y[:, c] += e["value"]
        else:
            y[:, c] += e["rate"] * (t - t[0])
    y[:, :4] -= plate
    return y


def sensors_for(vehicle: sim.Vehicle, incl_log_period: float) -> SensorSettings:
    return SensorSettings.from_vehicle(vehicle.sensors, incl_log_period=incl_log_period)


#: The keys of a realistic-noise specification (all optional):
#: white: level of white noise, a factor on the declared noise std (default 1; 0 = none);
#: ar, rho: level (factor on the declared std) and lag-1 coefficient per logger tick of an AR(1)
#:   process in time, independent per channel, read by each channel at its own samples;
#: wander: peak amplitude of a slow per-sensor wander (a random smooth curve: a ramp plus a
#:   half and a full cosine over the test, as a temperature change makes), in units of the
#:   declared reading sigma; wander_channels: the channels it affects (default the inclinometers);
#: spikes: {"channel", "count", "size"}: isolated readings off by size declared sigmas (random
#:   sign) on one channel (a logger fault);
#: quant: factor on the sidecar's resolutions for the rounding (default 1: the sensor model's).
REALISTIC_NOISE_KEYS = ("white", "ar", "rho", "wander", "wander_channels", "spikes", "quant")
INCLINOMETERS = tuple(SENSOR_CHANNELS[8:16])


def _declared(sensors: SensorSettings) -> tuple[np.ndarray, np.ndarray]:
    """(16,) declared noise std before rounding and (16,) resolution, per channel in y order."""
    std = np.r_[np.full(8, sensors.scale_noise), np.full(8, sensors.incl_noise)]
    res = np.r_[np.full(8, sensors.scale_resolution), np.full(8, sensors.incl_resolution)]
    return std, res


def noise_level_of(spec: dict, sensors: SensorSettings) -> dict[str, float]:
    """The standard deviation of the stationary noise a channel gets from `spec` (white and AR
    together, plus the rounding, res^2 / 12), by channel: what a noise estimate should find."""
    std, res = _declared(sensors)
    var = (spec.get("white", 1.0) ** 2 + spec.get("ar", 0.0) ** 2) * std**2
    var = var + (spec.get("quant", 1.0) * res) ** 2 / 12.0
    return dict(zip(SENSOR_CHANNELS, np.sqrt(var).tolist(), strict=True))


def add_realistic_noise(
    rec: Recording, sensors: SensorSettings, spec: dict, rng: np.random.Generator
) -> Recording:
    """Realistic noise on a recording whose readings are the exact (unrounded, noise-free) model
    as the sensors see it: white + AR(1) + wander + spikes, then rounding and the scales floored
    at 0 as the sensor model has it. Returns a new Recording with the declared `sensors`."""
    unknown = set(spec) - set(REALISTIC_NOISE_KEYS)
    if unknown:
        raise ValueError(f"unknown realistic-noise keys {sorted(unknown)}")
    data = rec.data.copy()
    t = rec.t
    n = len(t)
    std, res = _declared(sensors)
    level = np.sqrt(std**2 + res**2 / 12.0)  # the declared sigma of a reading
    rho = float(spec.get("rho", 0.0))
    ar = float(spec.get("ar", 0.0))
    wander = float(spec.get("wander", 0.0))
    wander_ch = spec.get("wander_channels", INCLINOMETERS)
    u = (t - t[0]) / max(float(t[-1] - t[0]), 1e-12)
    first = list(rec.columns).index(SENSOR_CHANNELS[0])
    for i, ch in enumerate(SENSOR_CHANNELS):
        j = first + i
        have = ~np.isnan(data[:, j])
        if not have.any():
            continue
        noise = rng.normal(0.0, spec.get("white", 1.0) * std[i], n)
        if ar > 0:
            # stationary AR(1) on the logger ticks: x_k = rho x_{k-1} + sqrt(1 - rho^2) e_k
            e = rng.normal(0.0, ar * std[i] * math.sqrt(1.0 - rho**2), n)
            x = np.empty(n)
            x[0] = rng.normal(0.0, ar * std[i])
            for k in range(1, n):
                x[k] = rho * x[k - 1] + e[k]
            noise += x
        if wander > 0 and ch in wander_ch:
            a, b, c = rng.normal(size=3)
            phase = rng.uniform(0.0, 2 * np.pi)
            w = a * (u - 0.5) + b * np.cos(np.pi * u) + c * np.cos(2 * np.pi * u + phase)
            noise += wander * level[i] * w / max(float(np.max(np.abs(w))), 1e-12)
        data[have, j] += noise[have]
    sp = spec.get("spikes")
    if sp:
        i = SENSOR_CHANNELS.index(sp["channel"])
        j = first + i
        rows = np.flatnonzero(~np.isnan(data[:, j]))
        # isolated: at least 20 samples apart, away from the ends
        picks: list[int] = []
        while len(picks) < int(sp["count"]):
            k = int(rng.integers(5, len(rows) - 5))
            if all(abs(k - q) > 20 for q in picks):
                picks.append(k)
        sign = rng.choice([-1.0, 1.0], len(picks))
        data[rows[picks], j] += sign * float(sp["size"]) * level[i]
    q = spec.get("quant", 1.0)
    for i in range(len(SENSOR_CHANNELS)):
        j = first + i
        data[:, j] = np.round(data[:, j] / (q * res[i])) * (q * res[i])
        if i < 8:
            data[:, j] = np.maximum(data[:, j], 0.0)
    sidecar = dict(rec.sidecar)
    sidecar["sensors"] = sensors.to_sidecar(sidecar.get("sensors"))
    return dataclasses.replace(rec, data=data, sensors=sensors, sidecar=sidecar)


def _synthesize(
    vehicle: sim.Vehicle,
    name: str,
    test: str,
    t_log: np.ndarray,
    poses_log: np.ndarray,
    t_fine: np.ndarray,
    poses_fine: np.ndarray,
    p: np.ndarray,
    effects: list[dict],
    incl_log_period: float,
    seed: int,
    noise: dict | None = None,
) -> Recording:
    payload_extra = sum(e["value"] for e in effects if e["effect"] == "payload_error")
    plant_poses = poses_fine.copy()
    plant_poses[:, 3] += payload_extra
    y = _plant_outputs(vehicle, plant_poses, t_fine, p, effects)
    sensors = sensors_for(vehicle, incl_log_period)
    y = _sensor_effects(y, t_fine, effects, sensors.plate_weight)
    rng = np.random.default_rng(seed)
    exact = sensors
    if noise is not None:
        # the exact model as the sensors see it (no noise, rounding far below the noise) ...
        exact = dataclasses.replace(
            sensors,
            scale_noise=None,
            incl_noise=None,
            scale_resolution_kg=1e-9,
            incl_resolution=1e-15,
        )
    rec = synthesize_recording(
        name,
        t_log,
        poses_log,
        y,
        exact,
        vehicle=vehicle.name,
        test=test,
        t_y=t_fine,
        scale_phase=float(rng.uniform(0.0, sensors.scale_period)),
        incl_sample_period=float(vehicle.sensors["incl_period"]),
        rng=rng,
        notes=f"synthesised by tests/effects_injector.py: {effects}, noise {noise}",
    )
    if noise is None:
        return rec
    # ... then the realistic noise and the rounding of the declared sensors
    return add_realistic_noise(rec, sensors, noise, rng)


def sweep_poses(
    t: np.ndarray, alpha: float, length: float, payload: float, rate_deg: float = 2.0
) -> np.ndarray:
    """theta from 0 to 2 pi at rate_deg and back to 0 (MODEL.md sec. 9)."""
    half = 360.0 / rate_deg
    th = np.radians(rate_deg * np.where(t <= half, t, 2 * half - t))
    n = len(t)
    return np.column_stack(
        [th, np.full(n, alpha), np.full(n, length), np.full(n, payload), np.zeros(n)]
    )


def make_sweep(
    vehicle: sim.Vehicle,
    effects: list[dict] | None = None,
    *,
    p: np.ndarray | None = None,
    alpha_deg: float = 55.0,
    length: float = 29.0,
    payload: float = 180.0,
    seed: int = 0,
    name: str = "generated_sweep",
    fine: bool = True,
    noise: dict | None = None,
) -> Recording:
    """An identification sweep (0 -> 360 -> 0 deg at 2 deg/s, logged every 0.1 s). The model
    runs on the inclinometers' internal 0.02 s grid (fine=True), so that the scales' sampling
    instants between the logger ticks see the pose of their own instant."""
    effects = list(effects or [])
    p = vehicle.nominal_p.copy() if p is None else np.asarray(p, dtype=np.float64)
    t_log = np.round(np.arange(0.0, 360.0 + 1e-9, 0.1), 6)
    poses_log = sweep_poses(t_log, math.radians(alpha_deg), length, payload)
    t_fine = np.round(np.arange(0.0, 360.0 + 1e-9, 0.02), 6) if fine else t_log
    poses_fine = sweep_poses(t_fine, math.radians(alpha_deg), length, payload)
    return _synthesize(
        vehicle, name, "sweep", t_log, poses_log, t_fine, poses_fine, p, effects, 0.1, seed, noise
    )


def make_liftoff(
    vehicle: sim.Vehicle,
    effects: list[dict] | None = None,
    *,
    p: np.ndarray | None = None,
    theta_deg: float = 150.0,
    alpha_deg: float = 45.0,
    l_start: float = 16.0,
    l_end: float = 28.0,
    payload: float = 270.0,
    seed: int = 0,
    name: str = "generated_liftoff",
    noise: dict | None = None,
) -> Recording:
    """A lift-off ramp: L from l_start to l_end at 0.1 m/s at constant theta, alpha, payload."""
    effects = list(effects or [])
    p = vehicle.nominal_p.copy() if p is None else np.asarray(p, dtype=np.float64)
    duration = (l_end - l_start) / 0.1

    def poses_at(t):
        n = len(t)
        return np.column_stack(
            [
                np.full(n, math.radians(theta_deg)),
                np.full(n, math.radians(alpha_deg)),
                l_start + 0.1 * t,
                np.full(n, payload),
                np.zeros(n),
            ]
        )

    t = np.round(np.arange(0.0, duration + 1e-9, 0.1), 6)
    t_fine = np.round(np.arange(0.0, duration + 1e-9, 0.02), 6)
    return _synthesize(
        vehicle,
        name,
        "liftoff",
        t,
        poses_at(t),
        t_fine,
        poses_at(t_fine),
        p,
        effects,
        0.1,
        seed,
        noise,
    )


# ---------------------------------------------------------------------------------------------
# Impulse tests (dynamic): the ladder mode of MODEL.md sec. 7 and an unmodelled oscillation,
# integrated here with scipy's solve_ivp (the diagnosis uses matrix exponentials)


def _ladder_ode_load(
    vehicle: sim.Vehicle,
    t: np.ndarray,
    rate_cmd: np.ndarray,
    alpha0: float,
    theta: float,
    length: float,
    payload: float,
    ladder: tuple[float, float] | None,
    other: tuple | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(poses (n, 4), load u (n, 3), strain (n,)) at the times t for the drive and the modes."""
    from scipy.integrate import solve_ivp

    lad = vehicle.ladder
    tau = float(lad["elevation_time_constant"])
    f_l, z_l = ladder if ladder is not None else (1.0, 0.05)
    w_l = 2 * math.pi * f_l
    f_o, z_o = (other[0], other[1]) if other is not None else (1.0, 0.05)
    w_o = 2 * math.pi * f_o

    def cmd_at(s):
        k = np.searchsorted(t, s + 1e-12, side="right") - 1
        return rate_cmd[max(k, 0)]

    def rhs(s, x):
        a_dot, eta, eta_dot, q, q_dot = x[1], x[2], x[3], x[4], x[5]
        a_dd = (cmd_at(s) - a_dot) / tau
        eta_dd = -length * a_dd - 2 * z_l * w_l * eta_dot - w_l**2 * eta
        q_dd = -a_dd - 2 * z_o * w_o * q_dot - w_o**2 * q
        return [a_dot, a_dd, eta_dot, eta_dd, q_dot, q_dd]

    # integrate piece by piece between command changes (the right-hand side jumps there)
    changes = [0] + [k for k in range(1, len(t)) if rate_cmd[k] != rate_cmd[k - 1]] + [len(t) - 1]
    x = np.zeros((len(t), 6))
    x[0, 0] = alpha0
    for a, b in zip(changes[:-1], changes[1:], strict=True):
        if b <= a:
            continue
        sol = solve_ivp(
            rhs, (t[a], t[b]), x[a], t_eval=t[a : b + 1], rtol=1e-10, atol=1e-12, max_step=0.01
        )
        x[a : b + 1] = sol.y.T
    a_dd = (np.array([cmd_at(s) for s in t]) - x[:, 1]) / tau
    eta_dd = -length * a_dd - 2 * z_l * w_l * x[:, 3] - w_l**2 * x[:, 2]
    q_dd = -a_dd - 2 * z_o * w_o * x[:, 5] - w_o**2 * x[:, 4]
    n = len(t)
    poses = np.column_stack([np.full(n, theta), x[:, 0], np.full(n, length), np.full(n, payload)])
    u = sim.pose_loads(vehicle, poses).copy()
    strain = np.zeros(n)
    if ladder is not None:
        mm = float(lad["mode_mass"])
        a_perp = length * a_dd + eta_dd
        ca = np.cos(x[:, 0])
        d_mabs = mm * a_perp * (length + float(lad["pivot_offset"]) * ca)
        u[:, 0] -= mm * a_perp * ca
        u[:, 1] += d_mabs * math.sin(theta)
        u[:, 2] += d_mabs * math.cos(theta)
        strain = float(vehicle.sensors["strain_per_deflection"]) * x[:, 2]
    if other is not None:
        u += q_dd[:, None] * np.asarray(other[2:5], dtype=np.float64)[None, :]
    return poses, u, strain


def make_impulse(
    vehicle: sim.Vehicle,
    effects: list[dict] | None = None,
    *,
    p: np.ndarray | None = None,
    theta_deg: float = 90.0,
    alpha_deg: float = 45.0,
    length: float = 24.0,
    payload: float = 90.0,
    duration: float = 20.0,
    t_start: float = 2.0,
    pulse: float = 0.5,
    seed: int = 0,
    name: str = "generated_impulse",
) -> Recording:
    """An impulse test (MODEL.md sec. 9): maximum elevation rate for `pulse` s from t_start,
    then free oscillation; logged every 0.02 s with the ladder strain gauge.

    Effects: {"effect": "ladder_mode", "freq_hz", "damping_ratio"} (the load carries the mode;
    without it the ladder is rigid), {"effect": "unmodelled_mode", "freq_hz", "damping_ratio",
    "load": [aFz, aMx, aMy]} and the sensor effects."""
    effects = list(effects or [])
    p = vehicle.nominal_p.copy() if p is None else np.asarray(p, dtype=np.float64)
    t = np.round(np.arange(0.0, duration + 1e-9, 0.02), 6)
    rate = np.where(
        (t >= t_start - 1e-9) & (t < t_start + pulse - 1e-9),
        float(vehicle.ladder["elevation_rate_max"]),
        0.0,
    )
    ladder = next(
        ((e["freq_hz"], e["damping_ratio"]) for e in effects if e["effect"] == "ladder_mode"), None
    )
    other = next(
        (
            (e["freq_hz"], e["damping_ratio"], *e["load"])
            for e in effects
            if e["effect"] == "unmodelled_mode"
        ),
        None,
    )
    t_fine = np.round(np.arange(0.0, duration + 1e-9, 0.002), 6)
    rate_fine = np.interp(t_fine, t, rate)
    rate_fine = rate[np.searchsorted(t, t_fine + 1e-12, side="right") - 1]
    theta = math.radians(theta_deg)
    payload_extra = sum(e["value"] for e in effects if e["effect"] == "payload_error")
    poses, u, strain = _ladder_ode_load(
        vehicle,
        t_fine,
        rate_fine,
        math.radians(alpha_deg),
        theta,
        length,
        payload + payload_extra,
        ladder,
        other,
    )
    ext = _extensions(vehicle, [e for e in effects if e["effect"] in PLANT_EFFECTS])
    res = sim.simulate_dynamic(
        vehicle, t_fine, poses, t_out=t_fine, p=p, ext=ext, load=u, h_max=0.05
    )
    y = np.asarray(res.y)
    sensors = sensors_for(vehicle, 0.02)
    y = _sensor_effects(y, t_fine, effects, sensors.plate_weight)
    rng = np.random.default_rng(seed)
    n = len(t)
    alpha_logged = np.interp(t, t_fine, poses[:, 1]) + rng.normal(0.0, 2e-5, n)
    poses_log = np.column_stack(
        [np.full(n, theta), alpha_logged, np.full(n, length), np.full(n, payload), rate]
    )
    return synthesize_recording(
        name,
        t,
        poses_log,
        y,
        sensors,
        vehicle=vehicle.name,
        test="impulse",
        t_y=t_fine,
        scale_phase=float(rng.uniform(0.0, sensors.scale_period)),
        incl_sample_period=float(vehicle.sensors["incl_period"]),
        strain=strain,
        rng=rng,
        notes=f"synthesised by tests/effects_injector.py: {effects}",
    )


# ---------------------------------------------------------------------------------------------
# Logger faults (INTERFACE.md: sensor_stuck, sensor_sign, channel_swap, clock_offset): what the
# logger wrote of the sensors' readings. The clock offset shifts the sensors' signals in time
# before they are sampled (the readings are taken delay s before the row they are written in);
# the others act on the logged table itself, noise and rounding included.

LOGGER_EFFECTS = {"sensor_stuck", "sensor_sign", "channel_swap", "clock_offset"}


def _logged_late(y: np.ndarray, t: np.ndarray, effects: list[dict]) -> np.ndarray:
    """Model outputs y (m, 16) at times t as the logger writes them: each clock_offset's
    channels take the value of delay s earlier (held at the first value before the start)."""
    y = y.copy()
    for e in effects:
        if e["effect"] != "clock_offset":
            continue
        for name in e["channels"]:
            c = SENSOR_CHANNELS.index(name)
            y[:, c] = np.interp(t - float(e["delay"]), t, y[:, c])
    return y


def _logger_table(rec: Recording, effects: list[dict]) -> Recording:
    """The faults of the logged table, applied to rec.data in the order given."""
    from ladder_fast.io.recording import COLUMNS

    data = rec.data
    t = data[:, COLUMNS.index("t")]
    for e in effects:
        kind = e["effect"]
        if kind == "sensor_stuck":
            j = COLUMNS.index(e["channel"])
            have = np.flatnonzero(~np.isnan(data[:, j]))
            before = have[t[have] < e["from_t"]]
            held = data[before[-1], j]
            frozen = have[t[have] >= e["from_t"]]
            data[frozen, j] = held  # the logger keeps writing the last value it had
        elif kind == "sensor_sign":
            j = COLUMNS.index(e["channel"])
            data[:, j] = -data[:, j]
        elif kind == "channel_swap":
            a, b = (COLUMNS.index(c) for c in e["channels"])
            data[:, [a, b]] = data[:, [b, a]]
    return rec


def make_faulty(
    vehicle: sim.Vehicle,
    test: str,
    effects: list[dict] | None = None,
    *,
    p: np.ndarray | None = None,
    seed: int = 0,
    name: str | None = None,
    **opts,
) -> Recording:
    """A sweep (test="sweep", options of make_sweep) or a lift-off ramp ("liftoff", options of
    make_liftoff) carrying catalogue effects and logger faults."""
    effects = list(effects or [])
    others = [e for e in effects if e["effect"] not in LOGGER_EFFECTS]
    faults = [e for e in effects if e["effect"] in LOGGER_EFFECTS]
    p = vehicle.nominal_p.copy() if p is None else np.asarray(p, dtype=np.float64)
    if test == "sweep":
        alpha = math.radians(opts.get("alpha_deg", 55.0))
        length, payload = opts.get("length", 29.0), opts.get("payload", 180.0)
        t_log = np.round(np.arange(0.0, 360.0 + 1e-9, 0.1), 6)
        t_fine = np.round(np.arange(0.0, 360.0 + 1e-9, 0.02), 6)
        poses_log = sweep_poses(t_log, alpha, length, payload)
        poses_fine = sweep_poses(t_fine, alpha, length, payload)
    else:
        theta = math.radians(opts.get("theta_deg", 150.0))
        alpha = math.radians(opts.get("alpha_deg", 45.0))
        l0, l1 = opts.get("l_start", 16.0), opts.get("l_end", 28.0)
        payload = opts.get("payload", 270.0)

        def poses_at(tt):
            n = len(tt)
            return np.column_stack(
                [
                    np.full(n, theta),
                    np.full(n, alpha),
                    l0 + 0.1 * tt,
                    np.full(n, payload),
                    np.zeros(n),
                ]
            )

        duration = (l1 - l0) / 0.1
        t_log = np.round(np.arange(0.0, duration + 1e-9, 0.1), 6)
        t_fine = np.round(np.arange(0.0, duration + 1e-9, 0.02), 6)
        poses_log, poses_fine = poses_at(t_log), poses_at(t_fine)
    payload_extra = sum(e["value"] for e in others if e["effect"] == "payload_error")
    plant_poses = poses_fine.copy()
    plant_poses[:, 3] += payload_extra
    y = _plant_outputs(vehicle, plant_poses, t_fine, p, others)
    sensors = sensors_for(vehicle, 0.1)
    y = _sensor_effects(y, t_fine, others, sensors.plate_weight)
    y = _logged_late(y, t_fine, faults)
    rng = np.random.default_rng(seed)
    rec = synthesize_recording(
        name or f"generated_{test}",
        t_log,
        poses_log,
        y,
        sensors,
        vehicle=vehicle.name,
        test=test,
        t_y=t_fine,
        scale_phase=float(rng.uniform(0.0, sensors.scale_period)),
        incl_sample_period=float(vehicle.sensors["incl_period"]),
        rng=rng,
        notes=f"synthesised by tests/effects_injector.py: {effects}",
    )
    return _logger_table(rec, faults)
