"""Critical load of an outrigger: simulated (Rust event search), measured (line fit of a ramp)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _core
from ..errors import InputError
from ..io.io_safe import save_figure
from ..io.recording import Recording
from ..io.sensors import noise_level
from ..model import sim
from ..names import CORNERS, OUTRIGGER_CHANNELS

__all__ = [
    "STATUSES",
    "CriticalLoad",
    "CriticalLoadBatch",
    "LiftoffComparison",
    "LiftoffRampError",
    "MeasuredCritical",
    "compare_liftoff",
    "critical_load",
    "critical_load_batch",
    "first_tipping_angle",
    "format_tables",
    "ladder_length_range",
    "measured_critical_load",
    "plot_liftoff",
    "ramp_moments",
    "ramp_pose",
    "simulated_force_curve",
]

#: Status names of the core, indexed by the status codes of `critical_load_batch`.
STATUSES: tuple[str, ...] = tuple(_core.LIFTOFF_STATUS)
LIFTOFF, NO_LIFTOFF, UNLOADED_AT_START, FAILED = range(4)


class LiftoffRampError(InputError):
    """A recording that is not a usable lift-off ramp; the message names the file and why."""


# ---------------------------------------------------------------------------------------------
# Simulated: the event of the static path (Rust core)


@dataclass(frozen=True)
class CriticalLoad:
    """The critical load of one pose from the contact event of the static path.

    status: "liftoff" (outrigger unloads at L_crit within the range), "no_liftoff" (stable up
    to the end of the range), "unloaded_at_start" (an outrigger carries no load already at the
    range's start: L_crit <= that length), "failed" (no static equilibrium; see message).
    L_crit (m) and M_crit (N m, Mabs of MODEL.md sec. 6 at L_crit) are NaN where there is none.
    """

    status: str
    outrigger: str | None
    L_crit: float
    M_crit: float
    length_range: tuple[float, float]
    q: np.ndarray = field(repr=False)
    steps: int = 0
    newton_iterations: int = 0
    message: str | None = None

    @property
    def lifts_off(self) -> bool:
        return self.status in ("liftoff", "unloaded_at_start")

    def describe(self) -> str:
        """One plain sentence saying what was found."""
        lo, hi = self.length_range
        if self.status == "liftoff":
            return (
                f"outrigger {self.outrigger} lifts off at L_crit = {self.L_crit:.3f} m "
                f"(M_crit = {self.M_crit / 1e3:.2f} kN m)"
            )
        if self.status == "no_liftoff":
            return (
                f"no outrigger lifts off within the ladder range {lo:g}..{hi:g} m: the pose is "
                "stable at every length"
            )
        if self.status == "unloaded_at_start":
            return (
                f"outrigger {self.outrigger} carries no load already at L = {lo:g} m (the "
                f"start of the range): L_crit <= {lo:g} m"
            )
        return f"the lift-off search failed: {self.message}"


def ladder_length_range(
    vehicle: sim.Vehicle, length_range: Sequence[float] | None
) -> tuple[float, float]:
    """(L_min, L_max) of a ramp: `length_range` as given, else the vehicle's whole ladder range."""
    if length_range is None:
        return float(vehicle.ladder["length_min"]), float(vehicle.ladder["length_max"])
    lo, hi = (float(x) for x in length_range)
    return lo, hi


def critical_load(
    vehicle: sim.Vehicle,
    theta: float,
    alpha: float,
    payload: float = 0.0,
    p: sim.Stiffness = None,
    ext: sim.ExtensionsArg = None,
    length_range: tuple[float, float] | None = None,
) -> CriticalLoad:
    """Critical ladder length and moment of the pose (theta, alpha in rad, payload in kg) with
    stiffness p (vector, {name: value} or None = nominal) and extensions `ext` (sim.Extensions
    or the vector e), searched over `length_range` (m; default the vehicle's length_min..max).
    With joint friction or play in `ext` the static path is followed from the start of the
    range with its slip (the joints unstressed at the reference) and the event bisected on it.
    Never raises for a stable pose: the status says so."""
    rng = ladder_length_range(vehicle, length_range)
    # the package's one pose check (radians, the vehicle's ranges), at the search's first length
    sim.check_poses(vehicle, [[theta, alpha, rng[0], payload]], where="critical_load")
    r = _core.critical_load(
        vehicle.core,
        float(theta),
        float(alpha),
        float(payload),
        sim.p_vector(vehicle, p),
        sim.e_vector(ext),
        rng,
        joints=sim.j_vector(ext),
    )
    return CriticalLoad(
        status=r.status,
        outrigger=None if r.outrigger is None else CORNERS[r.outrigger],
        L_crit=r.L_crit,
        M_crit=r.M_crit,
        length_range=rng,
        q=r.q,
        steps=r.steps,
        newton_iterations=r.newton_iterations,
        message=r.message,
    )


@dataclass
class CriticalLoadBatch:
    """Critical loads of n samples: status (n,) int8 codes into STATUSES, outrigger (n,) int8
    (0..3 = RR RL FR FL, -1 none), L_crit (n,) m, M_crit (n,) N m (NaN where none), failures
    [(index, message)]."""

    status: np.ndarray
    outrigger: np.ndarray
    L_crit: np.ndarray
    M_crit: np.ndarray
    failures: list[tuple[int, str]]


def critical_load_batch(
    vehicle: sim.Vehicle,
    poses: np.ndarray,
    p_sets: np.ndarray | None = None,
    e_sets: np.ndarray | None = None,
    length_range: tuple[float, float] | None = None,
    workers: int | None = None,
) -> CriticalLoadBatch:
    """Critical loads of many samples in parallel (Rust, rayon; GIL released). poses (n, 3):
    theta, alpha (rad), payload (kg); p_sets (n, 10) and e_sets (n, 20) default to the
    nominal values. A failing sample is a status, never an exception."""

    def c(a: Any) -> np.ndarray | None:
        return None if a is None else np.ascontiguousarray(a, dtype=np.float64)

    # no pose check that raises here: a bad sample is a status of its row (the core's contract)
    poses = np.ascontiguousarray(poses, dtype=np.float64)
    rng = ladder_length_range(vehicle, length_range)
    b = _core.critical_load_batch(vehicle.core, poses, c(p_sets), c(e_sets), rng, workers)
    return CriticalLoadBatch(b.status, b.outrigger, b.L_crit, b.M_crit, b.failures)


# ---------------------------------------------------------------------------------------------
# Measured: line fit to the unloading outrigger's force over the moment


def _where(rec: Recording) -> str:
    return str(rec.sidecar_path or rec.path or rec.name)


def ramp_pose(rec: Recording) -> tuple[float, float, float]:
    """(theta, alpha, payload) held during a lift-off ramp (rad, rad, kg), checked constant."""
    where = _where(rec)
    if rec.test != "liftoff":
        raise LiftoffRampError(
            f"{where}: key 'test' is {rec.test!r}, not 'liftoff': not a lift-off ramp (the ladder "
            "extended at constant swing angle, elevation and payload)"
        )
    held = {}
    for name, values, tol in (
        ("theta", rec.theta, 1e-3),
        ("alpha", rec.alpha, 1e-3),
        ("payload", rec.payload, 1.0),
    ):
        spread = float(np.ptp(values))
        if spread > tol:
            raise LiftoffRampError(
                f"{where}: column '{name}' varies by {spread:.4g} during the ramp; a lift-off "
                "ramp holds theta, alpha and payload constant"
            )
        held[name] = float(np.median(values))
    if float(rec.L[-1] - rec.L[0]) <= 0.5 or np.any(np.diff(rec.L) < -1e-6):
        raise LiftoffRampError(
            f"{where}: column 'L' does not increase through the recording "
            f"({rec.L[0]:.3f} -> {rec.L[-1]:.3f} m): not a lift-off ramp"
        )
    return held["theta"], held["alpha"], held["payload"]


def ramp_moments(vehicle: sim.Vehicle, rec: Recording) -> np.ndarray:
    """Mabs (N m, MODEL.md sec. 6) of every logged pose: Mx sin(theta) + My cos(theta)."""
    u = sim.pose_loads(vehicle, rec.pose)
    m_abs: np.ndarray = u[:, 1] * np.sin(rec.theta) + u[:, 2] * np.cos(rec.theta)
    return m_abs


@dataclass(frozen=True)
class MeasuredCritical:
    """The measured critical load of a ramp.

    outrigger: the one that unloads (its scale falls to the plate weight); force: its outrigger
    force FO = reading - plate weight (N) at the rows holding a reading (`rows`), moment: Mabs
    there (N m); fit rows (`used`, a mask over `rows`) define the line FO = slope M + intercept
    whose zero crossing is M_crit (N m) with standard error M_crit_std; L_crit (m) is the
    logged length at that moment. floor: FO at which the readings settle once unloaded.
    """

    outrigger: str
    M_crit: float
    M_crit_std: float
    L_crit: float
    slope: float
    intercept: float
    rows: np.ndarray = field(repr=False)
    moment: np.ndarray = field(repr=False)
    force: np.ndarray = field(repr=False)
    used: np.ndarray = field(repr=False)
    noise: float = 0.0
    floor: float = 0.0


def _line_fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float, np.ndarray, float]:
    """Least-squares y = a x + b: (a, b, covariance of (a, b), residual standard deviation)."""
    A = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    res = y - A @ coef
    dof = max(len(x) - 2, 1)
    s2 = float(res @ res) / dof
    cov = s2 * np.linalg.inv(A.T @ A)
    return float(coef[0]), float(coef[1]), cov, math.sqrt(s2)


