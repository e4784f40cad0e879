"""The figure helpers every plot of the package uses: an Agg figure without pyplot, fixed text
positions, the residual band in noise units, fast PNG writing, polar closure and tick choice."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import Locator
from matplotlib.transforms import offset_copy

from ..io.io_safe import save_figure

__all__ = [
    "BAND_LABEL",
    "RESIDUAL_LABEL",
    "closes_circle",
    "fix_text_positions",
    "new_figure",
    "residual_band",
    "save_png",
    "x_locator",
]

BAND_LABEL = "+-2 sigma (95 % of noise)"
#: y label of a residual panel: the residual divided by the channel's sensor noise level.
RESIDUAL_LABEL = "(meas - model) / sigma"


def new_figure(figsize: tuple[float, float]) -> Figure:
    """A Figure on its own Agg canvas (pyplot's global state is never touched)."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def fix_text_positions(ax: Axes, ylabel_pt: float = 32.0, xlabel_pt: float = 17.0) -> None:
    """Pin the title and the axis labels at fixed offsets from the axes (in points).

    Why: otherwise every draw measures the bounding boxes of all tick labels of the axes (and
    of its shared siblings) to place them, which was about half the drawing time of the
    many-panel figures. ylabel_pt: the y label's right edge left of the axes (room for the tick
    labels), xlabel_pt: the x label's top below the axes."""
    fig = ax.figure
    assert isinstance(fig, Figure)
    ax.set_title(ax.get_title(), y=1.0)  # an explicit y: no search for room above the ticks
    ax.yaxis.set_label_coords(
        0.0, 0.5, transform=offset_copy(ax.transAxes, fig, x=-ylabel_pt, y=0, units="points")
    )
    ax.xaxis.set_label_coords(
        0.5, 0.0, transform=offset_copy(ax.transAxes, fig, x=0, y=-xlabel_pt, units="points")
    )


def residual_band(ax: Axes) -> None:
    """The +-2 sigma band (legend text BAND_LABEL), the zero line and the y label of a residual
    panel in noise units; a few integer ticks."""
    from matplotlib.ticker import MaxNLocator

    ax.axhspan(-2.0, 2.0, color="0.82", lw=0, zorder=0, label=BAND_LABEL)
    ax.axhline(0.0, color="0.35", lw=0.6, zorder=1)
    ax.yaxis.set_major_locator(MaxNLocator(3, integer=True, steps=[1, 2, 4, 5, 10]))
    ax.set_ylabel(RESIDUAL_LABEL, fontsize="x-small")


def save_png(fig: Figure, path: Path, dpi: int = 100) -> Path:
    """Write the figure as PNG; fast zlib level (the figures are flat colour: the files grow by
    about a fifth, the encoding takes a third of the time)."""
    return save_figure(fig, path, dpi=dpi, pil_kwargs={"compress_level": 2})


def closes_circle(theta_deg: Sequence[float] | np.ndarray, period: float = 360.0) -> bool:
    """Whether angles (deg) sample the whole circle, so that a polar curve through them should
    join its last point to its first: three or more angles and a wrap-around gap from the last
    back to the first no wider than the widest step between them (within rounding; 0:360:30
    ends at 330, whose gap to 360 is exactly one step)."""
    th = np.sort(np.mod(np.asarray(theta_deg, dtype=np.float64), period))
    if len(th) < 3:
        return False
    steps = np.diff(th)
    wrap = period - (th[-1] - th[0])
    return bool(wrap <= steps.max() * (1.0 + 1e-9) + 1e-9 * period)


def x_locator(x_label: str) -> Locator:
    """Ticks every 90 deg on a swing-angle axis (fewer, rounder ticks; each tick is costly to
    draw), else at most 6 nice ones."""
    from matplotlib.ticker import MaxNLocator, MultipleLocator

    return MultipleLocator(90.0) if "deg" in x_label else MaxNLocator(6)
