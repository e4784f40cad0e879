"""State-space models of the chassis (and the ladder mode) linearised at a static equilibrium."""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, cast

import numpy as np

from .. import _core
from ..errors import InputError
from ..io.io_safe import atomic_write, mat_bytes, npz_bytes
from ..model.sim import (
    ExtensionsArg,
    Pose4,
    PoseArg,
    Stiffness,
    Vehicle,
    e_vector,
    p_vector,
    pose_loads,
)
from ..names import CORNERS, Q_NAMES, Y_NAMES
from .modes import Mode, check_pose, fixed_base_frequency, state_space_modes

__all__ = [
    "BODE_FREQ_HZ",
    "GRAZING_N",
    "LOAD_INPUTS",
    "MODE_INPUT",
    "LinearModel",
    "bode_table",
    "load_linear_model",
    "linearize",
    "linearize_json",
    "mode_json",
    "state_matrix_modes",
    "state_names",
    "write_bode",
    "zeros_json",
]

#: An equilibrium whose outrigger force (or, lifted, the force that would close its gap) is
#: within this many newtons of zero sits on a contact switch: the linear model holds on one side.
GRAZING_N = 0.01

#: Inputs without the ladder mode: the load deviations of MODEL.md sec. 6 (N, N m, N m).
LOAD_INPUTS = ["Fz", "Mx", "My"]
#: Input with the ladder mode: the elevation-rate command (rad/s, the recording's column name).
MODE_INPUT = ["alpha_rate_cmd"]
#: The ladder states added with the mode (MODEL.md sec. 7, rust/ladder-core/src/ladder_mode.rs).
LADDER_STATES = ["alpha", "alpha_dot", "eta", "eta_dot"]
#: Output added with the mode: the ladder strain gauge (um/m, the recording's column name).
MODE_OUTPUT = ["ladder_strain"]

#: File formats of `LinearModel.save`.
SUFFIXES = (".npz", ".mat")


def state_names(with_mode: bool = False) -> list[str]:
    """q (Q_NAMES), then their rates (NAME_dot), then with the mode alpha, alpha_dot, eta,
    eta_dot."""
    names = list(Q_NAMES) + [f"{n}_dot" for n in Q_NAMES]
    return names + LADDER_STATES if with_mode else names


