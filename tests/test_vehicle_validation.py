"""Vehicle files: physically impossible vehicles and unknown keys are refused, naming file and key;
the reference vehicle and every vehicle the tests generate still load."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
from effects_injector import variant_vehicle
from ladder_fast import _core
from ladder_fast.errors import InputError, LadderError, VehicleError
from ladder_fast.model import sim


@pytest.fixture(scope="module")
def alpha_text(shared_dir: Path) -> str:
    return (shared_dir / "vehicles" / "alpha.toml").read_text()


def _edit(text: str, header: str, k: int, old: str, new: str) -> str:
    """Replace the first `old` after the k-th occurrence (0-based) of `header`."""
    at = 0
    for _ in range(k + 1):
        at = text.index(header, at) + len(header)
    pos = text.index(old, at)
    return text[:pos] + new + text[pos + len(old) :]


OB, WB, CB = "[[outrigger]]", "[[wheel]]", "[[chassis.body]]"

# (id, edit of alpha.toml, key named, words of the message)
BAD_VEHICLES = [
    (
        "inertia_negative_eigenvalue",
        lambda a: _edit(
            a,
            CB,
            1,
            "[[260.0, 0.0, 0.0], [0.0, 300.0, 0.0]",
            "[[260.0, 400.0, 0.0], [400.0, 300.0, 0.0]",
        ),
        "chassis.body[1].inertia",
        ["positive definite", "B2", "eigenvalues", "-"],
    ),
    (
        "inertia_zero_eigenvalue",
        lambda a: _edit(
            a,
            CB,
            0,
            "[[4200.0, 0.0, 0.0], [0.0, 3600.0, 0.0]",
            "[[3600.0, 3600.0, 0.0], [3600.0, 3600.0, 0.0]",
        ),
        "chassis.body[0].inertia",
        ["positive definite", "B1"],
    ),
    (
        "leg_1e-9_m",
        lambda a: _edit(a, OB, 0, "length = 2.3", "length = 1e-9"),
        "outrigger[0].length",
        ["at least 0.001 m"],
    ),
    (
        "leg_ends_on_wheel_point",
        # The RR leg moved to body B1, its pivot 1 mm above the RR tyre's contact point and
        # pointing straight down with a 1 mm leg: its foot lands on the tyre's point.
        lambda a: _edit(
            _edit(a, OB, 0, "body = 2", "body = 1"),
            OB,
            0,
            "pivot = [-0.25, -0.5, -0.35]\nlength = 2.3\nbeta0_deg = 32.0\n"
            "mass = 320.0\ncom_along = 1.035",
            "pivot = [-0.35, -0.95, -0.549]\nlength = 0.001\nbeta0_deg = 90.0\n"
            "mass = 320.0\ncom_along = 0.0005",
        ),
        "outrigger[0]",
        ["wheel RR", "contact point"],
    ),
    (
        "leg_com_beyond_leg",
        lambda a: _edit(a, OB, 2, "com_along = 1.035", "com_along = 2.5"),
        "outrigger[2].com_along",
        ["on the leg", "2.3"],
    ),
    (
        "body_com_outside_body",
        lambda a: _edit(a, CB, 1, "com = [0.0, 0.0, 0.0]", "com = [0.9, 0.0, 0.0]"),
        "chassis.body[1].com",
        ["within body B2", "0.7"],
    ),
    (
        "body_com_far_up",
        lambda a: _edit(a, CB, 3, "com = [0.0, 0.0, 0.2]", "com = [0.0, 0.0, 40.0]"),
        "chassis.body[3].com",
        ["B4", "z = 40"],
    ),
    (
        "beta0_1e300",
        lambda a: _edit(a, OB, 1, "beta0_deg = 32.0", "beta0_deg = 1e300"),
        "outrigger[1].beta0_deg",
        ["-90 .. 90 deg"],
    ),
    (
        "beta0_91",
        lambda a: _edit(a, OB, 3, "beta0_deg = 32.0", "beta0_deg = -91.0"),
        "outrigger[3].beta0_deg",
        ["-90 .. 90 deg", "-91"],
    ),
    (
        "elevation_max_120",
        lambda a: a.replace("elevation_max_deg = 75.0", "elevation_max_deg = 120.0"),
        "ladder.elevation_max_deg",
        ["-90 .. 90 deg"],
    ),
    (
        "elevation_min_nan",
        lambda a: a.replace("elevation_min_deg = -15.0", "elevation_min_deg = nan"),
        "ladder.elevation_min_deg",
        ["finite"],
    ),
    (
        "mass_inf",
        lambda a: _edit(a, CB, 2, "mass = 1400.0", "mass = inf"),
        "chassis.body[2].mass",
        ["finite"],
    ),
    (
        "unknown_key_kWr",
        lambda a: a.replace("kWR = 1.0e6 ", "kWR = 1.0e6\nkWr = 2.0e6"),
        "stiffness.kWr",
        ["unknown key", "[stiffness]", "did you mean `kWR`?"],
    ),
    (
        "unknown_key_in_outrigger",
        lambda a: _edit(a, OB, 2, "mass = 320.0", "mass = 320.0\ncom_alng = 1.0"),
        "outrigger[2].com_alng",
        ["unknown key", "did you mean `com_along`?"],
    ),
    (
        "unknown_section",
        lambda a: a.replace("[sensors]", "[sensor]\nx = 1\n[sensors]"),
        "sensor",
        ["unknown key", "top level", "did you mean `sensors`?"],
    ),
    (
        "unknown_key_far_from_any",
        lambda a: a.replace("dWF = 1.0e4", "dWF = 1.0e4\nfrobnicate = 3"),
        "damping.frobnicate",
        ["unknown key", "known keys: dL, dG, dWR, dWF"],
    ),
]


@pytest.mark.parametrize(
    "edit, key, words", [c[1:] for c in BAD_VEHICLES], ids=[c[0] for c in BAD_VEHICLES]
)
def test_impossible_vehicle_refused(alpha_text, edit, key, words):
    text = edit(alpha_text)
    assert text != alpha_text
    with pytest.raises(VehicleError) as info:
        _core.Vehicle.from_toml_str(text, "bad.toml")
    msg = str(info.value)
    assert msg.startswith(f"bad.toml: {key} "), msg
    for w in words:
        assert w in msg, msg
    # One hierarchy: a vehicle error is bad input and a LadderError, and it pickles.
    assert isinstance(info.value, InputError) and isinstance(info.value, LadderError)
    again = pickle.loads(pickle.dumps(info.value))
    assert type(again) is VehicleError and str(again) == msg


def test_impossible_vehicle_file_names_the_path(tmp_path, alpha_text):
    path = tmp_path / "beta0.toml"
    path.write_text(alpha_text.replace("beta0_deg = 32.0", "beta0_deg = 1e300", 1))
    with pytest.raises(VehicleError, match=rf"^{path}: outrigger\[0\]\.beta0_deg "):
        sim.load_vehicle(path)


def test_reference_and_generated_vehicles_load(shared_dir, tmp_path):
    alpha = sim.load_vehicle(shared_dir / "vehicles" / "alpha.toml")
    np.testing.assert_array_equal(
        alpha.nominal_p, [2.0e7, 1.0e8, 3.2e7, 2.1e7, 9.0e5, 4.8e7, 2.9e7, 1.5e6, 1.0e6, 4.0e6]
    )
    base = shared_dir / "vehicles" / "alpha.toml"
    # The vehicles tests/test_diagnose_generated.py and the benches generate.
    beta = sim.load_vehicle(variant_vehicle(base, tmp_path, "beta"))
    wide = sim.load_vehicle(
        variant_vehicle(
            base,
            tmp_path,
            "wide_track",
            length_factor=1.0,
            mass_factor=1.05,
            outrigger_length=2.4,
            pivot_y_factor=1.0,
            track_factor=1.15,
            preload_factor=1.1,
            h="0.45",
        )
    )
    # Their geometry really differs from alpha's (the variant was applied, then validated).
    assert beta.contact_points()[0, 1] < alpha.contact_points()[0, 1]
    assert wide.contact_points()[4, 1] == pytest.approx(1.15 * alpha.contact_points()[4, 1])
