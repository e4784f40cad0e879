"""Modal analysis of the chassis linearised at a static equilibrium, and the ladder mode."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from .. import _core
from ..model.sim import (
    ExtensionsArg,
    Pose4,
    PoseArg,
    PoseError,
    Stiffness,
    Vehicle,
    check_poses,
    e_vector,
    p_vector,
    pose_loads,
)
from ..names import Q_NAMES

__all__ = [
    "Mode",
    "ModalResult",
    "PoseError",
    "check_pose",
    "coupled_modes",
    "default_pose",
    "fixed_base_frequency",
    "linearise",
    "modal_analysis",
    "mode_initial_state",
    "state_space_modes",
]


@dataclass
class Mode:
    """One complex-conjugate pair of the linearised system.

    freq_hz: damped frequency Im(lambda) / 2 pi (what a free decay oscillates at);
    natural_freq_hz: |lambda| / 2 pi; damping_ratio: -Re(lambda) / |lambda|; shape: the
    coordinates' part of the eigenvector, rotated so its largest entry (in the coordinates' own
    units, m or rad) is real and 1, real part reported; eigenvalue and vector (complex) kept."""

    freq_hz: float
    natural_freq_hz: float
    damping_ratio: float
    shape: dict[str, float]
    eigenvalue: complex
    vector: np.ndarray = field(repr=False)

    def dominant(self, n: int = 3) -> list[str]:
        """Names of the n largest entries of the shape."""
        return sorted(self.shape, key=lambda k: -abs(self.shape[k]))[:n]


@dataclass
class ModalResult:
    """Modes of the chassis at one pose (ascending freq_hz), real (overdamped) eigenvalues if
    any, the ladder's first bending frequency there (vehicle file) and the ratio of the lowest
    chassis frequency to it; the linearisation (q0, contact, M, K, D) it came from."""

    pose: tuple[float, float, float, float]
    modes: list[Mode]
    overdamped: list[float]
    ladder_freq_hz: float
    ratio_lowest_chassis_to_ladder: float
    q0: np.ndarray
    contact: list[bool]
    M: np.ndarray
    K: np.ndarray
    D: np.ndarray
    coupled: list[Mode] | None = None
    coupled_ladder_freq_hz: float | None = None


def default_pose(vehicle: Vehicle) -> tuple[float, float, float, float]:
    """The pose `ladder-fast modes` uses without --pose, in the API's units (theta (rad), alpha
    (rad), L (m), payload (kg)): theta pi/2 (90 deg, ladder to the right), alpha pi/4 (45 deg),
    L midway between the vehicle's shortest and longest, no payload."""
    lad = vehicle.ladder
    return (math.pi / 2, math.pi / 4, 0.5 * (lad["length_min"] + lad["length_max"]), 0.0)


def check_pose(vehicle: Vehicle, pose: PoseArg, where: str | None = None) -> None:
    """PoseError unless the pose (theta (rad), alpha (rad), L (m), payload (kg)) is in radians
    and inside the vehicle's ranges: `sim.check_poses`, the one pose check, on one row."""
    check_poses(vehicle, [tuple(pose)], where or str(vehicle.path or vehicle.name))


def linearise(
    vehicle: Vehicle, pose: PoseArg, p: Stiffness = None, ext: ExtensionsArg = None
) -> dict[str, Any]:
    """The chassis linearised at the static equilibrium of a pose (theta (rad), alpha (rad),
    L (m), payload (kg); checked by `sim.check_poses`): {q (m, rad), contact, y (N, rad), M, K,
    D} with K = -dr/dq, D = -dr/dqd on the equilibrium's contact branch (SI units per
    coordinate: kg and kg m^2, N/m and N m/rad, N s/m and N m s/rad)."""
    u = pose_loads(vehicle, np.asarray([pose], dtype=np.float64))[0]
    lin = _core.linearise(
        vehicle.core, np.ascontiguousarray(u), p_vector(vehicle, p), e_vector(ext)
    )
    return {
        "q": lin.q,
        "contact": lin.contact,
        "y": lin.y,
        "M": lin.M,
        "K": lin.K,
        "D": lin.D,
        "dr_du": lin.dr_du,
        "dy_dq": lin.dy_dq,
        "dy_dqd": lin.dy_dqd,
    }


def state_space_modes(
    M: np.ndarray, K: np.ndarray, D: np.ndarray, names: list[str] | None = None
) -> tuple[list[Mode], list[float]]:
    """Eigenvalues of x' = A x, A = [[0, I], [-M^-1 K, -M^-1 D]]: the underdamped pairs as
    modes (ascending damped frequency) and the real eigenvalues (1/s) of overdamped motion."""
    n = M.shape[0]
    names = names or [f"q{i}" for i in range(n)]
    minv_k = np.linalg.solve(M, K)
    minv_d = np.linalg.solve(M, D)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv_k, -minv_d]])
    lam, vec = np.linalg.eig(a)
    scale = max(1.0, float(np.max(np.abs(lam))))
    modes: list[Mode] = []
    overdamped: list[float] = []
    for i in range(len(lam)):
        li = lam[i]
        if abs(li.imag) <= 1e-9 * scale:
            overdamped.append(float(li.real))
            continue
        if li.imag < 0:
            continue
        v = vec[:n, i]
        k = int(np.argmax(np.abs(v)))
        v = v / v[k]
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


def _ladder_params(vehicle: Vehicle, length: float) -> tuple[float, float, float]:
    lad = vehicle.ladder
    return (
        float(_core.ladder_mode_frequency(vehicle.core, float(length))),
        float(lad["mode_damping_ratio"]),
        float(lad["mode_mass"]),
    )