@dataclass
class LinearModel:
    """x' = A x + B u, y = C x + D u (continuous; with sample_time dt: x[k+1] = A x[k] + B u[k],
    zero-order hold), x, u, y deviations from the operating point x0, u0, y0.

    states, inputs, outputs: names (units: m, rad, and their rates; N and N m for the load,
    rad/s for the command; N, rad, um/m for the outputs). contact: flags RR RL FR FL of the
    equilibrium's branch; modes, overdamped: the modes of A (as `ladder-fast modes` gives them)
    and its real eigenvalues (1/s); pose (theta rad, alpha rad, L m, payload kg); notes: e.g. a
    grazing contact, where the model holds on one side of the switch only."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: list[str]
    inputs: list[str]
    outputs: list[str]
    contact: list[bool]
    modes: list[Mode]
    pose: tuple[float, float, float, float]
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    sample_time: float | None = None
    with_mode: bool = False
    coupling: str | None = None
    ladder_freq_hz: float | None = None
    overdamped: list[float] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def dc_gain(self) -> np.ndarray:
        """Static gain -C A^-1 B + D (continuous), C (I - A)^-1 B + D (discrete): the outputs'
        steady change per unit input step. Singular with the ladder mode (alpha integrates the
        rate command): LinAlgError."""
        n = self.A.shape[0]
        a = self.A if self.sample_time is None else self.A - np.eye(n)
        gain: np.ndarray = -self.C @ np.linalg.solve(a, self.B) + self.D
        return gain

    def poles(self) -> np.ndarray:
        """Eigenvalues of A (1/s; discrete: of the transition matrix)."""
        return np.linalg.eigvals(self.A)

    def frequency_response(self, freq_hz: Sequence[float] | np.ndarray) -> np.ndarray:
        """H(j 2 pi f) = C (j 2 pi f I - A)^-1 B + D at the frequencies (Hz) of a continuous
        model: (n_f, n_outputs, n_inputs), complex, in output units per input unit."""
        if self.sample_time is not None:
            raise ValueError("frequency_response: the model is discrete; use the continuous one")
        f = np.atleast_1d(np.asarray(freq_hz, dtype=np.float64))
        n = self.A.shape[0]
        out = np.empty((len(f), self.C.shape[0], self.B.shape[1]), dtype=complex)
        for k, fk in enumerate(f):
            out[k] = self.C @ np.linalg.solve(2j * math.pi * fk * np.eye(n) - self.A, self.B)
            out[k] += self.D
        return out

    def zeros(self, output: str, input: str) -> np.ndarray:
        """Transmission zeros (1/s, complex) of the channel input -> output (continuous model):
        the finite generalised eigenvalues s of [[A, b], [c, d]] - s [[I, 0], [0, 0]], sorted by
        modulus. Empty for a channel that does not respond (a lifted outrigger's force)."""
        from scipy.linalg import eigvals

        i, j = self.outputs.index(output), self.inputs.index(input)
        b, c, d = self.B[:, j], self.C[i], self.D[i, j]
        n = self.A.shape[0]
        if not c.any() and d == 0:
            return np.zeros(0, dtype=complex)
        big = np.zeros((n + 1, n + 1))
        big[:n, :n], big[:n, n], big[n, :n], big[n, n] = self.A, b, c, d
        e = np.zeros_like(big)
        e[:n, :n] = np.eye(n)
        # the pencil is scaled (c and b in their own units can be 1e5 apart from A)
        sb = float(np.abs(b).max()) or 1.0
        sc = float(np.abs(c).max()) or 1.0
        big[:n, n] /= sb
        big[n, :] /= sc
        z = eigvals(big, e)
        scale = max(1.0, float(np.abs(np.linalg.eigvals(self.A)).max()))
        z = z[np.isfinite(z) & (np.abs(z) < 1e6 * scale)]
        zeros: np.ndarray = z[np.argsort(np.abs(z), kind="stable")]
        return zeros

    def discretize(self, dt: float) -> LinearModel:
        """The zero-order-hold discretisation at sample time dt (s): A_d = e^(A dt),
        B_d = int_0^dt e^(A s) ds B (block matrix exponential), C and D unchanged."""
        from scipy.linalg import expm

        if self.sample_time is not None:
            raise ValueError("the model is already discrete")
        if not (isinstance(dt, int | float) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"sample time dt = {dt!r} must be a finite number > 0")
        n, m = self.B.shape
        blk = np.zeros((n + m, n + m))
        blk[:n, :n] = self.A
        blk[:n, n:] = self.B
        e = expm(blk * dt)
        return replace(
            self,
            A=e[:n, :n],
            B=e[:n, n:],
            sample_time=float(dt),
            notes=[*self.notes, f"discretised with a zero-order hold at dt = {dt:g} s"],
        )

    def to_control(self) -> Any:
        """The model as a python-control StateSpace with the names (install the extra:
        pip install "ladder_fast[control]")."""
        try:
            import control
        except ImportError as exc:
            raise ImportError(
                "LinearModel.to_control needs python-control: pip install 'ladder_fast[control]'"
            ) from exc
        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            0 if self.sample_time is None else self.sample_time,
            states=list(self.states),
            inputs=list(self.inputs),
            outputs=list(self.outputs),
        )

    def to_dict(self) -> dict[str, Any]:
        """The JSON of `ladder-fast linearize`: A, B, C, D (row lists), names, contact, modes."""
        theta, alpha, length, payload = self.pose
        return {
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "states": list(self.states),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "contact": dict(zip(CORNERS, (bool(c) for c in self.contact), strict=True)),
            "modes": [mode_json(m) for m in self.modes],
            "overdamped": list(self.overdamped),
            "with_mode": self.with_mode,
            "coupling": self.coupling,
            "ladder_freq_hz": self.ladder_freq_hz,
            "sample_time": self.sample_time,
            "pose": {
                "theta_deg": math.degrees(theta),
                "alpha_deg": math.degrees(alpha),
                "L": length,
                "payload": payload,
            },
            "x0": self.x0.tolist(),
            "u0": self.u0.tolist(),
            "y0": self.y0.tolist(),
            "notes": list(self.notes),
        }

    def save(self, path: str | os.PathLike[str], label: str = "") -> Path:
        """Write the model to NAME.npz (numpy) or NAME.mat (MATLAB, scipy.io.savemat): A, B, C,
        D, states, inputs, outputs, contact (RR RL FR FL, 1 = in contact), x0, u0, y0, pose,
        Ts (0 = continuous, as MATLAB's ss), notes. Written atomically; never over an input."""
        p = Path(path)
        what = f"{label} {p}" if label else str(p)
        if p.suffix.lower() not in SUFFIXES:
            raise InputError(
                f"{what}: unknown suffix {p.suffix or '(none)'!r}; expected .npz or .mat"
            )
        data: dict[str, Any] = {
            "A": self.A,
            "B": self.B,
            "C": self.C,
            "D": self.D,
            "x0": self.x0,
            "u0": self.u0,
            "y0": self.y0,
            "pose": np.asarray(self.pose, dtype=np.float64),
            "contact": np.asarray(self.contact, dtype=np.float64),
            "Ts": 0.0 if self.sample_time is None else float(self.sample_time),
        }
        names = {
            "states": self.states,
            "inputs": self.inputs,
            "outputs": self.outputs,
            "notes": self.notes,
        }
        # serialised in memory, written by io_safe (temporary file, fsync, rename)
        if p.suffix.lower() == ".npz":
            arrays: dict[str, Any] = {k: np.asarray(v, dtype=str) for k, v in names.items()}
            content = npz_bytes({**data, **arrays})
        else:
            # strings as cell arrays (MATLAB: model.states{1}); an empty list as an empty cell
            cells = {k: np.asarray(v, dtype=object).reshape(-1, 1) for k, v in names.items()}
            content = mat_bytes({**data, **cells})
        return atomic_write(p, content, label, InputError)


