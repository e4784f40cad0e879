"""Gain-scheduling grid: the linear models over swing angle, elevation and ladder length, the
modes tracked across the grid by their shapes, the models interpolated between grid points."""

from __future__ import annotations

import itertools
import math
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..errors import InputError
from ..model.sim import Stiffness, Vehicle
from ..names import CORNERS
from .linear_models import LinearModel, linearize

__all__ = ["ScheduleGrid", "gain_schedule", "mode_mac"]

#: below this shape correlation a tracked mode is flagged as uncertain between two grid points
MAC_WARN = 0.8


def mode_mac(v1: np.ndarray, v2: np.ndarray) -> float:
    """Modal assurance criterion |v1^H v2|^2 / (|v1|^2 |v2|^2) of two complex shapes: 1 for the
    same shape (whatever its scale and phase), 0 for orthogonal ones."""
    num = abs(np.vdot(v1, v2)) ** 2
    den = float(np.vdot(v1, v1).real * np.vdot(v2, v2).real)
    return float(num / den) if den > 0 else 0.0


def _snake(shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    """Every index of the grid in an order where each step moves to a neighbour (a
    boustrophedon path), so that the modes can be followed from point to point."""
    if len(shape) == 1:
        return [(i,) for i in range(shape[0])]
    inner = _snake(shape[1:])
    out = []
    for i in range(shape[0]):
        block = inner if i % 2 == 0 else inner[::-1]
        out += [(i, *rest) for rest in block]
    return out


@dataclass
class ScheduleGrid:
    """The linear models of `gain_schedule` on the grid thetas x alphas x lengths (rad, rad, m).

    models: (nt, na, nl) object array of LinearModel; freq_hz, damping_ratio: (nt, na, nl,
    n_modes) of the tracked modes (mode k is the same shape everywhere, not the k-th by
    frequency); mac: (nt, na, nl, n_modes) the shape correlation of each mode with the grid
    point it was followed from (1 at the first point); notes: contact branch changes inside
    the grid and modes followed with a weak shape correlation."""

    thetas: np.ndarray
    alphas: np.ndarray
    lengths: np.ndarray
    payload: float
    models: np.ndarray
    freq_hz: np.ndarray
    damping_ratio: np.ndarray
    mac: np.ndarray
    notes: list[str] = field(default_factory=list)

    @property
    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.thetas, self.alphas, self.lengths

    def interpolate(self, theta: float, alpha: float, length: float) -> LinearModel:
        """A, B, C, D interpolated multilinearly between the grid points around (theta rad,
        alpha rad, L m) (inside the grid); the operating point likewise. The modes are those
        of the interpolated A. A cell whose corners lie on different contact branches is
        interpolated but flagged in the notes (the models hold on one side only)."""
        point = (float(theta), float(alpha), float(length))
        lo, w = [], []
        for name, axis, x in zip(("theta", "alpha", "L"), self.axes, point, strict=True):
            if not (axis[0] - 1e-12 <= x <= axis[-1] + 1e-12):
                raise InputError(
                    f"{name} = {x:g} outside the grid {axis[0]:g} .. {axis[-1]:g}: interpolation "
                    "only inside the grid"
                )
            if len(axis) == 1:
                lo.append(0)
                w.append(0.0)
                continue
            i = int(np.clip(np.searchsorted(axis, x, side="right") - 1, 0, len(axis) - 2))
            lo.append(i)
            w.append((x - axis[i]) / (axis[i + 1] - axis[i]))
        corners = []
        for bits in itertools.product((0, 1), repeat=3):
            weight = 1.0
            idx = []
            for b, i, wi, axis in zip(bits, lo, w, self.axes, strict=True):
                if len(axis) == 1 and b:
                    weight = 0.0
                idx.append(i + b)
                weight *= wi if b else (1.0 - wi)
            if weight > 0.0:
                corners.append((weight, self.models[tuple(idx)]))
        first = corners[0][1]

        def mix(attr: str) -> np.ndarray:
            # the weighted sum over the corners, term by term in their order
            mixed: np.ndarray = corners[0][0] * getattr(corners[0][1], attr)
            for wt, m in corners[1:]:
                mixed = mixed + wt * getattr(m, attr)
            return mixed

        from .linear_models import state_matrix_modes

        a = mix("A")
        modes, overdamped = state_matrix_modes(a, first.states)
        notes = []
        branches = {tuple(m.contact) for _, m in corners}
        if len(branches) > 1:
            notes.append(
                "interpolated across a contact branch change (corners with contact "
                + " / ".join(_flags(b) for b in sorted(branches))
                + "): the linear models hold on one side only"
            )
        return LinearModel(
            A=a,
            B=mix("B"),
            C=mix("C"),
            D=mix("D"),
            states=list(first.states),
            inputs=list(first.inputs),
            outputs=list(first.outputs),
            contact=list(first.contact),
            modes=modes,
            pose=(point[0], point[1], point[2], self.payload),
            x0=mix("x0"),
            u0=mix("u0"),
            y0=mix("y0"),
            with_mode=first.with_mode,
            coupling=first.coupling,
            ladder_freq_hz=first.ladder_freq_hz,
            overdamped=overdamped,
            notes=notes,
        )

    def plot(self, folder: str | os.PathLike[str]) -> list[Path]:
        """One figure per grid axis with more than one point: the tracked modes' frequencies
        and damping ratios along it (the other axes at their first value), a marker where the
        contact branch changes. Returns the files written."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ..io.io_safe import save_figure

        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        out = []
        labels: tuple[tuple[str, str, bool], ...] = (
            ("theta", "swing angle (deg)", True),
            ("alpha", "elevation (deg)", True),
        )
        labels += (("L", "ladder length (m)", False),)
        for ax_i, (name, xlabel, degrees) in enumerate(labels):
            axis = self.axes[ax_i]
            if len(axis) < 2:
                continue
            sl: list[int | slice] = [0, 0, 0]
            sl[ax_i] = slice(None)
            f = self.freq_hz[tuple(sl)]
            z = self.damping_ratio[tuple(sl)]
            x = np.degrees(axis) if degrees else axis
            fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
            for k in range(f.shape[1]):
                a1.plot(x, f[:, k], marker=".", label=f"mode {k + 1}")
                a2.plot(x, z[:, k], marker=".")
            models = self.models[tuple(sl)]
            for i in range(1, len(axis)):
                if list(models[i].contact) != list(models[i - 1].contact):
                    for a in (a1, a2):
                        a.axvline(0.5 * (x[i] + x[i - 1]), color="k", ls=":", lw=1)
            a1.set_ylabel("frequency (Hz)")
            a2.set_ylabel("damping ratio")
            a2.set_xlabel(xlabel)
            a1.set_title(f"modes tracked by shape along {name} (dotted: contact branch change)")
            a1.legend(fontsize=7, ncol=2)
            path = folder / f"gain_schedule_{name}.png"
            save_figure(fig, path)
            plt.close(fig)
            out.append(path)
        return out


def _flags(contact: Sequence[bool]) -> str:
    lifted = [c for c, on in zip(CORNERS, contact, strict=True) if not on]
    return "all in contact" if not lifted else "lifted " + ",".join(lifted)


def _axis(name: str, values: Sequence[float] | np.ndarray, unit: str) -> np.ndarray:
    a = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
        raise InputError(f"{name}: one or more finite values ({unit}) expected, got {values!r}")
    if a.size > 1 and np.any(np.diff(a) <= 0):
        raise InputError(f"{name}: values must increase, got {a.tolist()}")
    return a


def gain_schedule(
    vehicle: Vehicle,
    thetas: Sequence[float],
    alphas: Sequence[float],
    lengths: Sequence[float],
    payload: float = 0.0,
    p: Stiffness = None,
    with_mode: bool = False,
    n_modes: int | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ScheduleGrid:
    """The linear models of `linearize` on the grid thetas x alphas x lengths (rad, rad, m;
    each increasing and inside the vehicle's ranges) at one payload (kg), with the n_modes
    lowest modes of the first grid point (default: all it has) followed across the grid by
    their shapes (MAC, optimal assignment between neighbouring points), not by sorting."""
    axes: tuple[np.ndarray, ...] = (_axis("thetas", thetas, "rad"), _axis("alphas", alphas, "rad"))
    axes += (_axis("lengths", lengths, "m"),)
    shape = tuple(len(a) for a in axes)
    models = np.empty(shape, dtype=object)
    order = _snake(shape)
    for k, idx in enumerate(order):
        pose = (axes[0][idx[0]], axes[1][idx[1]], axes[2][idx[2]], float(payload))
        models[idx] = linearize(vehicle, pose, p=p, with_mode=with_mode)
        if progress is not None:
            progress(k + 1, len(order))
    n_track = min(len(m.modes) for m in models.flat)
    if n_modes is not None:
        n_track = min(n_track, int(n_modes))
    freq = np.full((*shape, n_track), np.nan)
    zeta = np.full((*shape, n_track), np.nan)
    mac = np.ones((*shape, n_track))
    notes: list[str] = []
    prev_idx = order[0]
    track = list(range(n_track))  # tracked mode k -> index in the point's mode list
    ref = models[prev_idx].modes
    for k in range(n_track):
        freq[prev_idx + (k,)] = ref[k].freq_hz
        zeta[prev_idx + (k,)] = ref[k].damping_ratio
    weak = 0
    for idx in order[1:]:
        before = models[prev_idx].modes
        here = models[idx].modes
        cost = np.array([[-mode_mac(before[t].vector, m.vector) for m in here] for t in track])
        rows, cols = linear_sum_assignment(cost)
        new_track = list(track)
        for r, c in zip(rows, cols, strict=True):
            new_track[r] = int(c)
            mac[idx + (r,)] = -cost[r, c]
            if -cost[r, c] < MAC_WARN:
                weak += 1
        track = new_track
        for t_k, m_i in enumerate(track):
            freq[idx + (t_k,)] = here[m_i].freq_hz
            zeta[idx + (t_k,)] = here[m_i].damping_ratio
        if list(models[idx].contact) != list(models[prev_idx].contact):
            notes.append(_branch_note(axes, prev_idx, idx, models))
        prev_idx = idx
    if weak:
        notes.append(
            f"{weak} mode steps between neighbouring grid points with a shape correlation "
            f"(MAC) below {MAC_WARN}: refine the grid there (see mac)"
        )
    return ScheduleGrid(
        thetas=axes[0],
        alphas=axes[1],
        lengths=axes[2],
        payload=float(payload),
        models=models,
        freq_hz=freq,
        damping_ratio=zeta,
        mac=mac,
        notes=notes,
    )


def _branch_note(
    axes: Sequence[np.ndarray], a: tuple[int, ...], b: tuple[int, ...], models: np.ndarray
) -> str:
    def at(idx: tuple[int, ...]) -> str:
        return (
            f"theta {math.degrees(axes[0][idx[0]]):.1f} deg, alpha "
            f"{math.degrees(axes[1][idx[1]]):.1f} deg, L {axes[2][idx[2]]:.2f} m"
        )

    return (
        f"contact branch changes between ({at(a)}: {_flags(models[a].contact)}) and "
        f"({at(b)}: {_flags(models[b].contact)}): the linear models hold on each side only"
    )
