"""Locate a mismatch: which channels, which part of the test, what shape, and whether it is
structure or sensor noise (chi^2 against its degrees of freedom, Ljung-Box whiteness, runs,
projections on shape templates)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.stats import chi2 as chi2_dist

from .data import CHANNELS, N_CH, RecordingData

__all__ = [
    "MIN_READINGS",
    "ChannelStats",
    "Mismatch",
    "NoiseTest",
    "channel_stats",
    "ljung_box",
    "locate",
    "noise_test",
    "runs_z",
]

#: Calibrated on generated clean recordings (benches/diagnose_confusion.py): a channel is
#: structured when a test rejects white noise of the sensor model's level at this family-wise
#: level (Bonferroni over the channels and tests of a diagnosis).
FAMILY_ALPHA = 1e-3
#: ... and the structure is material: the channel's chi^2 exceeds its dof by this share, or
#: its residual correlation is this strong (a white sequence of n samples has |rho1| ~ 1/sqrt(n)).
MIN_EXCESS = 0.04
#: ... or the slow structure (projection on the first cosines) carries this share of a
#: noise variance per sample.
SMOOTH_MATERIAL = 0.002
#: A channel needs at least this many readings to be tested at all (fewer: no statistics).
MIN_READINGS = 5
#: A value held this many samples in a row (a reading frozen on one quantisation step while the
#: model is constant) counts once in the whiteness statistics.
TIE_RUN = 10


@dataclass
class ChannelStats:
    """Statistics of one channel's residual (noise units) over the cells holding a reading."""

    channel: str
    n: int
    chi2: float
    dof: float
    lb_q: float
    lb_lags: int
    lb_p: float
    runs_z: float
    chi2_p: float
    rho1: float
    smooth_q: float = 0.0
    smooth_k: int = 0
    smooth_p: float = 1.0

    @property
    def chi2_reduced(self) -> float:
        return self.chi2 / max(self.dof, 1.0)

    def to_json(self) -> dict[str, Any]:
        return {
            "n": self.n,
            "chi2_reduced": self.chi2_reduced,
            "ljung_box_q": self.lb_q,
            "ljung_box_lags": self.lb_lags,
            "ljung_box_p": self.lb_p,
            "runs_z": self.runs_z,
            "chi2_p": self.chi2_p,
            "rho1": self.rho1,
            "smooth_q": self.smooth_q,
            "smooth_k": self.smooth_k,
            "smooth_p": self.smooth_p,
        }


def ljung_box(x: np.ndarray, lags: int) -> tuple[float, float]:
    """Ljung-Box Q over `lags` autocorrelations of x (mean removed) and its p-value (chi^2)."""
    x = np.asarray(x, dtype=np.float64)
    n = len(x)
    if n < 3 or lags < 1:
        return 0.0, 1.0
    x = x - x.mean()
    den = float(x @ x)
    if den <= 0:
        return 0.0, 1.0
    lags = min(lags, n - 2)
    rho = np.array([float(x[:-k] @ x[k:]) / den for k in range(1, lags + 1)])
    q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    return q, float(chi2_dist.sf(q, lags))


def runs_z(x: np.ndarray) -> float:
    """Wald-Wolfowitz runs test on the signs of x: z (negative = too few runs = structure)."""
    s = np.asarray(x) > 0
    n1, n2 = int(s.sum()), int((~s).sum())
    n = n1 + n2
    if n1 == 0 or n2 == 0:
        return -math.inf if n > 10 else 0.0
    runs = 1 + int(np.sum(s[1:] != s[:-1]))
    mu = 2.0 * n1 * n2 / n + 1.0
    var = 2.0 * n1 * n2 * (2.0 * n1 * n2 - n) / (n * n * max(n - 1, 1))
    return float((runs - mu) / math.sqrt(max(var, 1e-12)))


def smooth_projection(x: np.ndarray, k: int) -> tuple[float, float]:
    """chi^2 of x (noise units) on the first k orthonormal cosines in sample order (DCT-II, the
    constant included): slow structure of any shape concentrates there, white noise gives
    chi^2 with k dof. Returns (Q, p-value)."""
    n = len(x)
    k = int(min(k, n))
    if k < 1:
        return 0.0, 1.0
    i = np.arange(n) + 0.5
    basis = np.cos(np.pi * np.outer(np.arange(k), i) / n) * math.sqrt(2.0 / n)
    basis[0] /= math.sqrt(2.0)
    c = basis @ x
    q = float(c @ c)
    return q, float(chi2_dist.sf(q, k))