def measured_critical_load(
    rec: Recording, vehicle: sim.Vehicle, noise: float | None = None
) -> MeasuredCritical:
    """M_crit and L_crit of a lift-off ramp as the paper measures them.

    The outrigger that unloads is the one whose scale falls to the plate weight and stays there
    (the one opposite the ladder). Its force FO = reading - plate weight decreases linearly with
    the moment until the plate lifts; it never reads 0 (the plate stays on the scale), so the
    critical moment is the zero crossing of a line fitted to the decreasing segment. The segment
    is chosen on the moment axis, not on the noisy force (which would bias the fit near the
    floor): a first fit to the readings clearly above the floor (> 10 noise levels) gives a
    preliminary crossing M0; the final fit takes every reading before the floor whose moment is
    below M0 - 3 noise / |slope|. L_crit is the logged length where Mabs = M_crit.
    `noise`: standard deviation of a scale reading (N); default from the vehicle's sensors.
    """
    where = _where(rec)
    ramp_pose(rec)  # checks that it is a ramp
    moment_all = ramp_moments(vehicle, rec)
    plate = rec.sensors.plate_weight
    if noise is None:
        noise = noise_level(float(vehicle.sensors["scale_noise"]), rec.sensors.scale_resolution)
    floor_band = 3.0 * noise
    candidates = []
    for k in range(len(OUTRIGGER_CHANNELS)):
        rows = np.flatnonzero(~np.isnan(rec.y[:, k]))
        if len(rows) < 8:
            continue
        force = rec.y[rows, k] - plate
        on_floor = force <= floor_band
        # The first reading from which the scale stays at the floor to the end of the ramp.
        above = np.flatnonzero(~on_floor)
        first_floor = 0 if len(above) == 0 else above[-1] + 1
        if len(rows) - first_floor < 3 or first_floor < 5:
            continue
        candidates.append((moment_all[rows[first_floor]], k, rows, force, first_floor))
    if not candidates:
        raise LiftoffRampError(
            f"{where}: no outrigger unloads: no FO channel falls to the plate weight "
            f"({plate:g} N) and stays there with readings above it before: not a lift-off ramp"
        )
    _, k, rows, force, first_floor = min(candidates, key=lambda c: c[0])
    moment = moment_all[rows]
    pre = np.arange(len(rows)) < first_floor
    strong = pre & (force > 10.0 * noise)
    if strong.sum() < 4:
        raise LiftoffRampError(
            f"{where}: column '{OUTRIGGER_CHANNELS[k]}' has only {int(strong.sum())} readings "
            "clearly above the plate weight before it unloads; at least 4 are needed for the line"
        )
    a0, b0, _, _ = _line_fit(moment[strong], force[strong])
    if not a0 < 0:
        raise LiftoffRampError(
            f"{where}: column '{OUTRIGGER_CHANNELS[k]}' does not decrease with the moment "
            f"before it reaches the plate weight (slope {a0:.3g} N per N m)"
        )
    m0 = -b0 / a0
    used = pre & (moment <= m0 - 3.0 * noise / abs(a0))
    if used.sum() < 4:
        used = strong
    a, b, cov, sd = _line_fit(moment[used], force[used])
    m_crit = -b / a
    grad = np.array([b / a**2, -1.0 / a])  # d(-b/a)/d(a, b)
    m_std = float(math.sqrt(max(grad @ cov @ grad, 0.0)))
    # Length at that moment: Mabs is affine in L at constant pose, so interpolate (or extend).
    order = np.argsort(moment_all)
    ms, ls = moment_all[order], rec.L[order]
    if ms[0] <= m_crit <= ms[-1]:
        l_crit = float(np.interp(m_crit, ms, ls))
    else:
        slope_l, icpt_l = np.polyfit(ms, ls, 1)
        l_crit = float(slope_l * m_crit + icpt_l)
    floor = float(np.median(force[first_floor:]))
    return MeasuredCritical(
        outrigger=CORNERS[k],
        M_crit=float(m_crit),
        M_crit_std=m_std,
        L_crit=l_crit,
        slope=a,
        intercept=b,
        rows=rows,
        moment=moment,
        force=force,
        used=used,
        noise=float(noise),
        floor=floor,
    )


