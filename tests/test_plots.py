"""The figures, checked on their matplotlib objects (never on pixels): the residual panels of
simulate / identify (measured - simulated in units of the sensor sigma, the +-2 sigma band named
in the legend), the diagnose residual plot (y label with units, labelled band) and the closed
Monte Carlo polar curve."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from ladder_fast import cli
from ladder_fast.diagnose.data import CHANNELS, N_CH
from ladder_fast.diagnose.report import diagnosis_figures
from ladder_fast.liftoff.montecarlo import outreach_figure, run_montecarlo
from ladder_fast.names import SENSOR_CHANNELS
from ladder_fast.plots import channels as plots_mod
from ladder_fast.plots.channels import channel_figures
from ladder_fast.plots.figure import BAND_LABEL, RESIDUAL_LABEL, closes_circle

# ---------------------------------------------------------------------------------------------
# the polar curve closes when the angles cover the circle


@pytest.mark.parametrize(
    ("theta_deg", "closed"),
    [
        (np.arange(0.0, 360.0, 30.0), True),  # 0:360:30 ends at 330: the gap back to 0 is a step
        (np.arange(0.0, 360.0, 15.0), True),
        (np.arange(0.0, 360.0, 7.2), True),  # steps that are not exact in binary
        (np.radians(np.degrees(np.arange(0.0, 360.0, 30.0))), True),  # after a round trip
        ([0.0, 120.0, 240.0], True),
        ([0.0, 90.0, 180.0, 270.0, 360.0], True),  # 360 = 0 again
        ([-180.0, -90.0, 0.0, 90.0], True),
        ([0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0, 210.0, 240.0, 270.0, 300.0], False),
        ([90.0, 135.0, 180.0], False),
        ([0.0, 180.0], False),  # two angles are no curve around
        ([120.0], False),
    ],
)
def test_closes_circle(theta_deg, closed):
    assert closes_circle(theta_deg) is closed


def _fake_mc(theta_deg):
    rows = []
    for k, th in enumerate(theta_deg):
        med = 20.0 + 3.0 * math.cos(math.radians(th)) + 0.1 * k
        rows.append(
            {
                "theta_deg": float(th),
                "L_crit_quantiles": {"0.05": med - 1, "0.5": med, "0.95": med + 1},
                "L_crit_nominal": med + 0.2,
            }
        )
    return SimpleNamespace(
        per_theta=rows, length_range=(12.0, 32.0), alpha_deg=45.0, payload=0.0, samples=100
    )


def _curve(fig, label):
    ax = fig.axes[0]
    (line,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


@pytest.mark.parametrize("label", ["median L_crit", "nominal inputs"])
def test_polar_curve_closed_for_a_full_turn(label):
    theta = np.arange(0.0, 360.0, 30.0)  # what --theta-deg 0:360:30 gives
    fig = outreach_figure(_fake_mc(theta))
    x, y = _curve(fig, label)
    assert len(x) == len(theta) + 1  # the last point joins the first
    assert x[-1] == x[0] and y[-1] == y[0]
    band = fig.axes[0].collections[0].get_paths()[0].vertices
    assert len(band) >= 2 * (len(theta) + 1)  # the 5-95 % band closes as well


def test_polar_curve_open_for_a_sector():
    theta = [90.0, 120.0, 150.0, 180.0]
    x, y = _curve(outreach_figure(_fake_mc(theta)), "median L_crit")
    assert len(x) == 4 and np.allclose(np.degrees(x), theta)


def test_polar_plot_of_a_real_run_closes(vehicle_alpha):
    res = run_montecarlo(vehicle_alpha, list(np.arange(0.0, 360.0, 45.0)), 64, seed=1)
    x, y = _curve(outreach_figure(res), "median L_crit")
    assert len(x) == 9 and x[-1] == x[0] and y[-1] == y[0]


@pytest.fixture(scope="module")
def vehicle_alpha(shared_dir):
    from ladder_fast.model import sim

    return sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")


# ---------------------------------------------------------------------------------------------
# measured vs simulated with the residual panel


def _sweep(n=361, seed=0):
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 360.0, n)
    sim = np.column_stack(
        [(1e4 if k < 8 else 1e-3) * (1.5 + np.sin(np.radians(x) * (1 + k % 3))) for k in range(16)]
    )
    sigma = np.r_[[30.0] * 8, [2e-5] * 8]
    meas = sim + rng.normal(size=sim.shape) * sigma
    meas[1::2, 8:] = np.nan  # the inclinometers log every other row
    return x, sim, meas, sigma


def _legend_texts(fig):
    return [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def test_channel_figures_with_residual_panels():
    x, sim, meas, sigma = _sweep()
    seen = []
    for suffix, fig in channel_figures(x, "swing angle theta (deg)", sim, meas, sigma=sigma):
        group = [g for g in plots_mod.CHANNEL_GROUPS if g[0] == suffix][0]
        _, _, channels, scale, unit = group
        assert len(fig.axes) == 8  # four channels, each with its residual panel
        main, res = fig.axes[0::2], fig.axes[1::2]
        assert [ax.get_title().split(":")[0] for ax in main] == list(channels)
        assert all(ax.get_ylabel() == unit for ax in main)
        assert all(ax.get_ylabel() == RESIDUAL_LABEL for ax in res)
        assert [ax.get_xlabel() for ax in res] == ["", "", *["swing angle theta (deg)"] * 2]
        texts = _legend_texts(fig)
        assert BAND_LABEL == "+-2 sigma (95 % of noise)" and BAND_LABEL in texts
        wanted = {"model (simulated)", "measured", "residual (measured - model) / sigma"}
        assert wanted <= set(texts)
        for ax, rax, channel in zip(main, res, channels, strict=True):
            i = SENSOR_CHANNELS.index(channel)
            have = ~np.isnan(meas[:, i])
            (dots,) = [ln for ln in rax.get_lines() if ln.get_marker() == "."]
            xr, r = dots.get_data()
            assert np.array_equal(xr, x[have])
            assert np.allclose(r, (meas[have, i] - sim[have, i]) / sigma[i])  # in sigma units
            # the band: a patch from -2 to +2 sigma, inside the shown range
            (band,) = [p for p in rax.patches if p.get_label() == BAND_LABEL]
            ys = band.get_path().transformed(band.get_patch_transform()).vertices[:, 1]
            y0, y1 = rax.get_ylim()
            assert np.isclose(ys.min(), -2.0) and np.isclose(ys.max(), 2.0)
            assert y0 <= -4.0 and y1 >= 4.0
            rms = math.sqrt(np.mean(r**2))
            assert ax.get_title() == f"{channel}: residual rms {rms:.2f} sigma (sigma = " + (
                "30 N)" if channel.startswith("F") else "20 urad)"
            )
            line = [ln for ln in ax.get_lines() if ln.get_label() == "model (simulated)"][0]
            assert np.allclose(line.get_ydata(), sim[:, i] * scale)
        seen.append(suffix)
    assert seen == ["outrigger_forces", "tyre_forces", "phi", "psi"]


def test_channel_without_readings_says_so():
    x, sim, meas, sigma = _sweep()
    meas[:, SENSOR_CHANNELS.index("FO_RL")] = np.nan
    _, fig = next(iter(channel_figures(x, "t (s)", sim, meas, sigma=sigma)))
    assert fig.axes[2].get_title() == "FO_RL: no readings"
    assert len(fig.axes[3].get_lines()[0].get_xdata()) == 0


def test_channel_figures_without_recording_have_no_residual():
    x, sim, _, _ = _sweep()
    for _, fig in channel_figures(x, "t (s)", sim):
        assert len(fig.axes) == 4
        assert RESIDUAL_LABEL not in [ax.get_ylabel() for ax in fig.axes]
        assert _legend_texts(fig) == ["model (simulated)"]


def _capture_saved(monkeypatch):
    """Replace plots.save_png: record each figure's axes labels and legend, write nothing."""
    saved = []

    def fake_save(fig, path, dpi=100):
        saved.append(
            (
                path.name,
                [ax.get_ylabel() for ax in fig.axes],
                _legend_texts(fig),
            )
        )
        return path

    monkeypatch.setattr(plots_mod, "save_png", fake_save)
    return saved


