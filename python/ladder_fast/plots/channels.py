"""The channel figures shared by the commands: measured vs simulated channels with a residual
panel in units of the sensor noise (Agg objects only, no global backend change)."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..io.recording import Recording
from ..names import INCL_CHANNELS, OUTRIGGER_CHANNELS, SENSOR_CHANNELS, TYRE_CHANNELS
from .figure import (
    fix_text_positions,
    new_figure,
    residual_band,
    save_png,
    x_locator,
)

__all__ = ["CHANNEL_GROUPS", "channel_figures", "plot_channels", "recording_x_axis"]

#: (file suffix, title, channels, scale to display units, unit label)
CHANNEL_GROUPS = (
    ("outrigger_forces", "Outrigger forces", OUTRIGGER_CHANNELS, 1e-3, "kN"),
    ("tyre_forces", "Tyre forces", TYRE_CHANNELS, 1e-3, "kN"),
    ("phi", "Twist angles phi", INCL_CHANNELS[:4], 1e3, "mrad"),
    ("psi", "Bending angles psi", INCL_CHANNELS[4:], 1e3, "mrad"),
)


def _rms(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(r**2))) if len(r) else float("nan")


def _autoscale(ax: Axes, y: np.ndarray) -> None:
    """Limits from finite data with a 5 % margin (relim over every artist is slower)."""
    good = np.isfinite(y)
    if not good.any():
        return
    lo, hi = float(y[good].min()), float(y[good].max())
    pad = 0.05 * (hi - lo) if hi > lo else max(abs(hi) * 0.05, 1e-9)
    ax.set_ylim(lo - pad, hi + pad)


class _Grid:
    """Grid lines at the major ticks as two line collections (one draw each).

    Why: Axes.grid draws one line per tick, which took a third of the drawing time of the
    eight-panel figures. Call update() after the limits change."""

    def __init__(self, ax: Axes):
        from matplotlib.collections import LineCollection

        self.ax = ax
        self.v = LineCollection([], colors="0.85", linewidths=0.6, zorder=0.5)
        self.h = LineCollection([], colors="0.85", linewidths=0.6, zorder=0.5)
        self.v.set_transform(ax.get_xaxis_transform())  # x in data, y in axes units
        self.h.set_transform(ax.get_yaxis_transform())
        ax.add_collection(self.v, autolim=False)
        ax.add_collection(self.h, autolim=False)

    def update(self) -> None:
        x0, x1 = sorted(self.ax.get_xlim())
        y0, y1 = sorted(self.ax.get_ylim())
        xs = [x for x in self.ax.xaxis.get_majorticklocs() if x0 <= x <= x1]
        ys = [y for y in self.ax.yaxis.get_majorticklocs() if y0 <= y <= y1]
        self.v.set_segments([[(x, 0.0), (x, 1.0)] for x in xs])
        self.h.set_segments([[(0.0, y), (1.0, y)] for y in ys])


def _break_jumps(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """NaN between neighbours more than half the x range apart, so that a line does not cross
    the panel where an angle wraps from 360 to 0 deg."""
    if len(x) < 3:
        return x, y
    jumps = np.flatnonzero(np.abs(np.diff(x)) > 0.5 * (np.nanmax(x) - np.nanmin(x)))
    if not len(jumps):
        return x, y
    return np.insert(x, jumps + 1, np.nan), np.insert(y, jumps + 1, np.nan)


@dataclass
class _Cell:
    """The artists of one channel's panel, updated in place for each channel group."""

    ax: Axes
    line: Line2D  # the model
    dots: Line2D | None = None  # the readings
    rax: Axes | None = None  # the residual panel
    res: Line2D | None = None  # the residual dots
    overlays: list[Line2D] = field(default_factory=list)
    grids: list[_Grid] = field(default_factory=list)


#: Line styles of the overlays (e.g. the identification's periodic approximations).
_OVERLAY_COLOURS = ("C1", "C2", "C4", "C5")