# ---------------------------------------------------------------------------------------------
# Measured against simulated (the paper's Tables 1 and 2)


@dataclass(frozen=True)
class LiftoffComparison:
    """One row of Tables 1 and 2: err_rel = (M_sim - M_meas) / M_meas (eq. 49, a fraction),
    err_L = L_sim - L_meas (eq. 50, m)."""

    recording: str
    theta_deg: float
    alpha_deg: float
    payload: float
    measured: MeasuredCritical
    simulated: CriticalLoad

    @property
    def outrigger(self) -> str:
        return self.measured.outrigger

    @property
    def err_rel(self) -> float:
        return (self.simulated.M_crit - self.measured.M_crit) / self.measured.M_crit

    @property
    def err_L(self) -> float:  # noqa: N802 - the paper's name
        return self.simulated.L_crit - self.measured.L_crit

    def notes(self) -> list[str]:
        out = []
        if self.simulated.status != "liftoff":
            out.append(f"simulation: {self.simulated.describe()}")
        elif self.simulated.outrigger != self.measured.outrigger:
            out.append(
                f"the simulation unloads {self.simulated.outrigger} first, the measurement "
                f"{self.measured.outrigger}"
            )
        return out

    def row(self) -> dict[str, Any]:
        """The JSON row of INTERFACE.md (plus the pose, the simulated outrigger and the fit)."""
        sim_ok = self.simulated.status == "liftoff"
        return {
            "recording": self.recording,
            "theta_deg": self.theta_deg,
            "outrigger": self.outrigger,
            "M_crit_meas": self.measured.M_crit,
            "M_crit_sim": self.simulated.M_crit if sim_ok else None,
            "err_rel": self.err_rel if sim_ok else None,
            "L_crit_meas": self.measured.L_crit,
            "L_crit_sim": self.simulated.L_crit if sim_ok else None,
            "err_L": self.err_L if sim_ok else None,
            "alpha_deg": self.alpha_deg,
            "payload": self.payload,
            "outrigger_sim": self.simulated.outrigger,
            "status_sim": self.simulated.status,
            "M_crit_meas_std": self.measured.M_crit_std,
            "fit_points": int(self.measured.used.sum()),
            "fit_slope": self.measured.slope,
            "notes": self.notes(),
        }


