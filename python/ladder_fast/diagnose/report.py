"""The diagnosis as text (terminal), JSON (INTERFACE.md) and figures."""

from __future__ import annotations


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def text_report(d) -> str:
    lines = [f"diagnose: {', '.join(d.recordings)} on vehicle {d.vehicle}"]
    lines.append(f"stiffness: {d.p_source}; refitted: {', '.join(d.free_params) or 'none'}")
    lines.append(f"verdict: {d.verdict}")
    m = d.mismatch
    if m.channels:
        lines.append(f"mismatch: channels {', '.join(m.channels)}; shape {m.shape}")
        if m.where.get("text"):
            lines.append(f"  where: {m.where['text']}")
    else:
        lines.append("mismatch: none (the nominal fit is consistent with the sensor noise)")
    for f in d.findings:
        ps = ", ".join(
            f"{k} = {_fmt(v)} [{_fmt(f.ci95[k][0])}, {_fmt(f.ci95[k][1])}]" for k, v in f.params.items()
        )
        lines.append(f"finding: {f.effect} at {f.location}: {ps}; delta BIC {f.delta_ic:.1f}")
    lines.append(
        f"fit: cost {d.before.cost:.1f} -> {d.after.cost:.1f} (chi2/dof "
        f"{d.before.chi2_reduced:.3f} -> {d.after.chi2_reduced:.3f})"
    )
    for n in d.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)