def _layout(
    fig: Figure, x_label: str, with_meas: bool, with_res: bool, single: bool, overlays: list[str]
) -> list[_Cell]:
    """The 2 x 2 channel panels (each with its residual panel below when with_res)."""
    from matplotlib.ticker import MaxNLocator

    cells: list[_Cell] = []
    first: Axes | None = None
    grid = fig.add_gridspec(2, 2)
    for k in range(4):
        spec = grid[k // 2, k % 2]
        if with_res:
            inner = spec.subgridspec(2, 1, height_ratios=(2.6, 1.0), hspace=0.07)
            ax = fig.add_subplot(inner[0], sharex=first)
            rax: Axes | None = fig.add_subplot(inner[1], sharex=ax)
        else:
            ax, rax = fig.add_subplot(spec, sharex=first), None
        first = first or ax
        ax.yaxis.set_major_locator(MaxNLocator(4))
        dots = None
        if with_meas:  # under the model line: the residual panel shows the samples' deviations
            (dots,) = ax.plot([], [], ".", ms=2.5, color="0.6", label="measured")
        style = "o" if single else "-"
        (line,) = ax.plot([], [], style, lw=1.4, color="C0", label="model (simulated)")
        cell = _Cell(ax, line, dots, grids=[_Grid(ax)])
        for label, colour in zip(overlays, _OVERLAY_COLOURS, strict=False):
            # dashed: the model line stays visible where they coincide
            cell.overlays.append(ax.plot([], [], "--", lw=0.9, color=colour, label=label)[0])
        if rax is not None:
            ax.tick_params(labelbottom=False)
            (cell.res,) = rax.plot([], [], ".", ms=1.5, color="C3")
            residual_band(rax)
            rax.tick_params(labelsize="small")
            cell.grids.append(_Grid(rax))
            cell.rax = rax
            fix_text_positions(rax)
        bottom = rax or ax
        if k < 2:  # the bottom row carries the x tick labels
            bottom.tick_params(labelbottom=False)
        else:
            bottom.set_xlabel(x_label)
        fix_text_positions(ax)
        cells.append(cell)
    return cells


def channel_figures(
    x: np.ndarray,
    x_label: str,
    simulated: np.ndarray,
    measured: np.ndarray | None = None,
    *,
    sigma: np.ndarray | None = None,
    overlays: Sequence[tuple[str, np.ndarray, np.ndarray]] = (),
    title: str = "",
) -> Iterator[tuple[str, Figure]]:
    """One figure per channel group (outrigger forces, tyre forces, phi, psi): yields (suffix,
    Figure). It is one Figure redrawn for each group (axes and ticks are built once, and they
    are most of the drawing time): save or inspect it before taking the next.

    x (n,) is the abscissa (time, swing angle, ...); simulated (n, 16) the model as the sensors
    see it (plate weight included); measured (n, 16) the recording (NaN = no sample), drawn as
    dots at the cells holding a value. With measured and sigma (16,) (each channel's sensor
    noise level, N or rad) every channel gets a residual panel below it: (measured - simulated)
    / sigma with the +-2 sigma band, its rms and sigma written in the panel. overlays: further
    curves (label, x (m,), y (m, 16) in the units of simulated), drawn thin over the model.
    """
    x = np.asarray(x, dtype=np.float64)
    simulated = np.asarray(simulated, dtype=np.float64)
    meas = None if measured is None else np.asarray(measured, dtype=np.float64)
    sig = None if meas is None or sigma is None else np.asarray(sigma, dtype=np.float64)
    fig = new_figure((10, 8.2) if sig is not None else (10, 6.5))
    # A fixed layout: constrained layout costs several extra draws per figure.
    fig.subplots_adjust(left=0.085, right=0.98, bottom=0.07, top=0.87, hspace=0.3, wspace=0.24)
    cells = _layout(
        fig, x_label, meas is not None, sig is not None, len(x) == 1, [o[0] for o in overlays]
    )
    cells[0].ax.xaxis.set_major_locator(x_locator(x_label))
    if len(x):
        lo, hi = float(np.nanmin(x)), float(np.nanmax(x))
        pad = 0.02 * (hi - lo) if hi > lo else 0.5
        cells[0].ax.set_xlim(lo - pad, hi + pad)
    handles, labels = cells[0].ax.get_legend_handles_labels()
    if cells[0].rax is not None and cells[0].res is not None:
        h, lab = cells[0].rax.get_legend_handles_labels()
        handles += [cells[0].res, *h]
        labels += ["residual (measured - model) / sigma", *lab]
    ncol = 4 if len(labels) <= 4 else 3
    rows = -(-len(labels) // ncol)
    fig.subplots_adjust(top=0.87 - 0.03 * (rows - 1))  # room for the legend's rows
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.945), ncol=ncol,
               fontsize="small", frameon=False, markerscale=2)  # fmt: skip
    suptitle = fig.suptitle("", y=0.985)
    for suffix, group_title, channels, scale, unit in CHANNEL_GROUPS:
        for cell, channel in zip(cells, channels, strict=True):
            i = SENSOR_CHANNELS.index(channel)
            ys = simulated[:, i] * scale
            cell.line.set_data(*_break_jumps(x, ys))
            title_text = channel
            cell.ax.set_ylabel(unit)
            for line, (_, ox, oy) in zip(cell.overlays, overlays, strict=True):
                line.set_data(*_break_jumps(np.asarray(ox), np.asarray(oy)[:, i] * scale))
            if cell.dots is not None and meas is not None:
                col = meas[:, i]
                have = ~np.isnan(col)
                cell.dots.set_data(x[have], col[have] * scale)
                ys = np.r_[ys, col[have] * scale]
                if cell.rax is not None and cell.res is not None and sig is not None:
                    ok = bool(sig[i] > 0 and np.isfinite(sig[i]) and have.any())
                    r = (col[have] - simulated[have, i]) / sig[i] if ok else np.zeros(0)
                    cell.res.set_data(x[have] if ok else [], r)
                    _autoscale(cell.rax, np.r_[r, -4.0, 4.0])  # the band always shows
                    # in the title: a note inside the panel would hide residuals
                    shown, u = (sig[i] * 1e6, "urad") if unit == "mrad" else (sig[i], "N")
                    title_text += (
                        f": residual rms {_rms(r):.2f} sigma (sigma = {shown:.3g} {u})"
                        if ok
                        else (": no readings" if not have.any() else ": no noise level")
                    )
            cell.ax.set_title(title_text, y=1.0, fontsize="medium" if sig is None else "small")
            _autoscale(cell.ax, ys)
            for g in cell.grids:
                g.update()
        suptitle.set_text(f"{title}: {group_title}" if title else group_title)
        yield suffix, fig


def plot_channels(
    outdir: str | Path,
    name: str,
    x: np.ndarray,
    x_label: str,
    simulated: np.ndarray,
    measured: np.ndarray | None = None,
    *,
    sigma: np.ndarray | None = None,
    overlays: Sequence[tuple[str, np.ndarray, np.ndarray]] = (),
    title: str = "",
) -> list[Path]:
    """Write the figures of `channel_figures` into outdir as NAME_GROUP.png; returns the paths."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    figs = channel_figures(
        x, x_label, simulated, measured, sigma=sigma, overlays=overlays, title=title or name
    )
    return [save_png(fig, outdir / f"{name}_{suffix}.png", dpi=100) for suffix, fig in figs]


def recording_x_axis(rec: Recording) -> tuple[np.ndarray, str]:
    """What a recording is best plotted against: swing angle, ladder length or time."""
    if rec.test == "sweep":
        return np.degrees(rec.theta), "swing angle theta (deg)"
    if rec.test == "liftoff":
        return rec.L, "ladder length L (m)"
    return rec.t, "t (s)"