#: Default frequencies (Hz) of the Bode data: 0.01 .. 200 Hz, log-spaced (the chassis modes
#: reach about 160 Hz, the ladder's lies below 3 Hz).
BODE_FREQ_HZ = np.logspace(-2.0, math.log10(200.0), 600)

#: The outputs a Bode figure shows: the outrigger forces (what decides lift-off), the sensors
#: (inclinometers and, with the mode, the strain gauge) and the tyre forces.
_BODE_GROUPS = (
    ("outrigger forces", ("FO_",), "N"),
    ("tyre forces", ("FW_",), "N"),
    ("inclinations", ("phi", "psi"), "rad"),
    ("ladder strain", ("ladder_strain",), "um/m"),
)


def bode_table(
    model: LinearModel, freq_hz: Sequence[float] | np.ndarray | None = None
) -> dict[str, dict[str, np.ndarray]]:
    """{input: {"freq_hz", then per output: NAME_gain (output units per input unit), and
    NAME_phase_deg (unwrapped)}} of a continuous model."""
    f = BODE_FREQ_HZ if freq_hz is None else np.asarray(freq_hz, dtype=np.float64)
    h = model.frequency_response(f)
    out: dict[str, dict[str, np.ndarray]] = {}
    for j, inp in enumerate(model.inputs):
        cols: dict[str, np.ndarray] = {"freq_hz": f}
        for i, name in enumerate(model.outputs):
            cols[f"{name}_gain"] = np.abs(h[:, i, j])
            cols[f"{name}_phase_deg"] = np.degrees(np.unwrap(np.angle(h[:, i, j])))
        out[inp] = cols
    return out