def test_simulate_plots_have_residual_panels(tmp_path, monkeypatch, capsys):
    saved = _capture_saved(monkeypatch)
    args = ["simulate", "alpha_sweep_clean", "--out", str(tmp_path / "o.csv"), "--quiet"]
    assert cli.main([*args, "--plots", str(tmp_path / "figs")]) == 0, capsys.readouterr().err
    assert [s[0] for s in saved] == [
        f"alpha_sweep_clean_{g}.png" for g in ("outrigger_forces", "tyre_forces", "phi", "psi")
    ]
    for _, ylabels, legend in saved:
        assert ylabels.count(RESIDUAL_LABEL) == 4 and BAND_LABEL in legend


def test_identify_plots_have_residual_panels(tmp_path, monkeypatch, capsys):
    saved = _capture_saved(monkeypatch)
    args = ["identify", "alpha_sweep_clean", "--maxiter", "3", "--popsize", "4", "--seed", "1"]
    code = cli.main([*args, "--quiet", "--plots", str(tmp_path / "figs")])
    assert code == 0, capsys.readouterr().err
    assert [s[0] for s in saved] == [
        f"alpha_sweep_clean_identified_{g}.png"
        for g in ("outrigger_forces", "tyre_forces", "phi", "psi")
    ]
    for _, ylabels, legend in saved:
        assert ylabels.count(RESIDUAL_LABEL) == 4 and BAND_LABEL in legend
        # the cost's targets, the periodic approximations, drawn in the same figures
        assert {"approximation, theta up", "approximation, theta down"} <= set(legend)