def compare_liftoff(
    rec: Recording,
    vehicle: sim.Vehicle,
    p: sim.Stiffness = None,
    ext: sim.ExtensionsArg = None,
    length_range: tuple[float, float] | None = None,
) -> LiftoffComparison:
    """Measured and simulated critical load of one lift-off ramp (stiffness p, default nominal)."""
    theta, alpha, payload = ramp_pose(rec)
    measured = measured_critical_load(rec, vehicle)
    simulated = critical_load(vehicle, theta, alpha, payload, p, ext, length_range)
    return LiftoffComparison(
        recording=rec.name,
        theta_deg=math.degrees(theta),
        alpha_deg=math.degrees(alpha),
        payload=payload,
        measured=measured,
        simulated=simulated,
    )


def format_tables(rows: Sequence[LiftoffComparison]) -> str:
    """The paper's Table 1 (critical moments) and Table 2 (critical lengths) as text."""
    lines = [
        "Table 1: critical moment, measured vs simulated (eq. 49: (M_sim - M_meas) / M_meas)",
        f"{'recording':<22} {'theta':>7} {'outrigger':>9} {'M_crit,meas':>12} "
        f"{'M_crit,sim':>11} {'error':>8}",
        f"{'':<22} {'(deg)':>7} {'':>9} {'(kN m)':>12} {'(kN m)':>11} {'(%)':>8}",
    ]
    for r in rows:
        ok = r.simulated.status == "liftoff"
        lines.append(
            f"{r.recording:<22} {r.theta_deg:7.1f} {r.outrigger:>9} "
            f"{r.measured.M_crit / 1e3:12.2f} "
            + (f"{r.simulated.M_crit / 1e3:11.2f} {100 * r.err_rel:+8.2f}" if ok else "   (none)")
        )
    lines += [
        "",
        "Table 2: critical ladder length, measured vs simulated (eq. 50: L_sim - L_meas)",
        f"{'recording':<22} {'theta':>7} {'outrigger':>9} {'L_crit,meas':>12} "
        f"{'L_crit,sim':>11} {'error':>8}",
        f"{'':<22} {'(deg)':>7} {'':>9} {'(m)':>12} {'(m)':>11} {'(m)':>8}",
    ]
    for r in rows:
        ok = r.simulated.status == "liftoff"
        lines.append(
            f"{r.recording:<22} {r.theta_deg:7.1f} {r.outrigger:>9} {r.measured.L_crit:12.3f} "
            + (f"{r.simulated.L_crit:11.3f} {r.err_L:+8.3f}" if ok else "   (none)")
        )
    for r in rows:
        for note in r.notes():
            lines.append(f"note: {r.recording}: {note}")
    return "\n".join(lines)