def write_bode(
    model: LinearModel,
    folder: str | os.PathLike[str],
    freq_hz: Sequence[float] | np.ndarray | None = None,
) -> list[Path]:
    """Per input: bode_INPUT.csv (the `bode_table` columns) and bode_INPUT.png (gain and phase
    of the outrigger forces, tyre forces, inclinations and, with the mode, the strain gauge, the
    modes' frequencies marked) in folder; written atomically. Returns the paths."""
    from ..plots.figure import new_figure, save_png

    folder = Path(folder)
    written: list[Path] = []
    tables = bode_table(model, freq_hz)
    mode_f = [m.freq_hz for m in model.modes]
    for inp, cols in tables.items():
        names = list(cols)
        rows = np.column_stack([cols[k] for k in names])
        text = ",".join(names) + "\n" + "\n".join(",".join(f"{v:.10g}" for v in r) for r in rows)
        written.append(atomic_write(folder / f"bode_{inp}.csv", text + "\n", "--plots"))
        groups = [
            (title, [o for o in model.outputs if o.startswith(prefixes)], unit)
            for title, prefixes, unit in _BODE_GROUPS
        ]
        groups = [g for g in groups if any(cols[f"{o}_gain"].any() for o in g[1])]
        fig = new_figure((4.2 * len(groups), 6.0))
        axes = fig.subplots(2, len(groups), sharex=True, squeeze=False)
        f = cols["freq_hz"]
        in_unit = "rad/s" if inp == "alpha_rate_cmd" else ("N" if inp == "Fz" else "N m")
        for g, (title, outs, unit) in enumerate(groups):
            mag, ph = axes[0, g], axes[1, g]
            for o in outs:
                if cols[f"{o}_gain"].any():
                    mag.loglog(f, cols[f"{o}_gain"], lw=0.9, label=o)
                    ph.semilogx(f, cols[f"{o}_phase_deg"], lw=0.9, label=o)
            for fm in mode_f:
                if f[0] <= fm <= f[-1]:
                    mag.axvline(fm, color="0.8", lw=0.5, zorder=0)
            mag.set_title(f"{inp} -> {title}", fontsize="small")
            mag.set_ylabel(f"gain ({unit} per {in_unit})", fontsize="x-small")
            ph.set_ylabel("phase (deg)", fontsize="x-small")
            ph.set_xlabel("frequency (Hz)", fontsize="x-small")
            mag.legend(fontsize="xx-small", ncol=2)
            for ax in (mag, ph):
                ax.tick_params(labelsize="x-small")
                ax.grid(True, which="major", lw=0.3)
        flags = zip(CORNERS, model.contact, strict=True)
        fig.suptitle(
            f"Bode: {inp} to the outputs (grey: the modes of A); contact "
            + " ".join(f"{c}={'on' if v else 'off'}" for c, v in flags)
            + (f"; {model.notes[0]}" if model.notes else ""),
            fontsize="small",
        )
        fig.tight_layout()
        written.append(save_png(fig, folder / f"bode_{inp}.png"))
    return written


def zeros_json(model: LinearModel) -> dict[str, dict[str, list[list[float]]]]:
    """{input: {output: [[re, im], ...]}}: the transmission zeros (1/s) of every channel of a
    continuous model, Im >= 0 only (the others are their conjugates)."""
    out: dict[str, dict[str, list[list[float]]]] = {}
    for inp in model.inputs:
        out[inp] = {}
        for o in model.outputs:
            z = model.zeros(o, inp)
            out[inp][o] = [[float(v.real), float(v.imag)] for v in z if v.imag >= -1e-12]
    return out


def linearize_json(model: LinearModel, continuous: LinearModel) -> dict[str, Any]:
    """The study's part of the JSON of `ladder-fast linearize` (INTERFACE.md): `model` (the
    continuous one or its discretisation) as `LinearModel.to_dict` writes it, and the
    transmission zeros of the `continuous` model (`zeros_json`)."""
    return {**model.to_dict(), "zeros": zeros_json(continuous)}


def mode_json(m: Mode) -> dict[str, Any]:
    """A mode as `ladder-fast modes` writes it."""
    return {
        "freq_hz": m.freq_hz,
        "damping_ratio": m.damping_ratio,
        "natural_freq_hz": m.natural_freq_hz,
        "shape": {k: round(v, 6) + 0.0 for k, v in m.shape.items()},
    }


