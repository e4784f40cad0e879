"""The public API: `import ladder_fast as lf` gives the tour and every error (one hierarchy,
picklable), stays cheap to import; identify is reproducible by default and records its seed;
diagnose refuses a recording too small for its noise test."""

from __future__ import annotations

import importlib
import inspect
import json
import os
import pickle
import re
import subprocess
import sys
from pathlib import Path

import ladder_fast as lf
import ladder_fast.cli as cli
import numpy as np
import pytest
from ladder_fast.diagnose.residuals import MIN_READINGS
from ladder_fast.io.recording import COLUMNS, Recording, write_recording
from ladder_fast.names import SENSOR_CHANNELS

PACKAGE_PARENT = Path(os.path.abspath(lf.__file__)).parent.parent

#: The README's tour and the issue's list, by name.
TOUR = [
    "load_vehicle",
    "read_recording",
    "write_recording",
    "bundled_vehicle",
    "bundled_recording",
    "simulate_static",
    "simulate_dynamic",
    "static_sensitivity",
    "static_outputs_batch",
    "Extensions",
    "identify",
    "diagnose",
    "critical_load",
    "critical_load_batch",
    "compare_liftoff",
    "run_montecarlo",
    "modal_analysis",
    "simulate_ladder_mode",
    "impulse_test",
]
ERRORS = [
    "LadderError",
    "InputError",
    "VehicleError",
    "RecordingError",
    "SimulationError",
    "NativeModuleMissing",
    "PoseError",
    "IdentificationError",
    "PreprocessError",
    "LiftoffRampError",
    "SpreadError",
    "VehicleNotFoundError",
]
MODULES = [
    "errors",
    "model.sim",
    "io.recording",
    "io.vehicles",
    "io.sensors",
    "io.preprocess",
    "identify.identification",
    "model.sensitivity",
    "liftoff.liftoff",
    "liftoff.montecarlo",
    "dynamics.modes",
    "dynamics.ladder_mode",
    "dynamics.impulse",
    "diagnose.engine",
]


def _python(code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(PACKAGE_PARENT), env.get("PYTHONPATH")) if p
    )
    return subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
    )


def test_every_name_in_all_resolves():
    assert set(TOUR + ERRORS) <= set(lf.__all__)
    assert len(set(lf.__all__)) == len(lf.__all__)
    for name in lf.__all__:
        assert getattr(lf, name) is not None, name
    assert set(dir(lf)) >= set(lf.__all__)
    with pytest.raises(AttributeError):
        lf.no_such_name  # noqa: B018


def test_functions_are_the_modules_own():
    from ladder_fast.diagnose import diagnose
    from ladder_fast.identify import identify
    from ladder_fast.model.sim import simulate_static

    assert lf.identify is identify and lf.diagnose is diagnose
    assert lf.simulate_static is simulate_static
    assert inspect.isfunction(lf.identify) and inspect.isfunction(lf.diagnose)


def test_identify_and_diagnose_stay_functions_after_a_submodule_import():
    """`ladder_fast.identify` is a sub-package too: importing it must not hide the function."""
    r = _python(
        "import ladder_fast.identify, ladder_fast.diagnose.engine, inspect\n"
        "import ladder_fast as lf\n"
        "print(inspect.isfunction(lf.identify), inspect.isfunction(lf.diagnose))"
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "True"]