# ---------------------------------------------------------------------------------------------
# the diagnose residual plot


def _fake_diagnosis(offset_sigma: float):
    """One lift-off ramp, readings = extended model + noise; the nominal model off by
    offset_sigma on FO_FL."""
    rng = np.random.default_rng(2)
    n = 200
    L = np.linspace(16.0, 28.0, n)
    poses = np.column_stack([np.full(n, 2.6), np.full(n, 0.78), L, np.full(n, 270.0), 0 * L])
    sigma = np.r_[[34.7] * 8, [2.3e-5] * 8, [0.5]][:N_CH]
    after = np.column_stack([np.full(n, 1e4 if c.startswith("F") else 1e-3) for c in CHANNELS])
    meas = after + rng.normal(size=after.shape) * sigma
    before = after.copy()
    before[:, CHANNELS.index("FO_FL")] -= offset_sigma * sigma[CHANNELS.index("FO_FL")]
    data = SimpleNamespace(
        name="ramp", test="liftoff", poses=poses, t=np.arange(n, dtype=float),
        mask=np.ones_like(meas, dtype=bool), meas=meas, sigma=sigma,
    )  # fmt: skip
    return SimpleNamespace(
        datas=[data], views_before=[before], views_after=[after], findings=[], verdict="explained"
    )


@pytest.mark.parametrize("offset_sigma", [3.0, 500.0])
def test_diagnose_residual_plot_labels(offset_sigma):
    figs = dict(diagnosis_figures(_fake_diagnosis(offset_sigma)))
    assert set(figs) == {"ramp_diagnose_fit", "ramp_diagnose_residual"}
    fig = figs["ramp_diagnose_residual"]
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert len(shown) == N_CH
    for ax in shown:
        assert ax.get_ylabel().startswith(RESIDUAL_LABEL)  # units: the channel's sigma
        assert ax.get_xlabel() in ("", "L (m)")
        (band,) = [p for p in ax.patches if p.get_label() == BAND_LABEL]
        ys = band.get_path().transformed(band.get_patch_transform()).vertices[:, 1]
        assert np.isclose(ys.min(), -2.0) and np.isclose(ys.max(), 2.0)
        assert "sigma = " in ax.get_title()
    assert {BAND_LABEL, "before (nominal)", "after (extended)"} <= set(_legend_texts(fig))
    fo_fl = shown[CHANNELS.index("FO_FL")]
    assert ("log" in fo_fl.get_ylabel()) is (offset_sigma > 40)  # 500 sigma: symlog, said so
    assert fo_fl.get_yscale() == ("symlog" if offset_sigma > 40 else "linear")
    assert "34.7 N" in fo_fl.get_title() and "23 urad" in shown[CHANNELS.index("phi1")].get_title()