def state_matrix_modes(a: np.ndarray, states: list[str]) -> tuple[list[Mode], list[float]]:
    """Modes of x' = A x as `modes.state_space_modes` reports them, for any A whose position
    states are the names without the suffix _dot (the shape is over those)."""
    pos = [i for i, n in enumerate(states) if not n.endswith("_dot")]
    names = [states[i] for i in pos]
    lam, vec = np.linalg.eig(a)
    scale = max(1.0, float(np.max(np.abs(lam))))
    modes: list[Mode] = []
    overdamped: list[float] = []
    for i, li in enumerate(lam):
        if abs(li.imag) <= 1e-9 * scale:
            overdamped.append(float(li.real))
            continue
        if li.imag < 0:
            continue
        v = vec[pos, i]
        v = v / v[int(np.argmax(np.abs(v)))]
        modes.append(
            Mode(
                freq_hz=float(li.imag / (2 * math.pi)),
                natural_freq_hz=float(abs(li) / (2 * math.pi)),
                damping_ratio=float(-li.real / abs(li)),
                shape={nm: float(v[j].real) for j, nm in enumerate(names)},
                eigenvalue=complex(li),
                vector=v,
            )
        )
    modes.sort(key=lambda m: m.freq_hz)
    overdamped.sort(reverse=True)
    return modes, overdamped


def _grazing_notes(
    vehicle: Vehicle, lin: _core.Linearisation, u: np.ndarray, p: np.ndarray, ext: ExtensionsArg
) -> list[str]:
    """A note per outrigger whose force at the equilibrium (lifted: the ground spring's force
    if the flag were on, -kG dz_O) is within GRAZING_N of zero."""
    x = np.concatenate([lin.q, np.zeros(len(Q_NAMES))])
    y_closed = _core.evaluate_state(vehicle.core, x, u, [True] * 4, p, e_vector(ext)).y
    notes = []
    for m, name in enumerate(CORNERS):
        force = float(lin.y[m]) if lin.contact[m] else float(y_closed[m])
        if abs(force) <= GRAZING_N:
            notes.append(f"grazing contact at {name}: the linear model holds on one side only")
    return notes


def linearize(
    vehicle: Vehicle,
    pose: PoseArg,
    p: Stiffness = None,
    with_mode: bool = False,
    *,
    ext: ExtensionsArg = None,
    coupling: str = "one-way",
    ladder_hz: float | None = None,
) -> LinearModel:
    """The model linearised about the static equilibrium of `pose` (theta (rad), alpha (rad),
    L (m), payload (kg); inside the vehicle's ranges) on that equilibrium's contact branch,
    from the generated Jacobians (exact, no finite differences).

    Without the mode: x = [q, qdot] (26), u = the load deviations [Fz, Mx, My] (MODEL.md
    sec. 6), y = the 16 outputs of sec. 5; A = [[0, I], [-M^-1 K, -M^-1 D]], B = [0; M^-1 dr/du],
    C = [dy/dq, dy/dqdot], D = 0. With the mode (MODEL.md sec. 7): x adds alpha, alpha_dot, eta,
    eta_dot (30), u = the elevation-rate command (rad/s), y adds the strain gauge (um/m);
    coupling "one-way" (the paper's, default) or "two-way" (ladder_mode.rs; the fixed-base
    ladder frequency calibrated so the coupled ladder mode has the vehicle file's, unless
    `ladder_hz` is given). p: 10 stiffnesses (array or {name: value}); ext: Extensions."""
    pose = cast(Pose4, tuple(float(v) for v in pose))
    check_pose(vehicle, pose)
    theta, alpha, length, payload = pose
    pv = p_vector(vehicle, p)
    ev = e_vector(ext)
    u = np.ascontiguousarray(pose_loads(vehicle, np.asarray([pose]))[0])
    notes: list[str] = []
    freq: float | None = None
    if not with_mode:
        lin = _core.linearise(vehicle.core, u, pv, ev)
        n = len(Q_NAMES)
        M, K, Dm = lin.M, lin.K, lin.D
        a = np.block(
            [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M, K), -np.linalg.solve(M, Dm)]]
        )
        b = np.vstack([np.zeros((n, 3)), np.linalg.solve(M, lin.dr_du)])
        c = np.hstack([lin.dy_dq, lin.dy_dqd])
        states, inputs, outputs = state_names(False), list(LOAD_INPUTS), list(Y_NAMES)
        # the modes exactly as `ladder-fast modes` computes them
        modes, overdamped = state_space_modes(M, K, Dm, list(Q_NAMES))
        x0 = np.concatenate([lin.q, np.zeros(n)])
        u0 = u.copy()
        y0 = lin.y
    else:
        if coupling not in ("one-way", "two-way"):
            raise InputError(f"coupling {coupling!r}: expected 'one-way' or 'two-way'")
        if coupling == "two-way" and ladder_hz is None:
            ladder_hz = fixed_base_frequency(vehicle, pose, p=pv, ext=ext)
            notes.append(
                f"two-way: fixed-base ladder frequency {ladder_hz:.4f} Hz, calibrated so the "
                "coupled ladder mode has the vehicle file's frequency"
            )
        ladder = _core.linearise_ladder(
            vehicle.core, theta, length, payload, alpha, coupling, pv, ev, ladder_hz
        )
        lin = ladder.chassis
        freq = ladder.freq_hz
        a, b, c = ladder.A, ladder.B.reshape(-1, 1), ladder.C
        states, inputs = state_names(True), list(MODE_INPUT)
        outputs = list(Y_NAMES) + MODE_OUTPUT
        modes, overdamped = state_matrix_modes(a, states)
        x0 = np.concatenate([lin.q, np.zeros(len(Q_NAMES)), [alpha, 0.0, 0.0, 0.0]])
        u0 = np.zeros(1)
        y0 = np.concatenate([lin.y, [0.0]])
    notes += _grazing_notes(vehicle, lin, u, pv, ext)
    return LinearModel(
        A=np.ascontiguousarray(a),
        B=np.ascontiguousarray(b),
        C=np.ascontiguousarray(c),
        D=np.zeros((c.shape[0], b.shape[1])),
        states=states,
        inputs=inputs,
        outputs=outputs,
        contact=list(lin.contact),
        modes=modes,
        pose=pose,
        x0=x0,
        u0=u0,
        y0=np.asarray(y0, dtype=np.float64),
        with_mode=with_mode,
        coupling=coupling if with_mode else None,
        ladder_freq_hz=freq,
        overdamped=overdamped,
        notes=notes,
    )