def test_import_is_cheap():
    """`import ladder_fast` loads neither the native core nor scipy nor matplotlib."""
    r = _python(
        "import sys, ladder_fast\n"
        "heavy = ['scipy', 'matplotlib', 'ladder_fast._core', 'ladder_fast.identify', "
        "'ladder_fast.diagnose']\n"
        "print([m for m in heavy if m in sys.modules])"
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def _exception_classes() -> dict[str, type]:
    """Every exception class defined in the package's modules, by name."""
    out: dict[str, type] = {}
    for mod in MODULES:
        m = importlib.import_module(f"ladder_fast.{mod}")
        for name, obj in vars(m).items():
            if (
                inspect.isclass(obj)
                and issubclass(obj, BaseException)
                and obj.__module__.startswith("ladder_fast.")
                and obj.__module__ != "ladder_fast._core"
            ):
                out[name] = obj
    return out


def test_every_exception_is_exported_and_a_ladder_error():
    classes = _exception_classes()
    assert set(classes) == set(ERRORS)
    for name, cls in classes.items():
        assert getattr(lf, name) is cls, name
        assert issubclass(cls, lf.LadderError), name
    for name in ERRORS:
        if name not in ("LadderError", "SimulationError", "NativeModuleMissing"):
            assert issubclass(getattr(lf, name), lf.InputError), name
            assert issubclass(getattr(lf, name), ValueError), name
    assert issubclass(lf.SimulationError, RuntimeError)


@pytest.mark.parametrize("name", ERRORS)
def test_exceptions_pickle(name):
    cls = getattr(lf, name)
    err = cls(f"{name}: file x.csv, row 3, col 2: bad")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is cls and str(back) == str(err) and back.args == err.args


def test_ladder_error_catches_bad_input_from_the_reader_and_sim(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,theta\n0,0\n")
    with pytest.raises(lf.LadderError) as info:
        lf.read_recording(bad)
    assert isinstance(info.value, lf.RecordingError) and "bad" in str(info.value)
    vehicle = lf.load_vehicle(lf.bundled_vehicle("alpha"))
    with pytest.raises(lf.LadderError) as info:
        lf.simulate_static(vehicle, [[90, 45, 28, 180]])
    assert isinstance(info.value, lf.InputError)
    with pytest.raises(lf.LadderError):
        lf.simulate_static(vehicle, [[0.0, 0.5, 20.0, 0.0]], p={"kX": 1.0})
    with pytest.raises(lf.LadderError):
        lf.bundled_vehicle("no_such_vehicle")


# ---------------------------------------------------------------------------------------------
# Reproducible: identify's default seed


def _short_sweep(vehicle, tmp_path: Path) -> Path:
    """A coarse synthetic sweep 0 -> 360 -> 0 deg (121 rows, sensor model noise)."""
    from ladder_fast.io.recording import SensorSettings
    from ladder_fast.io.sensors import synthesize_recording

    dt = 3.6
    t = np.arange(0.0, 360.0 + dt / 2, dt)
    deg = np.where(t <= 180.0, 2.0 * t, 360.0 - 2.0 * (t - 180.0))
    n = len(t)
    poses = np.column_stack(
        [np.radians(deg), np.full(n, np.radians(55)), np.full(n, 29.0), np.full(n, 180.0)]
        + [np.zeros(n)]
    )
    y = lf.simulate_static(vehicle, poses, vehicle.nominal_p * 1.1).y
    sensors = SensorSettings.from_vehicle(vehicle.sensors, incl_log_period=dt)
    rec = synthesize_recording("short_sweep", t, poses, y, sensors, rng=1)
    path, _ = write_recording(rec, tmp_path / "short_sweep.csv.gz")
    return path


def test_identify_without_seed_is_reproducible_and_records_it(tmp_path, capsys):
    vehicle = lf.load_vehicle(lf.bundled_vehicle("alpha"))
    path = _short_sweep(vehicle, tmp_path)
    quick = ["--maxiter", "3", "--popsize", "4", "--no-refine", "--quiet"]
    runs = []
    for k in range(2):
        out = tmp_path / f"run{k}.json"
        code = cli.main(["identify", str(path), "--vehicle", "alpha", *quick, "--json", str(out)])
        captured = capsys.readouterr()
        assert code == 0, captured.err
        assert "seed 0" in captured.out
        runs.append(json.loads(out.read_text()))
    assert runs[0]["seed"] == runs[1]["seed"] == 0
    assert runs[0]["p"] == runs[1]["p"]
    assert runs[0]["runs"][0]["params"] == runs[1]["runs"][0]["params"]
    # an explicit seed is recorded as given, and the API's result carries it
    out = tmp_path / "seed7.json"
    args = ["identify", str(path), "--vehicle", "alpha", *quick, "--seed", "7", "--json", str(out)]
    assert cli.main(args) == 0
    assert json.loads(out.read_text())["seed"] == 7
    rec = lf.read_recording(path)
    res = lf.identify(rec, vehicle, seed=None, maxiter=2, popsize=4, refine=False, nm_maxfev=20)
    assert res.seed == 0 and res.to_json()["seed"] == 0


@pytest.mark.parametrize("seed", [-1, 1.5, "0", True])
def test_identify_refuses_a_bad_seed(seed):
    vehicle = lf.load_vehicle(lf.bundled_vehicle("alpha"))
    rec = lf.read_recording(lf.bundled_recording("alpha_sweep_clean"))
    with pytest.raises(lf.IdentificationError, match="seed"):
        lf.identify(rec, vehicle, seed=seed)


# ---------------------------------------------------------------------------------------------
# Honest: diagnose needs readings to test the noise


def _thinned(tmp_path: Path, keep: int) -> Path:
    """The bundled clean sweep with all but `keep` readings of each channel emptied."""
    src = lf.read_recording(lf.bundled_recording("alpha_sweep_clean"))
    data = src.data.copy()
    for ch in (*SENSOR_CHANNELS, "ladder_strain"):
        j = COLUMNS.index(ch)
        have = np.flatnonzero(~np.isnan(data[:, j]))
        data[have[keep:], j] = np.nan
    rec = Recording(
        name=f"thin{keep}",
        vehicle=src.vehicle,
        test=src.test,
        sensors=src.sensors,
        data=data,
        sidecar=dict(src.sidecar, name=f"thin{keep}"),
    )
    path, _ = write_recording(rec, tmp_path / f"thin{keep}.csv.gz")
    return path


@pytest.mark.parametrize("keep", [0, MIN_READINGS - 1])
def test_diagnose_refuses_too_few_readings(tmp_path, capsys, keep):
    path = _thinned(tmp_path, keep)
    vehicle = lf.load_vehicle(lf.bundled_vehicle("alpha"))
    with pytest.raises(lf.InputError) as info:
        lf.diagnose([lf.read_recording(path)], vehicle)
    msg = str(info.value)
    assert f"thin{keep}.csv.gz" in msg
    assert f"{keep} in its best channel" in msg and f"at least {MIN_READINGS}" in msg
    code = cli.main(["diagnose", str(path), "--vehicle", "alpha", "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and f"at least {MIN_READINGS}" in err and "clean" not in err


# ---------------------------------------------------------------------------------------------
# The README's tour is written against the public API and runs as written

README = Path(__file__).resolve().parents[1] / "README.md"


def _readme_tour() -> str:
    text = README.read_text()
    section = text[text.index("## Python API, a quick tour") :]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)[0]


def test_readme_tour_uses_the_public_names():
    code = _readme_tour()
    assert "import ladder_fast as lf" in code and "from ladder_fast" not in code
    used = set(re.findall(r"\blf\.([A-Za-z_]+)", code))
    assert used and used <= set(lf.__all__), used - set(lf.__all__)


def test_readme_tour_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(_readme_tour(), str(README), "exec"), {"__name__": "readme_tour"})
    out = capsys.readouterr().out
    assert "explained [('setup_offset', 'FL'" in out
    assert out.splitlines()[1].startswith("0 {'kL'")  # the seed the identification used