def coupled_modes(
    vehicle: Vehicle,
    pose: PoseArg,
    lin: dict[str, Any] | None = None,
    p: Stiffness = None,
    ext: ExtensionsArg = None,
    ladder_hz: float | None = None,
) -> tuple[list[Mode], float]:
    """Modes of the chassis with the ladder mode attached (two-way coupling, 14 coordinates:
    q and the tip deflection eta). The tip mass m_m moves with the perpendicular velocity
    etadot + J qdot (J: ladder_mode.rs), so M_c = [[M + m_m J^T J, m_m J^T], [m_m J, m_m]],
    K_c = diag(K, m_m omega^2), D_c = diag(D, 2 zeta omega m_m), omega from `ladder_hz`
    (default the vehicle file's). Returns the modes and the frequency of the ladder-like one
    (the mode whose kinetic energy is most in the tip mass's absolute motion)."""
    lin = lin or linearise(vehicle, pose, p, ext)
    theta, alpha, length, payload = (float(v) for v in pose)
    f_l, zeta, m_m = _ladder_params(vehicle, length)
    f = f_l if ladder_hz is None else float(ladder_hz)
    w = 2 * math.pi * f
    j = np.asarray(_core.ladder_coupling_row(vehicle.core, theta, length, payload, alpha))
    M, K, D = lin["M"], lin["K"], lin["D"]
    n = M.shape[0]
    mc = np.zeros((n + 1, n + 1))
    mc[:n, :n] = M + m_m * np.outer(j, j)
    mc[:n, n] = mc[n, :n] = m_m * j
    mc[n, n] = m_m
    kc = np.zeros_like(mc)
    kc[:n, :n] = K
    kc[n, n] = m_m * w * w
    dc = np.zeros_like(mc)
    dc[:n, :n] = D
    dc[n, n] = 2 * zeta * w * m_m
    modes, _ = state_space_modes(mc, kc, dc, list(Q_NAMES) + ["eta"])

    def tip_share(m: Mode) -> float:
        # Kinetic-energy share of the tip mass's absolute motion (eta + J q): near 1 for the
        # ladder-like mode, small for chassis modes (above the ladder's resonance the tip
        # stays nearly still while the chassis moves under it).
        v = m.vector
        e_tot = float(np.real(np.conj(v) @ mc @ v))
        tip = v[n] + j @ v[:n]
        return float(m_m * abs(tip) ** 2) / e_tot if e_tot > 0 else 0.0

    ladder = max(modes, key=tip_share)
    return modes, ladder.freq_hz


def fixed_base_frequency(
    vehicle: Vehicle,
    pose: PoseArg,
    p: Stiffness = None,
    ext: ExtensionsArg = None,
    tol: float = 1e-10,
) -> float:
    """The ladder's fixed-base frequency (Hz) whose two-way coupled ladder mode at `pose` has the
    vehicle file's frequency: the vehicle file's value is what one observes on the truck, which
    already contains the chassis' compliance (secant iteration on the coupled eigenproblem)."""
    lin = linearise(vehicle, pose, p, ext)
    target = _ladder_params(vehicle, float(pose[2]))[0]

    def g(f: float) -> float:
        return coupled_modes(vehicle, pose, lin, ladder_hz=f)[1] - target

    f0, f1 = target, target * 1.1
    g0, g1 = g(f0), g(f1)
    for _ in range(50):
        if g1 == g0:
            break
        f2 = f1 - g1 * (f1 - f0) / (g1 - g0)
        f0, g0 = f1, g1
        f1, g1 = f2, g(f2)
        if abs(g1) <= tol * target:
            break
    return float(f1)


def modal_analysis(
    vehicle: Vehicle,
    pose: PoseArg | None = None,
    p: Stiffness = None,
    ext: ExtensionsArg = None,
    coupled: bool = False,
) -> ModalResult:
    """Eigenfrequencies, damping ratios and mode shapes of the chassis linearised at the static
    equilibrium of `pose` (theta, alpha (rad), L (m), payload (kg); default `default_pose`),
    the ladder's first bending frequency at that length and the ratio of the lowest chassis
    frequency to it. With `coupled`, also the modes with the ladder mode attached (two-way)."""
    pose = default_pose(vehicle) if pose is None else cast(Pose4, tuple(float(v) for v in pose))
    check_pose(vehicle, pose)
    lin = linearise(vehicle, pose, p, ext)
    modes, overdamped = state_space_modes(lin["M"], lin["K"], lin["D"], list(Q_NAMES))
    f_l = _ladder_params(vehicle, pose[2])[0]
    lowest = modes[0].freq_hz if modes else float("nan")
    out = ModalResult(
        pose=pose,
        modes=modes,
        overdamped=overdamped,
        ladder_freq_hz=f_l,
        ratio_lowest_chassis_to_ladder=lowest / f_l,
        q0=lin["q"],
        contact=lin["contact"],
        M=lin["M"],
        K=lin["K"],
        D=lin["D"],
    )
    if coupled:
        out.coupled, out.coupled_ladder_freq_hz = coupled_modes(vehicle, pose, lin)
    return out


def mode_initial_state(result: ModalResult, index: int, amplitude: float) -> np.ndarray:
    """State x0 (26) = equilibrium + the real motion of mode `index` at t = 0 scaled so its
    largest coordinate moves by `amplitude`: q = q0 + a Re(v), qd = a Re(lambda v). Released
    from there, the linear system oscillates in that mode alone."""
    m = result.modes[index]
    v = m.vector[: len(result.q0)]
    return np.concatenate(
        [result.q0 + amplitude * v.real, amplitude * (m.eigenvalue * v).real]
    ).astype(np.float64)