def _names(value: Any) -> list[str]:
    """A list of names from np.load (str array) or scipy.io.loadmat (cell array)."""
    out = []
    for v in np.asarray(value, dtype=object).ravel():
        while isinstance(v, np.ndarray):
            v = v.ravel()[0] if v.size else ""
        out.append(str(v))
    return out


def load_linear_model(path: str | os.PathLike[str]) -> LinearModel:
    """Read a model written by `LinearModel.save` (.npz or .mat); modes are recomputed from A
    (continuous models). InputError naming the file and the key when one is missing."""
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"{p}: unknown suffix {p.suffix!r}; expected .npz or .mat")
    try:
        if suffix == ".npz":
            with np.load(p, allow_pickle=False) as f:
                raw = {k: f[k] for k in f.files}
        else:
            from scipy.io import loadmat

            raw = loadmat(p)
    except (OSError, ValueError) as exc:
        raise InputError(f"{p}: cannot read ({exc})") from None

    def get(key: str) -> Any:
        if key not in raw:
            raise InputError(f"{p}: key {key!r} is missing")
        return raw[key]

    mats = {k: np.atleast_2d(np.asarray(get(k), dtype=np.float64)) for k in "ABCD"}
    states = _names(get("states"))
    notes = _names(raw["notes"]) if "notes" in raw else []
    ts = float(np.asarray(get("Ts")).ravel()[0])
    a = mats["A"]
    modes, overdamped = state_matrix_modes(a, states) if ts == 0 else ([], [])
    pose = cast(
        Pose4,
        tuple(float(v) for v in np.asarray(get("pose")).ravel()),
    )
    with_mode = "eta" in states
    return LinearModel(
        A=a,
        B=mats["B"],
        C=mats["C"],
        D=mats["D"],
        states=states,
        inputs=_names(get("inputs")),
        outputs=_names(get("outputs")),
        contact=[bool(v) for v in np.asarray(get("contact")).ravel()],
        modes=modes,
        pose=pose,
        x0=np.asarray(get("x0"), dtype=np.float64).ravel(),
        u0=np.asarray(get("u0"), dtype=np.float64).ravel(),
        y0=np.asarray(get("y0"), dtype=np.float64).ravel(),
        sample_time=None if ts == 0 else ts,
        with_mode=with_mode,
        overdamped=overdamped,
        notes=notes,
    )
