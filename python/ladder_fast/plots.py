"""PNG figures of measured vs simulated channels (matplotlib Agg, no global backend change)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .io_safe import save_figure
from .recording import INCL_CHANNELS, OUTRIGGER_CHANNELS, SENSOR_CHANNELS, TYRE_CHANNELS

__all__ = ["CHANNEL_GROUPS", "plot_channels"]

#: (file suffix, title, channels, scale to display units, unit label)
CHANNEL_GROUPS = (
    ("outrigger_forces", "Outrigger forces", OUTRIGGER_CHANNELS, 1e-3, "kN"),
    ("tyre_forces", "Tyre forces", TYRE_CHANNELS, 1e-3, "kN"),
    ("phi", "Twist angles phi", INCL_CHANNELS[:4], 1e3, "mrad"),
    ("psi", "Bending angles psi", INCL_CHANNELS[4:], 1e3, "mrad"),
)


def plot_channels(
    outdir: str | Path,
    name: str,
    x: np.ndarray,
    x_label: str,
    simulated: np.ndarray,
    measured: np.ndarray | None = None,
    *,
    title: str = "",
) -> list[Path]:
    """Write one PNG per channel group (outrigger forces, tyre forces, phi, psi) into outdir.

    x (n,) is the abscissa (time, swing angle, ...); simulated (n, 16) the model as the sensors
    see it (plate weight included); measured (n, 16) the recording (NaN = no sample), drawn as
    dots at the cells holding a value. Returns the paths written, named NAME_GROUP.png.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    x = np.asarray(x, dtype=np.float64)
    simulated = np.asarray(simulated, dtype=np.float64)
    written = []
    for suffix, group_title, channels, scale, unit in CHANNEL_GROUPS:
        fig = Figure(figsize=(10, 6.5))
        # A fixed layout: constrained layout costs several extra draws per figure.
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.09, top=0.9, hspace=0.3, wspace=0.22)
        FigureCanvasAgg(fig)
        axes = fig.subplots(2, 2, sharex=True).ravel()
        for ax, channel in zip(axes, channels, strict=True):
            i = SENSOR_CHANNELS.index(channel)
            style = "o" if len(x) == 1 else "-"
            ax.plot(x, simulated[:, i] * scale, style, lw=1.2, color="C0", label="simulated")
            if measured is not None:  # on top of the line, so the samples stay visible
                col = measured[:, i]
                have = ~np.isnan(col)
                ax.plot(x[have], col[have] * scale, ".", ms=2.5, color="C3", label="measured")
            ax.set_title(channel)
            ax.set_ylabel(unit)
            ax.grid(True, lw=0.3)
        for ax in axes[2:]:
            ax.set_xlabel(x_label)
        axes[0].legend(loc="best", fontsize="small")
        fig.suptitle(f"{title or name}: {group_title}")
        path = outdir / f"{name}_{suffix}.png"
        save_figure(fig, path, dpi=110)
        written.append(path)
    return written
