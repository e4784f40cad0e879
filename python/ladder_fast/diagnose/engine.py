"""The diagnosis: fit the nominal model, locate the mismatch, search the effect library, refit,
rank by BIC, accept what is significant, and say what is left."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import InputError
from ..io.recording import Recording, read_recording
from ..model import sim
from ..names import CORNERS, PARAM_NAMES
from .candidates import Candidate, Context, library
from .data import CHANNELS, RecordingData
from .logger_faults import is_logger, prefer_logger, removes_structure, screen_logger
from .model import Plant
from .refit import Component, ExtendedModel, FitResult, ScreenRow, Trial, bic, lm_fit, screen
from .residuals import (
    MIN_READINGS,
    ChannelNoise,
    Mismatch,
    NoiseTest,
    colored_chi2,
    estimate_noise,
    locate,
    noise_spectra,
    noise_test,
)

__all__ = ["DELTA_BIC_MIN", "Diagnosis", "Finding", "candidates_for", "diagnose"]

#: A candidate is accepted when it lowers BIC by more than this (Kass & Raftery: > 10 is "very
#: strong" evidence); calibrated on generated clean recordings (false alarms, see the bench).
DELTA_BIC_MIN = 10.0
#: Refit nonlinearly at most this many of the best screened candidate/location pairs per round.
TOP_K = 6
#: ... and of each effect at most this many locations.
PER_EFFECT = 2
#: Refit at most this many of the best screened logger faults per round (before the physics).
LOGGER_TOP_K = 3
#: ... and only those whose linearised chi^2 drop is at least this share of the best one's.
MIN_SHARE_OF_BEST = 0.02
#: ... and not those whose linearised BIC change is below -HOPELESS_MARGIN.
HOPELESS_MARGIN = 5.0
#: A parameter counts as identifiable from a recording when its relative standard deviation
#: (with the other identifiable ones free) is below this.
IDENTIFIABLE_SD = 0.05

ProgressCallback = Callable[[str, float], None]


def candidates_for(effects: Sequence[str], source: str = "effects") -> list[Candidate]:
    """The library's candidates of the named effects (catalogue names), for `diagnose`'s
    `candidates`; an unknown name is an InputError naming `source` and the known names."""
    lib = library()
    known = {c.effect for c in lib}
    unknown = [w for w in effects if w not in known]
    if unknown:
        raise InputError(
            f"{source}: unknown effect(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})"
        )
    return [c for c in lib if c.effect in effects]


@dataclass
class Finding:
    """An accepted effect: catalogue name, location, parameters (SI) with 95 % intervals, the
    drop in BIC it brings (delta_ic) and the evidence."""

    effect: str
    location: object
    params: dict[str, float]
    ci95: dict[str, list[float]]
    delta_ic: float
    evidence: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        return {
            "effect": self.effect,
            "location": self.location,
            "params": self.params,
            "ci95": self.ci95,
            "delta_ic": self.delta_ic,
            "evidence": self.evidence,
        }


@dataclass
class FitSummary:
    cost: float
    rms: dict[str, float | None]
    chi2_reduced: float
    bic: float
    n_params: int

    def to_json(self) -> dict[str, Any]:
        return {
            "cost": self.cost,
            "rms": self.rms,
            "chi2_reduced": self.chi2_reduced,
            "bic": self.bic,
            "n_params": self.n_params,
        }


@dataclass
class Diagnosis:
    """The result of `diagnose` (to_json() follows INTERFACE.md)."""

    verdict: str
    mismatch: Mismatch
    findings: list[Finding]
    before: FitSummary
    after: FitSummary
    p_before: dict[str, float]
    p_after: dict[str, float]
    vehicle: str
    recordings: list[str]
    notes: list[str] = field(default_factory=list)
    ranking: list[dict[str, Any]] = field(default_factory=list)
    noise_before: NoiseTest | None = None
    noise_after: NoiseTest | None = None
    timings: dict[str, float] = field(default_factory=dict)
    free_params: list[str] = field(default_factory=list)
    p_source: str = ""
    # for figures
    datas: list[RecordingData] = field(default_factory=list, repr=False)
    views_before: list[np.ndarray] = field(default_factory=list, repr=False)
    views_after: list[np.ndarray] = field(default_factory=list, repr=False)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        from .report import plain

        out: dict[str, Any] = plain(self._json())
        return out

    def _json(self) -> dict[str, Any]:
        return {
            "verdict": self.verdict,
            "mismatch": self.mismatch.to_json(),
            "findings": [f.to_json() for f in self.findings],
            "fit": {"before": self.before.to_json(), "after": self.after.to_json()},
            "p_before": self.p_before,
            "p_after": self.p_after,
            "recordings": self.recordings,
            "p_source": self.p_source,
            "free_params": self.free_params,
            "ranking": self.ranking,
            "residual_after": {
                "consistent_with_noise": bool(self.noise_after.consistent)
                if self.noise_after
                else None,
                "structured_channels": self.noise_after.structured if self.noise_after else {},
            },
            "notes": self.notes,
            "timings_s": self.timings,
            **self.extra,
        }

    def summary(self) -> str:
        from .report import text_report

        return text_report(self)


# ---------------------------------------------------------------------------------------------


def _as_recordings(
    recordings: Recording | str | os.PathLike[str] | Sequence[Recording | str | os.PathLike[str]],
) -> list[Recording]:
    if isinstance(recordings, Recording | str | os.PathLike):
        recordings = [recordings]
    out: list[Recording] = []
    for r in recordings:
        out.append(r if isinstance(r, Recording) else read_recording(r))
    if not out:
        raise InputError("diagnose needs at least one recording")
    return out


def _check_readings(datas: list[RecordingData]) -> None:
    """InputError for a recording with too few readings for the noise test, which needs at
    least MIN_READINGS readings of a channel (a verdict "clean" over no readings would be
    empty)."""
    for d in datas:
        counts = d.mask.sum(axis=0)
        best = int(counts.max()) if counts.size else 0
        if best < MIN_READINGS:
            where = d.rec.path if d.rec.path is not None else f"recording {d.name!r}"
            raise InputError(
                f"{where}: {d.n_cells} readings ({best} in its best channel): too few to test "
                f"the residual against the sensor noise, which needs at least {MIN_READINGS} "
                "readings of one channel"
            )


def _as_vehicle(
    vehicle: sim.Vehicle | str | os.PathLike[str] | None, recs: list[Recording]
) -> sim.Vehicle:
    if isinstance(vehicle, sim.Vehicle):
        return vehicle
    from ..io.vehicles import find_vehicle

    first = recs[0]
    path = find_vehicle(
        vehicle,
        name=first.vehicle,
        recording_path=first.path,
        source=f"{first.sidecar_path} key 'vehicle'" if first.path else "recording",
    )
    return sim.load_vehicle(path)


def _p_vector(vehicle: sim.Vehicle, params: Any) -> np.ndarray:
    """The stiffness to start from: `sim.p_vector` of `params` or of its "p" entry."""
    if isinstance(params, dict):
        params = params.get("p", params)
    return sim.p_vector(vehicle, params).copy()


def identifiable_subset(
    jac_lnp: np.ndarray, names: Sequence[str], max_sd: float = IDENTIFIABLE_SD
) -> list[str]:
    """The largest set of parameters (dropping the worst one at a time) whose relative standard
    deviations, all free together, are below max_sd."""
    keep = list(range(len(names)))
    while keep:
        j = jac_lnp[:, keep]
        fim = j.T @ j
        d = np.sqrt(np.maximum(np.diag(fim), 1e-300))
        try:
            cov = np.linalg.inv(fim / np.outer(d, d)) / np.outer(d, d)
            sd = np.sqrt(np.maximum(np.diag(cov), 0.0))
        except np.linalg.LinAlgError:
            sd = np.full(len(keep), np.inf)
        worst = int(np.argmax(sd))
        if sd[worst] <= max_sd:
            break
        keep.pop(worst)
    return [names[k] for k in keep]


def _rms(model: ExtendedModel, z: np.ndarray) -> dict[str, float | None]:
    views = model.views(z)
    sq = np.zeros(len(CHANNELS))
    cnt = np.zeros(len(CHANNELS))
    for v, d in zip(views, model.ctx.datas, strict=True):
        diff = np.where(d.mask, d.meas - v, 0.0)
        sq += (diff**2).sum(axis=0)
        cnt += d.mask.sum(axis=0)
    return {
        c: (float(math.sqrt(sq[i] / cnt[i])) if cnt[i] else None) for i, c in enumerate(CHANNELS)
    }


def _summary(model: ExtendedModel, fit: FitResult) -> FitSummary:
    n = model.n_cells
    return FitSummary(
        cost=fit.cost,
        rms=_rms(model, fit.z),
        chi2_reduced=fit.cost / max(n - model.nz, 1),
        bic=bic(fit.cost, model.nz, n),
        n_params=model.nz,
    )


def diagnose(
    recordings: Recording | str | os.PathLike[str] | Sequence[Recording | str | os.PathLike[str]],
    vehicle: sim.Vehicle | str | os.PathLike[str] | None = None,
    params: Any = None,
    *,
    candidates: Sequence[Candidate] | None = None,
    max_effects: int = 2,
    top_k: int = TOP_K,
    delta_bic_min: float = DELTA_BIC_MIN,
    seed: int | None = 0,
    workers: int | None = None,
    progress: ProgressCallback | None = None,
    identify_options: dict[str, Any] | None = None,
) -> Diagnosis:
    """Diagnose why the model and the recordings differ.

    recordings: Recording objects or paths (a sweep is identified first; lift-off and impulse
    recordings use `params` or the vehicle's nominal stiffness and refit what they determine).
    vehicle: sim.Vehicle, a path or name (default: the sidecar's vehicle). params: stiffness
    ({name: value}, {"p": {...}} as identify writes it, or 10 values; N m/rad for kL, kT*, kB*,
    N/m for kG, kWR, kWF). The effects are searched as common to all the recordings given.
    seed: the seed of the identification of a sweep (default 0: reproducible). A recording
    with fewer than residuals.MIN_READINGS readings in every channel raises InputError (the
    noise test cannot judge it). Findings report their parameters in the units of the
    catalogue (m, rad, N, N m, kg, s, Hz; see Finding).
    """
    started = time.perf_counter()
    timings: dict[str, float] = {}
    notes: list[str] = []

    def say(stage: str, frac: float) -> None:
        if progress is not None:
            progress(stage, frac)

    recs = _as_recordings(recordings)
    veh = _as_vehicle(vehicle, recs)
    datas = [RecordingData.build(r, veh.sensors) for r in recs]
    _check_readings(datas)
    ctx = Context.build(veh, datas)
    plants = [Plant(veh, d, workers) for d in datas]
    lib = list(candidates) if candidates is not None else library()

    # -- 1. the nominal model --------------------------------------------------------------
    say("nominal fit", 0.0)
    sweeps = [r for r in recs if r.test == "sweep"]
    p_start = _p_vector(veh, params)
    free: list[str]
    if params is not None:
        p_source = "given (--params)"
    elif sweeps:
        p_source = "identified on the sweep(s) (two-run + refine)"
    else:
        p_source = "the vehicle file's nominal values"
    identified = None
    if sweeps and params is None:
        from ..identify.identification import IdentificationError, identify

        # no final Gauss-Newton there: the nominal fit below is that same step on the samples
        opts: dict[str, Any] = {
            "on_bound": "warn",
            "seed": seed,
            "workers": workers,
            "refine": False,
        }
        opts.update(identify_options or {})
        try:
            identified = identify(sweeps, veh, **opts)
            p_start = identified.p_vector
        except (IdentificationError, RuntimeError) as exc:
            notes.append(f"identification failed ({exc}); starting from the nominal stiffness")
            p_source = "the vehicle file's nominal values (identification failed)"
    timings["identify"] = time.perf_counter() - started

    candidates_free = [n for n in PARAM_NAMES if n != "kG"]
    probe = ExtendedModel(ctx, plants, p_start, candidates_free)
    r0, j0 = probe.jacobian(probe.z0())
    j0 = j0[:, : probe.n_p]
    if sweeps:
        free = [n for n in candidates_free if n in identifiable_subset(j0, candidates_free, 0.2)]
    else:
        free = identifiable_subset(j0, candidates_free)
        notes.append(
            "no sweep among the recordings: stiffness from "
            + p_source
            + "; refitted on the recording(s) only what they determine: "
            + (", ".join(free) if free else "nothing")
        )
    base_model = ExtendedModel(ctx, plants, p_start, free)
    base_fit = lm_fit(base_model, base_model.z0())
    r_maps0 = base_model.residual_maps(base_fit.z)
    # a logger fault first: isolated spikes are set aside (and named) before anything is scored
    spikes = _remove_spikes(r_maps0, datas)
    if spikes:
        base_model = ExtendedModel(ctx, plants, p_start, free)
        base_fit = lm_fit(base_model, base_fit.z)
        r_maps0 = base_model.residual_maps(base_fit.z)
    timings["nominal_fit"] = time.perf_counter() - started
    views0 = base_model.views(base_fit.z)
    nt0 = noise_test(r_maps0, datas, base_model.nz)
    mismatch = locate(r_maps0, views0, datas, nt0)
    p_before_vec, _ = base_model.unpack(base_fit.z)

    # -- 2. search the library --------------------------------------------------------------
    pairs: list[Component] = []
    for cand in lib:
        if not cand.applicable(ctx):
            continue
        for loc in cand.locations(ctx):
            pairs.append(Component(cand, loc))
    current = Trial([], base_model, base_fit)
    ranking: list[dict[str, Any]] = []
    history: list[Trial] = [current]
    delta_first: dict[str, float] = {}
    rivals: dict[str, list[tuple[Component, np.ndarray]]] = {}
    nt_cur = nt0
    for round_ in range(max_effects):
        say(f"screening round {round_ + 1}", 0.2 + 0.3 * round_)
        t_s = time.perf_counter()
        active = {c.label for c in current.components}
        todo = [
            c
            for c in pairs
            if c.label not in active and _linearisable(c) and not is_logger(c.candidate)
        ]
        rows = screen(current.model, current.fit, todo)
        rows.sort(key=lambda r: -r.delta_chi2)
        timings[f"screen_{round_ + 1}"] = time.perf_counter() - t_s
        chosen = []
        per_effect: dict[str, int] = {}
        best_lin = rows[0].delta_chi2 if rows else 0.0
        for row in rows:
            eff = row.component.candidate.effect
            if per_effect.get(eff, 0) >= PER_EFFECT:
                continue
            if row.delta_chi2 <= 0 or row.delta_chi2 < MIN_SHARE_OF_BEST * best_lin:
                continue
            if row.delta_bic < -HOPELESS_MARGIN:
                # a small effect is close to linear: its refit will not gain much more
                ranking.append(_lin_row(round_, row, current))
                continue
            chosen.append(row)
            per_effect[eff] = per_effect.get(eff, 0) + 1
            if len(chosen) >= top_k:
                break
        # candidates with starts of their own (the modes: no linearisation at zero amplitude;
        # a slip: its time from a scan) are screened by a Gauss-Newton step from that start and
        # refitted in the order of their gain from their start, beside the linearised
        # rows, so that a refit which leaves only noise spares the weaker ones
        chosen = sorted(
            _extra_starts(current, ctx, pairs, active, plants, p_start, free, delta_bic_min)
            + chosen,
            key=lambda r: -r.delta_chi2,
        )
        # logger faults first: they act on the readings, not the plant (no re-simulation)
        t_l = time.perf_counter()
        logger_pairs = [c for c in pairs if c.label not in active and is_logger(c.candidate)]
        chosen = (
            screen_logger(current, ctx, plants, p_start, free, logger_pairs, delta_bic_min)[
                :LOGGER_TOP_K
            ]
            + chosen
        )
        timings[f"screen_logger_{round_ + 1}"] = time.perf_counter() - t_l
        t_r = time.perf_counter()
        trials: list[tuple[ScreenRow, Trial]] = []
        dof = current.model.n_cells
        floor = dof + 3.0 * math.sqrt(2.0 * dof)
        at_noise = False
        for row in chosen:
            if trials and math.isfinite(row.delta_chi2):
                best_cost = min(tr.fit.cost for _, tr in trials)
                achieved = current.fit.cost - best_cost
                if best_cost < floor and row.delta_chi2 < 0.5 * achieved:
                    # the best refit already fits to the noise; this one cannot come close
                    ranking.append(_lin_row(round_, row, current))
                    continue
            if at_noise and not math.isfinite(row.delta_chi2):
                # a start of its own (the modes) after a refit that leaves only noise
                continue
            comps = current.components + [row.component]
            model = ExtendedModel(ctx, plants, p_start, free, comps)
            thetas = [th for th in current.model.thetas(current.fit.z)] + [
                np.asarray(row.theta_lin, dtype=np.float64)
            ]
            p_cur, _ = current.model.unpack(current.fit.z)
            dl = current.model.delays(current.fit.z)
            z0 = model.z0(thetas, p_cur, dl)
            neutral = thetas[:-1] + [row.component.candidate.neutral(row.component.location)]
            if not np.all(np.isfinite(neutral[-1])):
                neutral[-1] = np.asarray(row.theta_lin, dtype=np.float64)
            try:
                fit = lm_fit(model, z0, z_fallback=model.z0(neutral, p_cur, dl))
            except (RuntimeError, ValueError) as exc:
                notes.append(f"refit of {row.component.label} failed: {exc}")
                continue
            trials.append((row, Trial(comps, model, fit)))
            if (
                fit.cost < floor
                and noise_test(model.residual_maps(fit.z), datas, model.nz).consistent
            ):
                at_noise = True
        timings[f"refit_{round_ + 1}"] = time.perf_counter() - t_r
        if not trials:
            break
        trials.sort(key=lambda rt: rt[1].bic)
        for row, tr in trials:
            ranking.append(
                {
                    "round": round_ + 1,
                    "effect": row.component.candidate.effect,
                    "location": row.component.candidate.location_json(row.component.location),
                    "delta_chi2_linear": row.delta_chi2,
                    "delta_bic": current.bic - tr.bic,
                    "params": row.component.candidate.to_params(
                        row.component.location, tr.model.thetas(tr.fit.z)[-1]
                    ),
                    "refitted": True,
                }
            )
        best_row, best = prefer_logger(trials, current.bic, datas, delta_bic_min, todo)
        gain = current.bic - best.bic
        if gain < delta_bic_min:
            break
        # ... and against the noise as the residual shows it (level, correlation, a sensor's
        # slow wander): coloured or louder noise alone is no effect
        wgain = _colored_gain(current, best, datas)
        if wgain < delta_bic_min:
            notes.append(
                f"{best_row.component.label} lowers BIC by {gain:.1f} against the declared "
                f"noise but only by {wgain:.1f} against the noise estimated from the residual "
                "(its level, correlation and slow wander): not accepted"
            )
            break
        if round_ > 0:
            # a second effect must also be material: a real part of what is left
            excess = current.fit.cost - (current.model.n_cells - current.model.nz)
            if excess > 0 and (current.fit.cost - best.fit.cost) < 0.1 * excess:
                notes.append(
                    f"{best_row.component.label} lowers BIC by {gain:.1f} but explains under "
                    "10 % of the excess chi^2: not accepted"
                )
                break
        delta_first[best_row.component.label] = gain
        # the close runners-up of this round: the later swap check tries them in its place
        rivals[best_row.component.label] = [
            (row.component, tr.model.thetas(tr.fit.z)[-1])
            for row, tr in trials
            if row.component.candidate.effect != best_row.component.candidate.effect
            and not is_logger(row.component.candidate)
            and current.bic - tr.bic >= (1.0 - RIVAL_SHARE) * gain
        ][:2]
        current = best
        history.append(current)
        nt_cur = noise_test(current.model.residual_maps(current.fit.z), datas, current.model.nz)
        if nt_cur.consistent:
            break

    # backward check: with two effects, is each still needed?
    if len(current.components) >= 2:
        current, dropped = _backward(current, ctx, plants, p_start, free, delta_bic_min)
        notes += dropped
        # ... and is each the best of its round now that the other is in the model?
        current = _swap_rivals(current, rivals, ctx, plants, p_start, free, notes)
        nt_cur = noise_test(current.model.residual_maps(current.fit.z), datas, current.model.nz)

    # a logger fault stays only when its own channels are left with noise
    current, nt_cur, dropped = _drop_unclean_logger(current, ctx, plants, p_start, free, nt_cur)
    notes += dropped

    if spikes:
        spikes, restored = _spikes_left(spikes, current)
        if restored:
            # readings set aside that the final model explains come back: refit on all of them
            base_model = ExtendedModel(ctx, plants, p_start, free)
            base_fit = lm_fit(base_model, base_fit.z)
            r_maps0 = base_model.residual_maps(base_fit.z)
            views0 = base_model.views(base_fit.z)
            nt0 = noise_test(r_maps0, datas, base_model.nz)
            model = ExtendedModel(ctx, plants, p_start, free, current.components)
            current = Trial(current.components, model, lm_fit(model, current.fit.z))
            nt_cur = noise_test(current.model.residual_maps(current.fit.z), datas, model.nz)
            mismatch = locate(r_maps0, views0, datas, nt0)

    current = _simplify(current, ctx, plants, p_start, free, notes)
    current = _canonical_tyres(current, ctx, plants, p_start, free, veh, notes)

    # -- 3. findings ----------------------------------------------------------------------
    say("findings", 0.9)
    findings = []
    chi2_red = current.fit.cost / max(current.model.n_cells - current.model.nz, 1)
    inflate = math.sqrt(max(1.0, chi2_red))
    sd = current.fit.sd * inflate
    k = current.model.k0
    for comp, th in zip(current.components, current.model.thetas(current.fit.z), strict=True):
        s = sd[k : k + comp.n]
        k += comp.n
        without = [c for c in current.components if c is not comp]
        delta = _delta_without(current, without, ctx, plants, p_start, free)
        findings.append(
            Finding(
                effect=comp.candidate.effect,
                location=comp.candidate.location_json(comp.location),
                params=comp.candidate.to_params(comp.location, th),
                ci95=comp.candidate.ci95(comp.location, th, s),
                delta_ic=delta,
                evidence={
                    **_evidence(comp, base_model, base_fit, current, ranking),
                    **comp.candidate.extra(comp.location, th),
                },
            )
        )
    findings.sort(key=lambda f: -f.delta_ic)
    for f in findings:
        alt = f.evidence.get("equivalent")
        if alt:
            where = f" at {alt['location']}" if alt["location"] is not None else ""
            here = f" at {f.location}" if f.location is not None else ""
            notes.append(
                f"{f.effect}{here} and {alt['effect']}{where} "
                f"({', '.join(f'{k} {v:.4g}' for k, v in alt['params'].items())}) fit about "
                f"equally well (BIC {alt['delta_bic_gap']:.1f} apart): this recording hardly "
                "tells them apart; a test that loads them differently would"
            )
    # the noise as the final residual shows it, beside the declared one
    r_final = current.model.residual_maps(current.fit.z)
    noise_est = estimate_noise(r_final, datas)
    left = [c for c in nt_cur.channel_list() if not _noise_like(c, noise_est, datas)]
    noisy = [c for c in nt_cur.channel_list() if c not in left]
    if noisy:
        notes.append(_noise_note(noisy, noise_est, datas))
    for key, items in spikes.items():
        findings.append(_spike_finding(key, items, datas))
        n = _channel_noise(key, noise_est, datas)
        if n is not None:
            n.spikes = [it[0] for it in items]
    if not current.components and not left and not nt0.consistent:
        # the nominal fit misses nothing: what the declared noise calls structure is noise
        mismatch = Mismatch(
            channels=[],
            shape="none",
            where={"text": "residual consistent with the noise estimated from it (see noise)"},
        )
    if findings:
        verdict = "explained" if not left else "unexplained"
        if left:
            notes.append(
                ("the accepted effects improve the fit but a" if current.components else "a")
                + " structured residual remains in "
                + ", ".join(left)
                + ": no candidate explains it"
            )
    else:
        verdict = "clean" if nt0.consistent or not left else "unexplained"
        if verdict == "unexplained":
            notes.append("structured residual that no candidate explains")
    if verdict == "unexplained":
        # what is left, located at an element and described by its shape (characterise.py)
        t_c = time.perf_counter()
        findings.append(_unexplained(current, left, notes))
        timings["characterise"] = time.perf_counter() - t_c
    p_after_vec, _ = current.model.unpack(current.fit.z)
    before = _summary(base_model, base_fit)
    after = _summary(current.model, current.fit)
    timings["total"] = time.perf_counter() - started
    diag = Diagnosis(
        verdict=verdict,
        mismatch=mismatch,
        findings=findings,
        before=before,
        after=after,
        p_before=dict(zip(PARAM_NAMES, p_before_vec.tolist(), strict=True)),
        p_after=dict(zip(PARAM_NAMES, p_after_vec.tolist(), strict=True)),
        vehicle=veh.name,
        recordings=[r.name for r in recs],
        notes=notes,
        ranking=ranking,
        noise_before=nt0,
        noise_after=nt_cur,
        timings=timings,
        free_params=free,
        p_source=p_source,
        datas=datas,
        views_before=views0,
        views_after=current.model.views(current.fit.z),
    )
    diag.extra["plant_calls"] = sum(pl.calls for pl in plants)
    diag.extra["n_cells"] = base_model.n_cells
    diag.extra["noise"] = {
        c: {"declared_sigma": float(datas[0].sigma[i]), **_noise_json(noise_est[0].get(c))}
        for i, c in enumerate(CHANNELS)
        if datas[0].mask[:, i].any()
    }
    if len(datas) > 1:
        diag.extra["noise_by_recording"] = {
            d.name: {c: n.to_json() for c, n in est.items()}
            for d, est in zip(datas, noise_est, strict=True)
        }
    diag.extra["information_criterion"] = (
        "BIC = chi^2 + k ln n (chi^2 of the readings in units of their sensor noise, k fitted "
        "parameters, n readings); delta_ic = BIC without the effect (refitted) minus BIC with it; "
        "for `unexplained`: the chi^2 its shape fit removes (the fit's parameters free) minus "
        "its k ln n"
    )
    diag.extra["sampling_delay_s"] = current.model.delays(current.fit.z)
    if any(d.test == "liftoff" for d in datas):
        from .liftoff_check import critical_moments

        diag.extra["liftoff"] = critical_moments(
            diag, base_model, base_fit.z, current.model, current.fit.z
        )
    return diag


def _unexplained(current: Trial, left: list[str], notes: list[str]) -> Finding:
    """The finding `unexplained`: where the residual left sits and what it looks like."""
    from .characterise import characterise

    try:
        got = characterise(current.model, current.fit, left)
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
        notes.append(f"the residual left could not be characterised: {exc}")
        got = {
            "location": left[0] if left else None,
            "delta_ic": math.nan,
            "evidence": {"shape": {"reading": "no simple shape"}, "channels": list(left)},
        }
    return Finding(
        effect="unexplained",
        location=got["location"],
        params={},
        ci95={},
        delta_ic=got["delta_ic"],
        evidence=got["evidence"],
    )


def _drop_unclean_logger(
    current: Trial,
    ctx: Context,
    plants: list[Plant],
    p_start: np.ndarray,
    free: list[str],
    nt: NoiseTest,
) -> tuple[Trial, NoiseTest, list[str]]:
    """Refit without each logger fault whose channels the final residual still finds
    structured: a logger fault explains its channels whole or not at all."""
    notes = []
    datas = ctx.datas
    for comp in list(current.components):
        if not is_logger(comp.candidate) or removes_structure(comp, nt):
            continue
        without = [c for c in current.components if c is not comp]
        model = ExtendedModel(ctx, plants, p_start, free, without)
        keep = [i for i, c in enumerate(current.components) if c in without]
        th_all = current.model.thetas(current.fit.z)
        p_cur, _ = current.model.unpack(current.fit.z)
        fit = lm_fit(
            model,
            model.z0([th_all[i] for i in keep], p_cur, current.model.delays(current.fit.z)),
        )
        current = Trial(without, model, fit)
        nt = noise_test(model.residual_maps(fit.z), datas, model.nz)
        notes.append(f"{comp.label} dropped: it leaves structure in its own channels")
    return current, nt, notes


def _remove_spikes(r_maps: list[np.ndarray], datas: list[RecordingData]) -> dict[str, list[Any]]:
    """Set aside the isolated spikes of every channel (their cells no longer hold a reading);
    returns {channel key: [(time, size in the channel's unit, data, row, channel), ...]}."""
    from .residuals import spike_rows

    out: dict[str, list[Any]] = {}
    for r, d in zip(r_maps, datas, strict=True):
        if not d.quasi_static:
            continue
        for i in d.channels_with_data:
            rows = np.flatnonzero(d.mask[:, i])
            hit = spike_rows(r[rows, i])
            if len(hit) == 0:
                continue
            key = CHANNELS[i] if len(datas) == 1 else f"{d.name}:{CHANNELS[i]}"
            out[key] = [
                (float(d.t[rows[j]]), float(r[rows[j], i] * d.sigma[i]), d, int(rows[j]), i)
                for j in hit
            ]
            d.mask[rows[hit], i] = False
            d.mask_changed()
    return out


def _spikes_left(spikes: dict[str, list[Any]], trial: Trial) -> tuple[dict[str, list[Any]], bool]:
    """The spikes that the final model does not explain (still far off their neighbours in its
    residual: a logger fault); the others were physics the nominal model missed (a narrow
    feature between two scale samples): their cells hold a reading again. Returns (spikes,
    whether any cell came back)."""
    from .residuals import SPIKE_Z

    views = trial.model.views(trial.fit.z)
    vmap = {id(d): v for d, v in zip(trial.model.ctx.datas, views, strict=True)}
    kept: dict[str, list[Any]] = {}
    restored = False
    for key, items in spikes.items():
        for item in items:
            _, _, d, row, i = item
            v = vmap[id(d)]
            rows = np.flatnonzero(d.mask[:, i])
            r = (d.meas[rows, i] - v[rows, i]) / d.sigma[i]
            e = (d.meas[row, i] - v[row, i]) / d.sigma[i]
            k = int(np.searchsorted(rows, row))
            near = r[max(k - 2, 0) : k + 2]
            dev = np.abs(np.diff(r))
            scale = 1.4826 * float(np.median(dev)) / math.sqrt(2.0) if len(dev) else 1.0
            if len(near) and abs(e - float(np.median(near))) > SPIKE_Z * max(scale, 1.0):
                kept.setdefault(key, []).append(item)
            else:
                d.mask[row, i] = True
                d.mask_changed()
                restored = True
    return kept, restored


def _spike_finding(key: str, spikes: list[Any], datas: list[RecordingData]) -> Finding:
    sizes = [abs(s[1]) for s in spikes]
    return Finding(
        effect="sensor_spikes",
        location=key,
        params={"count": float(len(spikes)), "largest": max(sizes)},
        ci95={"count": [float(len(spikes))] * 2, "largest": [max(sizes)] * 2},
        delta_ic=math.nan,
        evidence={
            "times_s": [s[0] for s in spikes],
            "sizes": [s[1] for s in spikes],
            "kind": "logger fault: isolated readings far off their neighbours, set aside "
            "before the search",
        },
    )


def _colored_gain(small: Trial, big: Trial, datas: list[RecordingData]) -> float:
    """BIC gain of `big` over `small` with chi^2 against the noise estimated from big's
    residual (per channel: level, correlation as a spectrum, a sensor's slow wander)."""
    r_big = big.model.residual_maps(big.fit.z)
    r_small = small.model.residual_maps(small.fit.z)
    spectra = noise_spectra(r_big, datas)
    dk = big.model.nz - small.model.nz
    log_n = math.log(max(big.model.n_cells, 2))
    return colored_chi2(r_small, datas, spectra) - colored_chi2(r_big, datas, spectra) - dk * log_n


def _channel_noise(
    key: str, est: list[dict[str, Any]], datas: list[RecordingData]
) -> ChannelNoise | None:
    name, _, ch = key.rpartition(":")
    for d, e in zip(datas, est, strict=True):
        if not name or d.name == name:
            return e.get(ch)
    return None


def _noise_like(key: str, est: list[dict[str, Any]], datas: list[RecordingData]) -> bool:
    n = _channel_noise(key, est, datas)
    return n is not None and n.noise_like


def _noise_note(keys: list[str], est: list[dict[str, Any]], datas: list[RecordingData]) -> str:
    parts = []
    for key in keys:
        n = _channel_noise(key, est, datas)
        if n is None:
            continue
        what = []
        if abs(n.level_ratio - 1.0) > 0.2:
            what.append(f"level {n.level_ratio:.2f} x declared")
        if n.rho > 0.3:
            what.append(f"correlated (rho {n.rho:.2f})")
        if n.wander_rms > 0.3 * n.declared:
            what.append(f"slow sensor wander rms {n.wander_rms / n.declared:.2f} sigma")
        parts.append(f"{key} ({', '.join(what) or 'not white'})")
    return (
        "the residual is noise, but not the declared white noise: "
        + "; ".join(parts)
        + " (no physical effect explains it; scored against the estimated noise)"
    )


def _noise_json(n: ChannelNoise | None) -> dict[str, Any]:
    if n is None:
        return {}
    js = n.to_json()
    js.pop("declared_sigma", None)
    return js


def _lin_row(round_: int, row: ScreenRow, current: Trial) -> dict[str, Any]:
    comp = row.component
    return {
        "round": round_ + 1,
        "effect": comp.candidate.effect,
        "location": comp.candidate.location_json(comp.location),
        "delta_chi2_linear": row.delta_chi2,
        "delta_bic": row.delta_bic,
        "params": comp.candidate.to_params(comp.location, row.theta_lin),
        "refitted": False,
    }


def _linearisable(comp: Component) -> bool:
    return bool(np.all(np.isfinite(comp.candidate.neutral(comp.location))))


def _extra_starts(
    current: Trial,
    ctx: Context,
    pairs: list[Component],
    active: set[Any],
    plants: list[Plant] | None = None,
    p_start: np.ndarray | None = None,
    free: list[str] | None = None,
    delta_min: float = DELTA_BIC_MIN,
) -> list[Any]:
    """Candidates without a useful linearisation at their neutral value (the modes) enter the
    refit with starting values of their own, each screened first by one Gauss-Newton step from
    its start (the chi^2 it would reach, linearised there): only a start that promises to lower
    BIC by delta_min is refitted."""

    out = []
    p_cur, _ = current.model.unpack(current.fit.z)
    dl = current.model.delays(current.fit.z)
    thetas = current.model.thetas(current.fit.z)
    log_n = math.log(max(current.model.n_cells, 2))
    for comp in pairs:
        if comp.label in active or _linearisable(comp):
            continue
        start = getattr(comp.candidate, "start", None)
        if start is None:
            continue
        for th in start(comp.location, ctx, current):
            th = np.asarray(th, dtype=np.float64)
            if plants is None:
                out.append(ScreenRow(comp, float("nan"), th, float("nan")))
                continue
            assert p_start is not None and free is not None  # given with the plants
            model = ExtendedModel(ctx, plants, p_start, free, current.components + [comp])
            z0 = model.z0(thetas + [th], p_cur, dl)
            try:
                r, jac = model.jacobian(z0)
            except (RuntimeError, ValueError):
                continue
            d = np.sqrt(np.maximum(np.einsum("ij,ij->j", jac, jac), 1e-300))
            js = jac / d
            step = np.linalg.lstsq(js, -r, rcond=1e-10)[0]
            pred = js @ step
            reach = float((r + pred) @ (r + pred))
            gain = current.fit.cost - min(reach, float(r @ r))
            if gain - comp.n * log_n > delta_min:
                # the Gauss-Newton gain from its start ranks it beside the linearised rows
                out.append(ScreenRow(comp, gain, th, gain - comp.n * log_n))
    return out


def _delta_without(
    current: Trial,
    without: list[Component],
    ctx: Context,
    plants: list[Plant],
    p_start: np.ndarray,
    free: list[str],
) -> float:
    """BIC of the model without one of its components (refitted) minus the model's."""
    model = ExtendedModel(ctx, plants, p_start, free, without)
    keep = [i for i, c in enumerate(current.components) if c in without]
    th_all = current.model.thetas(current.fit.z)
    p_cur, _ = current.model.unpack(current.fit.z)
    z0 = model.z0([th_all[i] for i in keep], p_cur, current.model.delays(current.fit.z))
    fit = lm_fit(model, z0)
    return bic(fit.cost, model.nz, model.n_cells) - current.bic


def _backward(
    current: Trial,
    ctx: Context,
    plants: list[Plant],
    p_start: np.ndarray,
    free: list[str],
    delta_min: float,
) -> tuple[Trial, list[str]]:
    notes = []
    changed = True
    while changed and len(current.components) > 1:
        changed = False
        for comp in list(current.components):
            without = [c for c in current.components if c is not comp]
            model = ExtendedModel(ctx, plants, p_start, free, without)
            th_all = current.model.thetas(current.fit.z)
            keep = [i for i, c in enumerate(current.components) if c in without]
            p_cur, _ = current.model.unpack(current.fit.z)
            dl = current.model.delays(current.fit.z)
            fit = lm_fit(model, model.z0([th_all[i] for i in keep], p_cur, dl))
            trial = Trial(without, model, fit)
            if trial.bic - current.bic < delta_min:
                notes.append(
                    f"{comp.label} dropped: without it BIC rises by only "
                    f"{trial.bic - current.bic:.1f}"
                )
                current = trial
                changed = True
                break
    return current, notes


def _wheel_axles(vehicle: sim.Vehicle) -> list[str]:
    import tomllib

    if vehicle.path is None:  # no vehicle file: no axles to read
        return []
    try:
        with open(vehicle.path, "rb") as fh:
            return [str(w.get("axle", "")) for w in tomllib.load(fh)["wheel"]]
    except (OSError, KeyError, TypeError, tomllib.TOMLDecodeError):
        return []


def _canonical_tyres(
    current: Trial,
    ctx: Context,
    plants: list[Plant],
    p_start: np.ndarray,
    free: list[str],
    veh: sim.Vehicle,
    notes: list[str],
) -> Trial:
    """One tyre's factor f at wheel j, with its axle's stiffness kW identified alongside, fits
    exactly as well as the factor 1/f at the other wheel of the axle with kW f: the recording
    fixes only the ratio of the two tyres. Of the two, name the one that keeps the axle's
    stiffness nearer the vehicle file's (the file is the prior knowledge the model has)."""
    axles = _wheel_axles(veh)
    if len(axles) != 4:
        return current
    comps = list(current.components)
    thetas = [th.copy() for th in current.model.thetas(current.fit.z)]
    p_fit, _ = current.model.unpack(current.fit.z)
    p_new = p_fit.copy()
    changed = False
    for i, comp in enumerate(comps):
        if comp.candidate.effect != "tyre_stiffness":
            continue
        j = CORNERS.index(comp.location)
        mates = [k for k in range(4) if k != j and axles[k] == axles[j]]
        name = {"rear": "kWR", "front": "kWF"}.get(axles[j])
        if len(mates) != 1 or name not in free:
            continue
        mate = CORNERS[mates[0]]
        if any(c.candidate.effect == "tyre_stiffness" and c.location == mate for c in comps):
            continue
        k = PARAM_NAMES.index(name)
        ln_f = float(thetas[i][0])
        nominal = float(veh.nominal_p[k])
        notes.append(
            f"tyre_stiffness: with {name} identified too, the recording fixes only the ratio of "
            f"the {comp.location} and {mate} tyres; named at the tyre that keeps {name} nearer "
            "the vehicle file's value"
        )
        if abs(math.log(p_new[k] * math.exp(ln_f) / nominal)) < abs(math.log(p_new[k] / nominal)):
            comps[i] = Component(comp.candidate, mate)
            thetas[i] = -thetas[i]
            p_new[k] *= math.exp(ln_f)
            changed = True
    if not changed:
        return current
    model = ExtendedModel(ctx, plants, p_start, free, comps)
    z0 = model.z0(thetas, p_new, current.model.delays(current.fit.z))
    fit = lm_fit(model, z0)
    # the two fit alike (exactly, but for the cubic terms and lift-offs): keep the swap unless
    # its refit is materially worse
    if fit.cost > current.fit.cost * (1 + 1e-4) + 1.0:
        return current
    return Trial(comps, model, fit)


#: a refitted candidate of the accepted effect's round within this share of its BIC gain is a
#: rival: with the later effects in the model it may fit better (effects confound each other)
RIVAL_SHARE = 0.02


def _refit_replaced(
    current: Trial,
    comp: Component,
    new: Component,
    theta: np.ndarray,
    ctx: Context,
    plants: list[Plant],
    p_start: np.ndarray,
    free: list[str],
) -> Trial | None:
    """The current model with `new` (starting at theta) in the place of `comp`, refitted from
    the current fit; None when the refit fails."""
    comps = [new if c is comp else c for c in current.components]
    model = ExtendedModel(ctx, plants, p_start, free, comps)
    thetas = current.model.thetas(current.fit.z)
    ths = [theta if c is new else thetas[k] for k, c in enumerate(comps)]
    p_cur, _ = current.model.unpack(current.fit.z)
    try:
        fit = lm_fit(model, model.z0(ths, p_cur, current.model.delays(current.fit.z)))
    except (RuntimeError, ValueError):
        return None
    return Trial(comps, model, fit)


def _swap_rivals(
    current: Trial,
    rivals: dict[str, list[tuple[Component, np.ndarray]]],
    ctx: Context,
    plants: list[Plant],
    p_start: np.ndarray,
    free: list[str],
    notes: list[str],
) -> Trial:
    """With several effects accepted one after the other, the first was chosen while the
    others were still missing: refit each close rival of its round in its place, beside the
    others, and keep whichever fits best (a rival within EQUIVALENT_BIC is kept as evidence)."""
    for comp in list(current.components):
        for rival, rival_theta in rivals.get(comp.label, []):
            if any(c.label == rival.label for c in current.components):
                continue
            trial = _refit_replaced(current, comp, rival, rival_theta, ctx, plants, p_start, free)
            if trial is None:
                continue
            nested = (
                comp.candidate.effect.startswith("setup_")
                and rival.candidate.effect.startswith("setup_")
                and comp.candidate.location_json(comp.location)
                == rival.candidate.location_json(rival.location)
            )  # time profiles of one plate's set-up: _simplify picks among them
            if abs(trial.bic - current.bic) < EQUIVALENT_BIC and not nested:
                notes.append(
                    f"{comp.label} and {rival.label} fit about equally well beside the other "
                    f"effects (BIC {abs(trial.bic - current.bic):.1f} apart): this recording "
                    "hardly tells them apart"
                )
            if trial.bic < current.bic - 1e-9:
                notes.append(
                    f"{rival.label} in place of {comp.label}: beside the other effects it fits "
                    f"better (BIC {current.bic - trial.bic:.1f} lower)"
                )
                current = trial
                break
    return current


def _simplify(
    current: Trial,
    ctx: Context,
    plants: list[Plant],
    p_start: np.ndarray,
    free: list[str],
    notes: list[str],
) -> Trial:
    """An effect with a time profile at one of its limits (a creep far faster or slower than
    the test, a slip at its start) is the nested simpler effect with one parameter fewer:
    refit that in its place and keep it when BIC says so."""
    for comp in list(current.components):
        simpler = getattr(comp.candidate, "simpler", None)
        if simpler is None:
            continue
        i = current.components.index(comp)
        theta = current.model.thetas(current.fit.z)[i]
        for cand, loc, th in simpler(comp.location, theta):
            new = Component(cand, loc)
            if any(c.label == new.label for c in current.components):
                continue
            trial = _refit_replaced(current, comp, new, th, ctx, plants, p_start, free)
            if trial is None:
                continue
            if trial.bic < current.bic:
                notes.append(
                    f"{comp.label} reduces to {new.label} (one parameter fewer, BIC "
                    f"{current.bic - trial.bic:.1f} lower)"
                )
                current = trial
                break
    return current


#: two refitted alternatives closer than this in BIC are reported as equivalent
EQUIVALENT_BIC = 10.0


def _evidence(
    comp: Component,
    base_model: ExtendedModel,
    base_fit: FitResult,
    current: Trial,
    ranking: list[dict[str, Any]],
) -> dict[str, Any]:
    """Per-channel chi^2 before and after, the linear screening score, and the runner-up."""
    before = base_model.residual_maps(base_fit.z)
    after = current.model.residual_maps(current.fit.z)
    per = {}
    for rb, ra, d in zip(before, after, base_model.ctx.datas, strict=True):
        for i in d.channels_with_data:
            cb = float(np.nansum(rb[:, i] ** 2))
            ca = float(np.nansum(ra[:, i] ** 2))
            n = int(d.mask[:, i].sum())
            if cb - ca > max(0.05 * cb, 20.0):
                key = CHANNELS[i] if len(before) == 1 else f"{d.name}:{CHANNELS[i]}"
                per[key] = {"chi2_before": cb / n, "chi2_after": ca / n}
    label = comp.candidate.effect
    mine = [
        r
        for r in ranking
        if r["effect"] == label and r["location"] == comp.candidate.location_json(comp.location)
    ]
    others = [
        r
        for r in ranking
        if not (
            r["effect"] == label and r["location"] == comp.candidate.location_json(comp.location)
        )
    ]
    runner = None
    equivalent = None
    if mine:
        rnd = mine[0]["round"]
        same_round = [r for r in others if r["round"] == rnd]
        if same_round:
            best = max(same_round, key=lambda r: r["delta_bic"])
            runner = {
                "effect": best["effect"],
                "location": best["location"],
                "delta_bic": best["delta_bic"],
            }
        # an alternative refitted in the same round that fits about as well: the recording
        # cannot tell the two apart (e.g. a hinge and the ground under its plate act in series)
        refit_mine = [r for r in mine if r["refitted"]]
        refit_others = [r for r in same_round if r["refitted"] and r["effect"] != label]
        if refit_mine and refit_others:
            alt = max(refit_others, key=lambda r: r["delta_bic"])
            gap = refit_mine[0]["delta_bic"] - alt["delta_bic"]
            # (a negative gap: the rival led its round and was swapped out later, beside the
            # other effects, by _swap_rivals, which says so)
            if 0.0 <= gap < EQUIVALENT_BIC:
                equivalent = {
                    "effect": alt["effect"],
                    "location": alt["location"],
                    "params": alt["params"],
                    "delta_bic_gap": gap,
                }
    out = {
        "channels": per,
        "delta_chi2_linear": mine[0]["delta_chi2_linear"] if mine else None,
        "runner_up": runner,
    }
    if equivalent is not None:
        out["equivalent"] = equivalent
    return out
