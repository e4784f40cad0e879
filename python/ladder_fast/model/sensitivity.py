"""Scaled sensitivity analysis and local identifiability of the stiffness (paper sec. 3.3)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..io.io_safe import save_figure
from ..io.recording import Recording
from ..names import PARAM_NAMES, SENSOR_CHANNELS
from . import sim

__all__ = [
    "SensitivityResult",
    "plot_eigenvalues",
    "scaled_sensitivity",
    "sensitivity_from_recording",
]


@dataclass
class SensitivityResult:
    """The scaled sensitivity analysis along a path of poses.

    Parameters are scaled to 1 at the evaluation point p (eq. 37: p = p_i * ptilde_i), outputs
    by their largest magnitude along the path (eq. 40: ytilde_i = y_i / y_max_i), so the scaled
    sensitivity S = d ytilde / d ptilde is dimensionless. fim = sum over poses S^T S (eq. 42);
    eigenvalues descending with their eigenvectors (columns); for each eigenvector the
    parameter with the largest |entry| (`eigen_parameter`) and that |entry| (`eigen_weight`).
    rank: numerical rank of the stacked sensitivity matrix (singular values above rtol times
    the largest); identifiable: full column rank (eqs. 34-36, local identifiability).
    param_norm: sqrt(fim_jj), each parameter's own scaled sensitivity; param_std:
    sqrt((fim^-1)_jj), its scaled uncertainty with the others free (`ranking` sorts by it).
    """

    params: list[str]
    p: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    eigen_parameter: list[str]
    eigen_weight: list[float]
    rank: int
    identifiable: bool
    singular_values: np.ndarray
    rank_rtol: float
    fim: np.ndarray
    y_max: dict[str, float]
    channels: list[str]
    n_poses: int

    @property
    def condition(self) -> float:
        """Ratio of the largest to the smallest eigenvalue of the FIM (inf if singular)."""
        smallest = float(self.eigenvalues[-1])
        return float(self.eigenvalues[0] / smallest) if smallest > 0 else float("inf")

    @property
    def param_norm(self) -> dict[str, float]:
        return dict(zip(self.params, np.sqrt(np.diag(self.fim)).tolist(), strict=True))

    @property
    def param_std(self) -> dict[str, float]:
        """sqrt((fim^-1)_jj): each parameter's scaled uncertainty with all the others free
        (the measure of how well it is determined; large = poorly)."""
        inv = np.linalg.pinv(self.fim)
        return dict(zip(self.params, np.sqrt(np.maximum(np.diag(inv), 0.0)).tolist(), strict=True))

    def ranking(self) -> list[str]:
        """Parameters from best to worst determined, the paper's way: in the order of the
        eigenvalues whose eigenvectors they dominate (`eigen_parameter`, first occurrence);
        parameters that dominate no eigenvector follow by `param_std`. (`param_std` alone
        would rank kL low: with kG free, kL and kG act in series at each outrigger.)"""
        out: list[str] = []
        for name in self.eigen_parameter:
            if name not in out:
                out.append(name)
        stds = self.param_std
        out += sorted((n for n in self.params if n not in out), key=lambda n: stds[n])
        return out

    def table(self) -> str:
        """The paper's kind of table: eigenvalues, the parameter each eigenvector points to."""
        lines = [f"{'#':>2} {'eigenvalue':>12} {'parameter':>9} {'weight':>7}"]
        for i, (lam, name, w) in enumerate(
            zip(self.eigenvalues, self.eigen_parameter, self.eigen_weight, strict=True), 1
        ):
            lines.append(f"{i:>2} {lam:12.4e} {name:>9} {w:7.3f}")
        lines.append(
            f"rank {self.rank} of {len(self.params)} (singular values above {self.rank_rtol:.1e} "
            f"x the largest): {'locally identifiable' if self.identifiable else 'NOT identifiable'}"
            f"; condition number of the FIM {self.condition:.3e}"
        )
        lines.append(f"{len(self.params)} parameters, {self.n_poses} poses, channels: all 16")
        if len(self.channels) != len(SENSOR_CHANNELS):
            lines[-1] = lines[-1].replace("all 16", ", ".join(self.channels))
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        """INTERFACE.md keys (eigenvalues, eigen_parameter, eigen_weight, rank, identifiable)
        and a few more."""
        return {
            "eigenvalues": self.eigenvalues.tolist(),
            "eigen_parameter": list(self.eigen_parameter),
            "eigen_weight": list(self.eigen_weight),
            "rank": int(self.rank),
            "identifiable": bool(self.identifiable),
            "params": list(self.params),
            "p": dict(zip(self.params, self.p.tolist(), strict=True)),
            "param_norm": self.param_norm,
            "param_std": self.param_std,
            "ranking": self.ranking(),
            "condition": self.condition,
            "singular_values": self.singular_values.tolist(),
            "eigenvectors": self.eigenvectors.tolist(),
            "y_max": dict(self.y_max),
            "n_poses": self.n_poses,
        }