def _collapse_ties(x: np.ndarray, min_run: int = TIE_RUN) -> np.ndarray:
    """x without the repeats of a value held over at least min_run consecutive samples (short
    runs are left alone: quantised white noise repeats a value often)."""
    n = len(x)
    if n < min_run:
        return x
    same = np.zeros(n, dtype=bool)
    same[1:] = np.abs(np.diff(x)) <= 1e-9 * max(float(np.max(np.abs(x))), 1.0)
    keep = np.ones(n, dtype=bool)
    k = 1
    while k < n:
        if not same[k]:
            k += 1
            continue
        j = k
        while j < n and same[j]:
            j += 1
        if j - k + 1 >= min_run:
            keep[k:j] = False
        k = j
    return x[keep]


def channel_stats(
    r_map: np.ndarray, data: RecordingData, dof_share: float = 0.0
) -> list[ChannelStats]:
    """Per channel: chi^2 (dof = cells minus this channel's share of the fitted parameters),
    Ljung-Box over min(20, n/10) lags in time order, the runs test, lag-1 correlation."""
    out = []
    for i in range(N_CH):
        have = data.mask[:, i]
        n = int(have.sum())
        if n < MIN_READINGS:
            continue
        x = r_map[have, i]
        c2 = float(x @ x)
        dof = max(n - dof_share * n, 1.0)
        # A stretch of identical residuals (a reading frozen on one quantisation step while the
        # model is constant too, e.g. a lifted plate) is one observation, not many: the
        # whiteness statistics see it once.
        xw = _collapse_ties(x)
        lags = int(max(1, min(20, len(xw) // 10)))
        q, p = ljung_box(xw, lags)
        xc = xw - xw.mean()
        den = float(xc @ xc)
        rho1 = float(xc[:-1] @ xc[1:]) / den if den > 0 else 0.0
        ks = int(max(4, min(40, n // 8)))
        sq, sp = smooth_projection(x, ks)
        out.append(
            ChannelStats(
                channel=CHANNELS[i],
                n=n,
                chi2=c2,
                dof=dof,
                lb_q=q,
                lb_lags=lags,
                lb_p=p,
                runs_z=runs_z(x),
                chi2_p=float(chi2_dist.sf(c2, dof)),
                rho1=rho1,
                smooth_q=sq,
                smooth_k=ks,
                smooth_p=sp,
            )
        )
    return out


@dataclass
class NoiseTest:
    """Is a residual consistent with the sensor noise? `structured` lists the channels that are
    not (name -> reasons)."""

    consistent: bool
    structured: dict[str, list[str]]
    stats: dict[str, list[ChannelStats]]
    alpha: float
    chi2_reduced: float

    def channel_list(self) -> list[str]:
        return list(self.structured)


def noise_test(
    r_maps: list[np.ndarray],
    datas: list[RecordingData],
    n_params: int = 0,
    family_alpha: float = FAMILY_ALPHA,
    min_excess: float = MIN_EXCESS,
) -> NoiseTest:
    """Test every channel of every recording: chi^2 too large for its dof, or a residual that
    is not white (Ljung-Box), or slow structure (projection on the first cosines). Bonferroni
    over channels and three tests. (The runs test is reported but not used: the quantised
    readings of an unloaded plate tie for long stretches.)
    A rejection also has to be material (chi^2 excess or lag-1 correlation above min_excess),
    so that the quantisation of the readings alone never flags a channel."""
    n_cells = sum(d.n_cells for d in datas)
    share = n_params / max(n_cells, 1)
    stats: dict[str, list[ChannelStats]] = {}
    structured: dict[str, list[str]] = {}
    n_tests = 3 * sum(len(d.channels_with_data) for d in datas)
    alpha = family_alpha / max(n_tests, 1)
    total, dof = 0.0, 0.0
    for r, d in zip(r_maps, datas, strict=True):
        st = channel_stats(r, d, share)
        stats[d.name] = st
        for s in st:
            total += s.chi2
            dof += s.dof
            reasons = []
            excess = s.chi2_reduced - 1.0
            if s.chi2_p < alpha and excess > min_excess:
                reasons.append(f"chi2/dof {s.chi2_reduced:.2f}")
            # A missing effect adds variance; a residual that is anti-correlated with no chi^2
            # excess is the quantisation of a reading that sits near a step (seen on unloaded
            # plates), not physics.
            if s.lb_p < alpha and (
                s.rho1 > min_excess or (abs(s.rho1) > min_excess and excess > 0.0)
            ):
                reasons.append(f"Ljung-Box p {s.lb_p:.1e}")
            if s.smooth_p < alpha and (s.smooth_q - s.smooth_k) / s.n > SMOOTH_MATERIAL:
                reasons.append(f"slow structure p {s.smooth_p:.1e}")
            if reasons:
                key = s.channel if len(datas) == 1 else f"{d.name}:{s.channel}"
                structured[key] = reasons
    return NoiseTest(
        consistent=not structured,
        structured=structured,
        stats=stats,
        alpha=alpha,
        chi2_reduced=total / max(dof, 1.0),
    )


# ---------------------------------------------------------------------------------------------
# Shape and place


@dataclass
class Mismatch:
    """Where the nominal fit misses: channels, shape, and where in the test (free-form)."""

    channels: list[str]
    shape: str
    where: dict[str, Any] = field(default_factory=dict)
    shapes: dict[str, dict[str, float]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"channels": self.channels, "shape": self.shape, "where": self.where}


def _templates(data: RecordingData, view: np.ndarray, i: int) -> dict[str, np.ndarray]:
    """Shape templates of channel i at every row (n,)."""
    t = data.t
    v = view[:, i]
    out = {
        "offset": np.ones(len(t)),
        "gain": v - np.mean(v[data.mask[:, i]]) if data.mask[:, i].any() else v * 0,
        "phase lag": np.gradient(v, t),
        "drift": t - t[0],
    }
    if data.test == "sweep" and np.any(data.direction != 0):
        out["hysteresis"] = data.direction.astype(float)
    have = data.mask[:, i]
    if have.sum() > 10:
        vv = v[have]
        lo, hi = np.quantile(vv, [0.2, 0.8])
        span = max(hi - lo, 1e-12)
        out["one-sided clipping"] = np.maximum(v - hi, 0.0) / span
        out["one-sided clipping (low)"] = np.minimum(v - lo, 0.0) / span
    return out


def _r2(x: np.ndarray, a: np.ndarray, centre: bool) -> float:
    if centre:
        a = a - a.mean()
    den = float(a @ a)
    if den <= 0:
        return 0.0
    c = float(a @ x) / den
    return float((c * c * den) / max(float(x @ x), 1e-300))


def _fisher_g(x: np.ndarray, dt: float) -> tuple[float, float, float]:
    """Largest periodogram ordinate: (frequency Hz, share of the power, p-value of Fisher's g)."""
    n = len(x)
    if n < 16:
        return 0.0, 0.0, 1.0
    spec = np.abs(np.fft.rfft(x - x.mean())) ** 2
    spec = spec[1:]
    if spec.sum() <= 0:
        return 0.0, 0.0, 1.0
    k = int(np.argmax(spec))
    g = float(spec[k] / spec.sum())
    m = len(spec)
    p = min(1.0, m * (1.0 - g) ** (m - 1))
    freqs = np.fft.rfftfreq(n, dt)[1:]
    return float(freqs[k]), g, p


def _ranges(mask: np.ndarray, centres: np.ndarray, width: float) -> list[list[float]]:
    out: list[list[float]] = []
    for c, m in zip(centres, mask, strict=True):
        if not m:
            continue
        lo, hi = c - width / 2, c + width / 2
        if out and abs(out[-1][1] - lo) < 1e-9:
            out[-1][1] = float(hi)
        else:
            out.append([float(lo), float(hi)])
    return out


def locate(
    r_maps: list[np.ndarray],
    views: list[np.ndarray],
    datas: list[RecordingData],
    test: NoiseTest,
) -> Mismatch:
    """Channels, shape and place of the structure in the residual (noise units)."""
    if test.consistent:
        return Mismatch(channels=[], shape="none", where={"text": "residual consistent with noise"})
    channels = test.channel_list()
    votes: dict[str, float] = {}
    per_channel: dict[str, dict[str, float]] = {}
    where: dict[str, Any] = {}
    texts = []
    for r, v, d in zip(r_maps, views, datas, strict=True):
        flagged = [
            CHANNELS.index(c.split(":")[-1])
            for c in channels
            if (":" not in c or c.split(":")[0] == d.name)
        ]
        if not flagged:
            continue
        x_all, label, unit = d.x_axis()
        energy_rows = np.zeros(len(d.t))
        for i in flagged:
            have = d.mask[:, i]
            x = r[have, i]
            tpl = _templates(d, v, i)
            scores: dict[str, float] = {}
            for name, a in tpl.items():
                scores[name.replace(" (low)", "")] = max(
                    scores.get(name.replace(" (low)", ""), 0.0), _r2(x, a[have], name != "offset")
                )
            if not d.quasi_static or d.test == "impulse":
                dt = float(np.median(np.diff(d.t[have]))) if have.sum() > 2 else 1.0
                f, g, pg = _fisher_g(x, dt)
                if pg < 1e-4:
                    scores["oscillation"] = g
                    where.setdefault("frequency_hz", {})[CHANNELS[i]] = f
            per_channel[CHANNELS[i]] = scores
            e = float(x @ x)
            best = max(scores, key=lambda k: scores[k])
            votes[best] = votes.get(best, 0.0) + e * scores[best]
            rr = np.zeros(len(d.t))
            rr[have] = x
            energy_rows += rr**2 * (1.0 / max(have.mean(), 1e-6))
        # part of the test
        if d.test == "sweep":
            theta = np.degrees(np.mod(d.poses[:, 0], 2 * np.pi))
            width = 30.0
            centres = np.arange(width / 2, 360.0, width)
            part = {}
            for dirn, dname in ((1, "increasing"), (-1, "decreasing")):
                rows = d.direction == dirn
                if not rows.any():
                    continue
                means: list[float] = []
                for c in centres:
                    sel = rows & (np.abs(theta - c) <= width / 2)
                    means.append(float(energy_rows[sel].mean()) if sel.any() else 0.0)
                mean_e = np.array(means)
                base = len(flagged)  # energy of pure noise per row: ~1 per flagged channel
                hot = mean_e > 2.0 * base
                part[dname] = _ranges(hot, centres, width)
            where["swing_angle_deg"] = part
            if "hysteresis" in votes and max(votes, key=lambda k: votes[k]) == "hysteresis":
                where["turn_direction"] = "differs between the two turn directions"
            spans = []
            for k, spans_k in part.items():
                ranges = ", ".join(f"{a:.0f}-{b:.0f}" for a, b in spans_k) or "none"
                spans.append(f"theta {k}: {ranges} deg")
            texts.append(f"{d.name}: structure at " + "; ".join(spans))
        else:
            # time window: where the smoothed residual energy is above the noise
            w = max(5, len(d.t) // 40)
            kernel = np.ones(w) / w
            smooth = np.convolve(energy_rows, kernel, mode="same")
            base = len(flagged)
            hot = smooth > 2.0 * base
            if hot.any():
                idx = np.flatnonzero(hot)
                t0, t1 = float(d.t[idx[0]]), float(d.t[idx[-1]])
                where["time_window_s"] = [t0, t1]
                if d.test == "liftoff":
                    where["ladder_length_m"] = [
                        float(d.poses[idx[0], 2]),
                        float(d.poses[idx[-1], 2]),
                    ]
                texts.append(f"{d.name}: structure within t = {t0:.1f}..{t1:.1f} s")
    shape = max(votes, key=lambda k: votes[k]) if votes else "structured"
    total = sum(votes.values())
    if (
        total > 0
        and votes.get(shape, 0)
        / max(
            sum(float(np.nansum(r[d.mask] ** 2)) for r, d in zip(r_maps, datas, strict=True)),
            1e-300,
        )
        < 0.05
    ):
        shape = "structured (no simple shape)"
    where["text"] = " | ".join(texts)
    return Mismatch(channels=channels, shape=shape, where=where, shapes=per_channel)


# ---------------------------------------------------------------------------------------------
# The noise as it is: level, correlation, slow wander and spikes estimated from a residual, and
# the chi^2 of a residual against that noise (whitened per channel in the cosine domain)

#: The lowest cosines of a channel (periods down to 2/3 of the test) are where a sensor's slow
#: wander (temperature) lives; they are estimated apart from the stationary noise.
WANDER_K = 3
#: Prior rms (declared sigmas) of the wander a sensor may carry: the lowest cosines of every
#: channel count as this much noisier when an effect is scored against the estimated noise.
WANDER_ALLOW = 0.75
#: The estimated noise spectrum is a band average over at least this many cosines.
BAND_MIN = 16
#: A band's noise is taken as the declared one unless its power exceeds it at this p-value.
BAND_P = 0.01
#: A reading this many robust scales (and declared sigmas) off the median of its neighbours is
#: a spike ...
SPIKE_Z = 8.0
#: ... when a channel has at most this share (or 3) of them (more is structure, not spikes).
SPIKE_SHARE = 0.005
#: Realistic noise: a level up to this many times the declared sigma ...
LEVEL_MAX = 4.0
#: ... and a slow wander up to this rms (declared sigmas) are noise, not structure.
WANDER_MAX = 1.5


@dataclass
class ChannelNoise:
    """The noise of one channel estimated from a residual. sigma: standard deviation of the
    stationary part (the residual without its slow wander and spikes); rho: its lag-1
    autocorrelation at the channel's own sampling; wander_rms: rms of the slow part (the lowest
    WANDER_K cosines); n_eff_share: the effective share of independent readings for a slow
    signal (white noise 1, AR(1) (1 - rho) / (1 + rho)); spikes: times of removed readings.
    Levels in the channel's unit; `declared` from the sensor model."""

    channel: str
    n: int
    declared: float
    sigma: float
    rho: float
    wander_rms: float
    n_eff_share: float
    spikes: list[float] = field(default_factory=list)

    @property
    def level_ratio(self) -> float:
        return self.sigma / self.declared if self.declared > 0 else math.inf

    @property
    def noise_like(self) -> bool:
        """Within what real sensors do: louder up to LEVEL_MAX, wander up to WANDER_MAX."""
        return self.level_ratio <= LEVEL_MAX and self.wander_rms <= WANDER_MAX * self.declared

    def to_json(self) -> dict[str, Any]:
        return {
            "declared_sigma": self.declared,
            "estimated_sigma": self.sigma,
            "ratio": self.level_ratio,
            "rho": self.rho,
            "wander_rms": self.wander_rms,
            "n_eff_share": self.n_eff_share,
            "spikes": len(self.spikes),
        }


def spike_rows(x: np.ndarray) -> np.ndarray:
    """Indices of isolated outliers of x (noise units, time order): off the median of the five
    readings around them by SPIKE_Z robust scales and SPIKE_Z declared sigmas; none when there
    would be more than SPIKE_SHARE of them (then it is structure)."""
    n = len(x)
    if n < 20:
        return np.zeros(0, dtype=int)
    pad = np.r_[x[2:0:-1], x, x[-2:-4:-1]]
    win = np.lib.stride_tricks.sliding_window_view(pad, 5)
    dev = x - np.median(win, axis=1)
    scale = 1.4826 * float(np.median(np.abs(dev - np.median(dev))))
    hit = np.flatnonzero(np.abs(dev) > SPIKE_Z * max(scale, 1.0))
    if len(hit) > max(3, SPIKE_SHARE * n):
        return np.zeros(0, dtype=int)
    return hit


def _bands(n: int) -> list[tuple[int, int]]:
    """Cosine bands above the wander: widths BAND_MIN, BAND_MIN, then doubling."""
    out, a, w = [], WANDER_K, BAND_MIN
    while a < n:
        b = min(n, a + w)
        if n - b < BAND_MIN // 2:
            b = n
        out.append((a, b))
        a = b
        w = w if len(out) < 2 else 2 * w
    return out


def noise_spectrum(x: np.ndarray, wander_allow: float = WANDER_ALLOW) -> np.ndarray:
    """(n,) the noise power of each orthonormal cosine of x (noise units^2, DCT-II in sample
    order): band averages of x's own periodogram where they exceed the declared noise
    significantly (else 1), never below 1; the lowest WANDER_K cosines take the first band's
    level plus the wander a sensor may carry (wander_allow, declared sigmas rms). Scoring
    against it is generalised least squares for noise independent between channels."""
    from scipy.fft import dct

    n = len(x)
    s = np.ones(n)
    if n < WANDER_K + BAND_MIN // 2:
        s[: min(n, WANDER_K)] += n * wander_allow**2 / WANDER_K
        return s
    power = dct(x, type=2, norm="ortho") ** 2
    for a, b in _bands(n):
        m = b - a
        level = float(power[a:b].mean())
        if chi2_dist.sf(level * m, m) < BAND_P:
            s[a:b] = max(level, 1.0)
    s[:WANDER_K] = s[WANDER_K] + n * wander_allow**2 / WANDER_K
    return s


def _series(r_map: np.ndarray, data: RecordingData, i: int) -> np.ndarray:
    x: np.ndarray = r_map[data.mask[:, i], i]
    return x


def noise_spectra(
    r_maps: list[np.ndarray], datas: list[RecordingData]
) -> list[dict[int, np.ndarray]]:
    """Per recording {channel index: noise_spectrum of its residual}."""
    return [
        {i: noise_spectrum(_series(r, d, i)) for i in d.channels_with_data if d.mask[:, i].sum()}
        for r, d in zip(r_maps, datas, strict=True)
    ]


def colored_chi2(
    r_maps: list[np.ndarray], datas: list[RecordingData], spectra: list[dict[int, np.ndarray]]
) -> float:
    """chi^2 of residuals (noise units) against per-channel noise spectra (noise_spectra)."""
    from scipy.fft import dct

    total = 0.0
    for r, d, sp in zip(r_maps, datas, spectra, strict=True):
        for i, s in sp.items():
            c = dct(_series(r, d, i), type=2, norm="ortho")
            total += float(np.sum(c * c / s))
    return total


def estimate_noise(
    r_maps: list[np.ndarray], datas: list[RecordingData]
) -> list[dict[str, ChannelNoise]]:
    """Per recording {channel: ChannelNoise} from a residual (noise units): spikes set aside,
    the slow wander (lowest WANDER_K cosines) apart, then the level and lag-1 correlation of
    what is left."""
    from scipy.fft import dct, idct

    out = []
    for r, d in zip(r_maps, datas, strict=True):
        per = {}
        t = d.t
        for i in d.channels_with_data:
            rows = np.flatnonzero(d.mask[:, i])
            x = r[rows, i]
            if len(x) < 5:
                continue
            spk = spike_rows(x) if d.quasi_static else np.zeros(0, dtype=int)
            keep = np.ones(len(x), dtype=bool)
            keep[spk] = False
            xs = x[keep]
            c = dct(xs, type=2, norm="ortho")
            k = min(WANDER_K, len(xs))
            slow = c.copy()
            slow[k:] = 0.0
            wander = idct(slow, type=2, norm="ortho")
            rest = xs - wander
            var = float(rest @ rest) / max(len(rest) - k, 1)
            den = float(rest @ rest)
            rho = float(rest[:-1] @ rest[1:]) / den if den > 0 else 0.0
            w2 = max(float(c[:k] @ c[:k]) - k * var * (1 + rho) / max(1 - rho, 1e-3), 0.0)
            sig = float(d.sigma[i])
            per[CHANNELS[i]] = ChannelNoise(
                channel=CHANNELS[i],
                n=len(xs),
                declared=sig,
                sigma=math.sqrt(var) * sig,
                rho=rho,
                wander_rms=math.sqrt(w2 / len(xs)) * sig,
                n_eff_share=(1 - rho) / (1 + rho) if rho > 0 else 1.0,
                spikes=[float(t[rows[j]]) for j in spk],
            )
        out.append(per)
    return out
