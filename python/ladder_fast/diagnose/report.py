"""The diagnosis as terminal text, as plain JSON (INTERFACE.md) and as figures (measured vs
nominal vs extended model; residual before and after)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .data import CHANNELS, N_CH

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .data import RecordingData
    from .engine import Diagnosis, Finding

__all__ = ["diagnosis_figures", "plain", "plot_diagnosis", "shape_figures", "text_report"]


def plain(obj: Any) -> Any:
    """JSON-ready values: numpy to Python, tuples to lists, non-finite floats to None."""
    if isinstance(obj, dict):
        return {str(k): plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return plain(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def _fmt(v: object) -> str:
    if isinstance(v, float | np.floating):
        v = float(v)
        if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e5):
            return f"{v:.4g}"
        return f"{v:.4g}"
    return str(v)


def _unit(channel: str) -> str:
    if channel.startswith("F"):
        return "N"
    if channel == "ladder_strain":
        return "um/m"
    return "rad"


def _loc(location: object) -> str:
    if location is None:
        return "(whole vehicle)"
    if isinstance(location, list):
        return "[" + ", ".join(location) + "]"
    return str(location)


def _shape_text(f: Finding) -> str:
    """One line on the shape of an `unexplained` finding."""
    sh = f.evidence.get("shape", {})
    terms = "; ".join(
        f"{b['term']} {_fmt(b['coef'])} {b.get('unit', '')} (95 % [{_fmt(b['ci95'][0])}, "
        f"{_fmt(b['ci95'][1])}])"
        for b in sh.get("basis", [])
        if b["term"] != "const"
    )
    r2 = sh.get("r2")
    return (
        f"{sh.get('quantity', 'the residual')} against {sh.get('variable', '?')} looks like "
        f"{sh.get('reading', 'no simple shape')}"
        + (f" (r2 {r2:.2f})" if r2 is not None else "")
        + (f": {terms}" if terms else "")
    )


def text_report(d: Diagnosis) -> str:
    """The human summary: verdict, the located mismatch, findings with intervals, the fit per
    channel before and after, and the notes."""
    lines = [f"diagnose: {', '.join(d.recordings)} on vehicle {d.vehicle}"]
    lines.append(
        f"stiffness: {d.p_source}; refitted with the effects: {', '.join(d.free_params) or 'none'}"
    )
    verdict_text = {
        "clean": "clean: no missing physics found (the nominal model fits to the sensor noise)",
        "explained": "explained: the accepted effects explain the residual (left: sensor noise)",
        "unexplained": "unexplained: structured residual that no candidate explains",
    }[d.verdict]
    lines.append(f"verdict: {verdict_text}")
    m = d.mismatch
    if m.channels:
        lines.append(f"mismatch: shape {m.shape}; channels {', '.join(m.channels)}")
        if m.where.get("text"):
            lines.append(f"  where: {m.where['text']}")
        if "turn_direction" in m.where:
            lines.append(f"  turn direction: {m.where['turn_direction']}")
        if "frequency_hz" in m.where:
            f = np.median(list(m.where["frequency_hz"].values()))
            lines.append(f"  frequency band: residual peak near {f:.3g} Hz")
    else:
        lines.append("mismatch: none (every channel's residual is consistent with its noise)")
    if d.findings:
        lines.append("findings (best first; BIC = chi^2 + k ln n, lower is better):")
    for f in d.findings:
        ps = "; ".join(
            f"{k} = {_fmt(v)} (95 % [{_fmt(f.ci95[k][0])}, {_fmt(f.ci95[k][1])}])"
            for k, v in f.params.items()
        )
        if f.effect == "unexplained":
            lines.append(f"  unexplained at {_loc(f.location)}: {_shape_text(f)}")
            continue
        gain = f"BIC lower by {f.delta_ic:.1f}" if math.isfinite(f.delta_ic) else "logger fault"
        lines.append(f"  {f.effect} at {_loc(f.location)}: {ps}; {gain}")
        ru = f.evidence.get("runner_up")
        if ru:
            lines.append(
                f"    runner-up: {ru['effect']} at {_loc(ru['location'])} (BIC lower by "
                f"{ru['delta_bic']:.1f})"
            )
    lines.append(
        f"fit: chi^2 {d.before.cost:.1f} -> {d.after.cost:.1f} over {d.extra.get('n_cells', 0)} "
        f"readings (chi^2/dof {d.before.chi2_reduced:.3f} -> {d.after.chi2_reduced:.3f}); "
        f"BIC {d.before.bic:.1f} -> {d.after.bic:.1f}"
    )
    noise = d.extra.get("noise", {})
    lines.append(
        f"  {'channel':<14} {'rms before':>12} {'rms after':>12} {'noise':>10} "
        f"{'estimated':>10} {'rho':>5}"
    )
    nan = float("nan")
    for c in CHANNELS:
        b, a = d.before.rms.get(c), d.after.rms.get(c)
        if b is None:
            continue
        u = _unit(c)
        n = noise.get(c, {})
        est = n.get("estimated_sigma")
        rho = n.get("rho")
        lines.append(
            f"  {c:<14} {b:>12.4g} {a:>12.4g} {n.get('declared_sigma', nan):>10.3g} "
            f"{est if est is not None else nan:>10.3g} "
            f"{rho if rho is not None else nan:>5.2f} {u}"
        )
    for row in d.extra.get("liftoff", []):
        lines.append(
            f"lift-off {row['recording']}: outrigger {row['outrigger']} lifts; M_crit measured "
            f"{row['M_crit_meas'] / 1e3:.1f} kN m, nominal model {row['M_crit_before'] / 1e3:.1f} "
            f"kN m (error {100 * row['err_rel_before']:+.2f} %), extended model "
            f"{row['M_crit_after'] / 1e3:.1f} kN m (error {100 * row['err_rel_after']:+.2f} %)"
        )
    for n in d.notes:
        lines.append(f"note: {n}")
    lines.append(
        f"time: {d.timings.get('total', float('nan')):.1f} s ({d.extra.get('plant_calls', 0)} "
        "simulator calls)"
    )
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Figures


def _x(data: RecordingData) -> tuple[np.ndarray, str]:
    if data.test == "sweep":
        return np.degrees(data.poses[:, 0]), "theta (deg)"
    if data.test == "liftoff":
        return data.poses[:, 2], "L (m)"
    return data.t, "t (s)"


def _display(channel: str) -> tuple[float, str]:
    if channel.startswith("F"):
        return 1e-3, "kN"
    if channel == "ladder_strain":
        return 1.0, "um/m"
    return 1e3, "mrad"


def _sigma_text(channel: str, sigma: float) -> str:
    """A channel's noise level in readable units: N for forces, urad for angles."""
    if channel.startswith("F"):
        return f"{sigma:.3g} N"
    if channel == "ladder_strain":
        return f"{sigma:.3g} um/m"
    return f"{sigma * 1e6:.3g} urad"