def simulated_force_curve(
    vehicle: sim.Vehicle,
    theta: float,
    alpha: float,
    payload: float,
    outrigger: str,
    lengths: np.ndarray,
    p: sim.Stiffness = None,
    ext: sim.ExtensionsArg = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(Mabs (N m), FO of `outrigger` (N)) along the static path over `lengths` (m)."""
    lengths = np.asarray(lengths, dtype=np.float64)
    poses = np.column_stack(
        [np.full_like(lengths, theta), np.full_like(lengths, alpha), lengths]
        + [np.full_like(lengths, payload)]
    )
    res = sim.simulate_static(vehicle, poses, p=p, ext=ext)
    u = sim.pose_loads(vehicle, poses)
    moment = u[:, 1] * math.sin(theta) + u[:, 2] * math.cos(theta)
    return moment, res.y[:, CORNERS.index(outrigger)]


def plot_liftoff(
    rows: Sequence[LiftoffComparison],
    recs: Sequence[Recording],
    vehicle: sim.Vehicle,
    path: str | Path,
    p: sim.Stiffness = None,
    ext: sim.ExtensionsArg = None,
) -> Path:
    """The paper's Fig. 9: per ramp, the unloading outrigger's force over the moment - the
    readings (minus the plate weight), the line fit to the decreasing segment with its zero
    crossing (measured M_crit) and the static path of the model (simulated M_crit)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(rows)
    cols = min(n, 3)
    nrows = math.ceil(n / cols)
    fig = Figure(figsize=(5.0 * cols, 3.8 * nrows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, cols, squeeze=False).ravel())
    for ax, r, rec in zip(axes, rows, recs, strict=False):
        meas = r.measured
        theta, alpha, payload = (math.radians(r.theta_deg), math.radians(r.alpha_deg), r.payload)
        l_hi = max(float(rec.L.max()), r.simulated.L_crit if r.simulated.lifts_off else 0.0)
        lengths = np.linspace(float(rec.L.min()), l_hi, 121)
        m_sim, f_sim = simulated_force_curve(
            vehicle, theta, alpha, payload, meas.outrigger, lengths, p, ext
        )
        k = 1e-3
        ax.plot(meas.moment * k, meas.force * k, ".", ms=4, color="0.55", label="measurement")
        ax.plot(
            meas.moment[meas.used] * k,
            meas.force[meas.used] * k,
            ".",
            ms=4,
            color="C0",
            label="fitted segment",
        )
        mm = np.linspace(meas.moment[meas.used].min(), meas.M_crit, 50)
        ax.plot(mm * k, (meas.slope * mm + meas.intercept) * k, "-", color="C0", lw=1.2)
        ax.plot(m_sim * k, f_sim * k, "-", color="C3", lw=1.4, label="simulation (static path)")
        ax.axvline(meas.M_crit * k, color="C0", ls="--", lw=0.9)
        label = f"M_crit meas {meas.M_crit * k:.1f} kN m"
        if r.simulated.status == "liftoff":
            ax.axvline(r.simulated.M_crit * k, color="C3", ls=":", lw=0.9)
            label += f"\nM_crit sim {r.simulated.M_crit * k:.1f} kN m ({100 * r.err_rel:+.1f} %)"
        ax.axhline(0.0, color="k", lw=0.5)
        ax.text(0.03, 0.05, label, transform=ax.transAxes, fontsize="small")
        ax.set_title(f"{r.recording}: FO_{meas.outrigger}, theta {r.theta_deg:.0f} deg")
        ax.set_xlabel("moment Mabs (kN m)")
        ax.set_ylabel("FO = reading - plate weight (kN)")
        ax.grid(True, lw=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    axes[0].legend(fontsize="x-small", loc="upper right")
    path = Path(path)
    save_figure(fig, path, dpi=110)
    return path


def first_tipping_angle(
    vehicle: sim.Vehicle,
    thetas_deg: Sequence[float],
    alpha_deg: float,
    payload: float,
    p: np.ndarray | None = None,
) -> float | None:
    """The first swing angle (deg) of thetas_deg at which the chassis has no static equilibrium
    even at the shortest ladder length (it tips over: no critical length exists there), or None
    when it stands at every angle. The vehicle file gives no payload limit; this is the physical
    one."""
    length_min = float(vehicle.ladder["length_min"])
    poses = np.array(
        [[math.radians(th), math.radians(alpha_deg), length_min, payload, 0.0] for th in thetas_deg]
    )
    try:
        sim.simulate_static(vehicle, poses, p=p)
    except (RuntimeError, ValueError):
        pass
    else:
        return None
    for th, pose in zip(thetas_deg, poses, strict=True):  # the first angle that fails
        try:
            sim.simulate_static(vehicle, pose[None, :], p=p)
        except (RuntimeError, ValueError):
            return float(th)
    return None