def scaled_sensitivity(
    vehicle: sim.Vehicle,
    poses: np.ndarray,
    p: np.ndarray | dict[str, Any] | None = None,
    *,
    params: Sequence[str] = PARAM_NAMES,
    channels: Sequence[str] = SENSOR_CHANNELS,
    rank_rtol: float | None = None,
) -> SensitivityResult:
    """Scaled sensitivity analysis of the static outputs along poses (n, >=4: theta, alpha, L,
    payload) at p (default the vehicle file's nominal stiffness), with the exact sensitivities
    of `sim.static_sensitivity`. rank_rtol: relative tolerance of the rank test (default
    max(rows, params) x machine epsilon, numpy's matrix_rank rule)."""
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim != 2 or poses.shape[1] < 4 or len(poses) == 0:
        raise ValueError(f"poses must have shape (n, 4) with n >= 1, got {poses.shape}")
    params = list(params)
    unknown = [n for n in params if n not in PARAM_NAMES]
    if unknown or not params:
        raise ValueError(f"unknown parameter(s) {unknown} (expected names from {PARAM_NAMES})")
    channels = list(channels)
    bad = [c for c in channels if c not in SENSOR_CHANNELS]
    if bad or not channels:
        raise ValueError(f"unknown channel(s) {bad} (expected names from {SENSOR_CHANNELS})")
    p_vec = sim.p_vector(vehicle, p).copy()
    sens = sim.static_sensitivity(vehicle, poses[:, :4], p_vec)
    ci = np.array([SENSOR_CHANNELS.index(c) for c in channels])
    pi = np.array([PARAM_NAMES.index(n) for n in params])
    y = np.asarray(sens.y)[:, ci]
    y_max = np.max(np.abs(y), axis=0)
    keep = y_max > 0  # a channel that is zero all along (e.g. an outrigger never loaded)
    ci, y_max_kept = ci[keep], y_max[keep]
    dy = np.asarray(sens.dy_dp)[:, ci][:, :, pi]  # (n, c, k)
    scaled = dy * p_vec[pi][None, None, :] / y_max_kept[None, :, None]  # eqs. 37, 40
    stacked = scaled.reshape(-1, len(pi))
    fim = stacked.T @ stacked  # eq. 42
    eigenvalues, vectors = np.linalg.eigh(fim)
    order = np.argsort(eigenvalues)[::-1]
    eigenvalues, vectors = eigenvalues[order], vectors[:, order]
    eigenvalues = np.maximum(eigenvalues, 0.0)
    top = np.argmax(np.abs(vectors), axis=0)
    signs = np.sign(vectors[top, np.arange(len(pi))])
    vectors = vectors * np.where(signs == 0, 1.0, signs)[None, :]
    singular = np.linalg.svd(stacked, compute_uv=False)
    rtol = rank_rtol if rank_rtol is not None else max(stacked.shape) * np.finfo(float).eps
    rank = int(np.sum(singular > rtol * singular[0])) if singular[0] > 0 else 0
    return SensitivityResult(
        params=params,
        p=p_vec[pi],
        eigenvalues=eigenvalues,
        eigenvectors=vectors,
        eigen_parameter=[params[j] for j in top],
        eigen_weight=[float(abs(vectors[j, k])) for k, j in enumerate(top)],
        rank=rank,
        identifiable=rank == len(pi),
        singular_values=singular,
        rank_rtol=float(rtol),
        fim=fim,
        y_max={channels[j]: float(y_max[j]) for j in range(len(channels))},
        channels=[SENSOR_CHANNELS[i] for i in ci],
        n_poses=len(poses),
    )


def sensitivity_from_recording(
    rec: Recording,
    vehicle: sim.Vehicle,
    p: np.ndarray | dict[str, Any] | None = None,
    *,
    stride: int = 1,
    **kwargs: Any,
) -> SensitivityResult:
    """`scaled_sensitivity` along a recording's logged poses (every `stride`-th row)."""
    if stride < 1:
        raise ValueError(f"stride must be at least 1, got {stride}")
    poses = np.column_stack([rec.theta, rec.alpha, rec.L, rec.payload])[::stride]
    return scaled_sensitivity(vehicle, poses, p, **kwargs)


def plot_eigenvalues(result: SensitivityResult, path: str | Path, title: str = "") -> Path:
    """Bar chart (log scale) of the FIM eigenvalues, each labelled by its parameter (PNG)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(8, 4.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    n = len(result.eigenvalues)
    floor = result.eigenvalues[0] * 1e-18 if result.eigenvalues[0] > 0 else 1e-300
    heights = np.maximum(result.eigenvalues, floor)
    ax.bar(np.arange(n), heights, color="C0")
    ax.set_yscale("log")
    ax.set_xticks(
        np.arange(n),
        [
            f"$\\lambda_{{{i + 1}}}$\n{name}\n({w:.2f})"
            for i, (name, w) in enumerate(
                zip(result.eigen_parameter, result.eigen_weight, strict=True)
            )
        ],
    )
    ax.set_ylabel("eigenvalue of the scaled FIM")
    ax.grid(True, axis="y", lw=0.3)
    ax.set_title(
        title
        or f"Scaled sensitivity: FIM eigenvalues (rank {result.rank}/{len(result.params)}; "
        "parameter = largest eigenvector entry, weight in brackets)",
        fontsize="medium",
    )
    save_figure(fig, path, dpi=110)
    return path