def diagnosis_figures(d: Diagnosis) -> Iterator[tuple[str, Figure]]:
    """Per recording: (NAME_diagnose_fit, readings with the nominal and the extended model per
    channel) and (NAME_diagnose_residual, the residual before and after in units of each
    channel's sensor noise sigma, with the +-2 sigma band). Yields (file stem, Figure)."""
    from matplotlib.ticker import FuncFormatter, SymmetricalLogLocator

    from ..plots.figure import RESIDUAL_LABEL, new_figure, residual_band

    labels = ", ".join(f"{f.effect}@{_loc(f.location)}" for f in d.findings) or "none"
    for data, vb, va in zip(d.datas, d.views_before, d.views_after, strict=True):
        x, xlabel = _x(data)
        chans = [i for i in range(N_CH) if data.mask[:, i].any()]
        ncol = 4
        nrow = int(math.ceil(len(chans) / ncol))
        # 1. measured vs nominal vs extended
        fig = new_figure((16, 3.0 * nrow + 0.6))
        fig.subplots_adjust(
            left=0.05, right=0.99, bottom=0.06, top=1 - 1.0 / (3.0 * nrow + 0.6),
            hspace=0.45, wspace=0.25,
        )  # fmt: skip
        axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
        order = np.argsort(x, kind="stable") if data.test != "sweep" else np.arange(len(x))
        for ax, i in zip(axes, chans, strict=False):
            c = CHANNELS[i]
            s, unit = _display(c)
            have = data.mask[:, i]
            ax.plot(x[have], data.meas[have, i] * s, ".", ms=1.5, color="0.55", label="measured")
            ax.plot(x[order], vb[order, i] * s, "-", lw=0.9, color="C3", label="nominal model")
            ax.plot(x[order], va[order, i] * s, "-", lw=0.9, color="C0", label="extended model")
            ax.set_title(c, fontsize="small")
            ax.set_ylabel(unit, fontsize="small")
            ax.tick_params(labelsize="x-small")
            ax.grid(True, lw=0.3)
        for ax in axes[len(chans) :]:
            ax.set_visible(False)
        for ax in axes[max(0, len(chans) - ncol) : len(chans)]:
            ax.set_xlabel(xlabel, fontsize="small")
        handles, texts = axes[0].get_legend_handles_labels()
        fig.legend(handles, texts, loc="upper right", ncol=3, fontsize="small", frameon=False,
                   markerscale=3)  # fmt: skip
        fig.suptitle(
            f"{data.name}: measured vs nominal vs extended model ({labels}); verdict {d.verdict}",
            x=0.02, ha="left",
        )  # fmt: skip
        yield f"{data.name}_diagnose_fit", fig
        # 2. residual before / after in noise units
        fig = new_figure((16, 3.0 * nrow + 0.6))
        fig.subplots_adjust(
            left=0.05, right=0.99, bottom=0.06, top=1 - 1.0 / (3.0 * nrow + 0.6),
            hspace=0.45, wspace=0.25,
        )  # fmt: skip
        axes = np.atleast_1d(fig.subplots(nrow, ncol)).ravel()
        for ax, i in zip(axes, chans, strict=False):
            c = CHANNELS[i]
            have = data.mask[:, i]
            rb = (data.meas[have, i] - vb[have, i]) / data.sigma[i]
            ra = (data.meas[have, i] - va[have, i]) / data.sigma[i]
            ax.plot(x[have], rb, ".", ms=1.2, color="C3", alpha=0.6, label="before (nominal)")
            ax.plot(x[have], ra, ".", ms=1.2, color="C0", alpha=0.6, label="after (extended)")
            residual_band(ax)
            big = max(np.abs(rb).max(initial=0.0), np.abs(ra).max(initial=0.0))
            label = RESIDUAL_LABEL
            if big > 40.0:  # hundreds of sigma before, ~1 after: both readable on symlog
                ax.set_yscale("symlog", linthresh=10.0, linscale=2.0)
                ax.yaxis.set_major_locator(
                    SymmetricalLogLocator(linthresh=10.0, base=10.0, subs=[1.0, 3.0])
                )
                ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
                label += " (log beyond +-10)"
            ax.set_ylabel(label, fontsize="x-small")
            ax.set_title(
                f"{c}: rms {np.sqrt(np.mean(rb**2)):.2f} -> {np.sqrt(np.mean(ra**2)):.2f} sigma "
                f"(sigma = {_sigma_text(c, data.sigma[i])})",
                fontsize="small",
            )
            ax.tick_params(labelsize="x-small")
            ax.grid(True, lw=0.3)
        for ax in axes[len(chans) :]:
            ax.set_visible(False)
        for ax in axes[max(0, len(chans) - ncol) : len(chans)]:
            ax.set_xlabel(xlabel, fontsize="small")
        handles, texts = axes[0].get_legend_handles_labels()
        fig.legend(handles, texts, loc="upper right", ncol=3, fontsize="small", frameon=False,
                   markerscale=4)  # fmt: skip
        fig.suptitle(
            f"{data.name}: residual (measured - model) / sigma, sigma = the channel's sensor "
            "noise; before and after",
            x=0.02, ha="left",
        )  # fmt: skip
        yield f"{data.name}_diagnose_residual", fig


#: Display scale and unit of the shape figure's quantities.
_SHAPE_DISPLAY = {"rad": (1e3, "mrad"), "m": (1e3, "mm"), "N": (1e-3, "kN"), "N m": (1e-3, "kN m")}


def shape_figures(d: Diagnosis) -> Iterator[tuple[str, Figure]]:
    """Per finding `unexplained` (numbered from 1): the equivalent extra force or torque at its
    element against its variable (binned points with their standard deviation, by loading
    direction), the fitted shape with its 95 % band, titled with the element and the reading.
    Yields (NAME_diagnose_unexplained_K, Figure)."""
    from ..plots.figure import new_figure

    stem = d.recordings[0] if d.recordings else "diagnose"
    found = [f for f in d.findings if f.effect == "unexplained"]
    for k, f in enumerate(found, start=1):
        sh = f.evidence.get("shape", {})
        pts, cur = sh.get("points"), sh.get("curve")
        if not pts or not pts.get("x"):
            continue
        xs, xu = _SHAPE_DISPLAY.get(sh.get("x_unit", ""), (1.0, sh.get("x_unit", "")))
        fs, fu = _SHAPE_DISPLAY.get(sh.get("unit", ""), (1.0, sh.get("unit", "")))
        fig = new_figure((8, 5))
        ax = fig.add_subplot(1, 1, 1)
        names = {1: "loading", -1: "unloading", 0: ""}
        for dr, colour in ((1, "C0"), (-1, "C1"), (0, "C2")):
            sel = [i for i, v in enumerate(pts["direction"]) if v == dr]
            if sel:
                x = np.array(pts["x"])[sel] * xs
                y = np.array(pts["f"])[sel] * fs
                e = 1.96 * np.array(pts["sd"])[sel] * fs
                label = f"residual as {sh.get('quantity', 'extra')} {names[dr]}".strip()
                ax.errorbar(x, y, e, fmt=".", ms=4, lw=0.6, color=colour, alpha=0.8, label=label)
            sel = [i for i, v in enumerate(cur["direction"]) if v == dr]
            if sel:
                x = np.array(cur["x"])[sel] * xs
                order = np.argsort(x)
                lo = np.array(cur["lo"])[sel][order] * fs
                hi = np.array(cur["hi"])[sel][order] * fs
                fit = np.array(cur["f"])[sel][order] * fs
                label = f"fitted shape {names[dr]}".strip()
                ax.plot(x[order], fit, "-", color=colour, lw=1.2, label=label)
                ax.fill_between(x[order], lo, hi, color=colour, alpha=0.2, lw=0)
        terms = ", ".join(b["term"] for b in sh.get("basis", []) if b["term"] != "const")
        ax.set_xlabel(f"{sh.get('x_label', sh.get('variable', ''))} ({xu})")
        ax.set_ylabel(f"{sh.get('quantity', 'extra')} ({fu})")
        ax.grid(True, lw=0.3)
        ax.legend(fontsize="small", frameon=False)
        ax.set_title(
            f"unexplained at {sh.get('element', _loc(f.location))}: looks like "
            f"{sh.get('reading', '?')} (r2 {sh.get('r2', float('nan')):.2f}; "
            f"terms: {terms or 'none'})",
            fontsize="medium",
        )
        yield f"{stem}_diagnose_unexplained_{k}", fig


def plot_diagnosis(d: Diagnosis, outdir: str | Path) -> list[Path]:
    """Write the figures of `diagnosis_figures` and `shape_figures` into outdir as PNG (through
    io_safe.save_figure); returns the paths."""
    from ..plots.figure import save_png

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    out = [save_png(fig, outdir / f"{stem}.png", dpi=90) for stem, fig in diagnosis_figures(d)]
    out += [save_png(fig, outdir / f"{stem}.png", dpi=90) for stem, fig in shape_figures(d)]
    return out
