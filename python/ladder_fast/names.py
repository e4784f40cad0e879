"""The model's vocabulary, defined once: the stiffness parameters, coordinates and outputs
(MODEL.md), the four corners, the sensor channels, and the layout of the core's extension vector
e and joint array (docs/CONTRACT.md). Pure Python (no native code), so that reading and checking
input needs nothing else; tests/test_architecture.py checks it against the core's own lists,
which the generator emits from its model (rust/ladder-eom/generator/model.py)."""

from __future__ import annotations

__all__ = [
    "CORNERS",
    "EXT_LAYOUT",
    "INCL_CHANNELS",
    "JOINT_LAYOUT",
    "JOINT_PARAM_NAMES",
    "NE",
    "NJ",
    "N_OUTRIGGER_CHANNELS",
    "N_SCALE_CHANNELS",
    "OUTRIGGERS",
    "OUTRIGGER_CHANNELS",
    "PARAM_NAMES",
    "Q_NAMES",
    "SCALE_CHANNELS",
    "SENSOR_CHANNELS",
    "STRAIN_COLUMN",
    "TYRE_CHANNELS",
    "WHEELS",
    "Y_NAMES",
]

#: The stiffness parameters p in MODEL.md order (eq. 45); the names of every JSON file.
PARAM_NAMES: tuple[str, ...] = ("kL", "kG", "kT1", "kT2", "kT3", "kB1", "kB2", "kB3", "kWR", "kWF")

#: The four corners, rear right to front left: the order of every per-outrigger and per-wheel
#: array (contact flags, ground heights, factors, events).
CORNERS: tuple[str, ...] = ("RR", "RL", "FR", "FL")
#: The outriggers and the wheels are named by their corner.
OUTRIGGERS = CORNERS
WHEELS = CORNERS

#: The 13 generalised coordinates q (m and rad).
Q_NAMES: tuple[str, ...] = (
    *(f"dbeta_{c}" for c in CORNERS),
    "phi1",
    "phi2",
    "phi3",
    "phi4",
    "psi1",
    "psi2",
    "psi3",
    "psi4",
    "z1",
)

#: Sensor channels: outrigger and tyre scales (N), inclinometers (rad), the ladder's strain gauge.
OUTRIGGER_CHANNELS: tuple[str, ...] = tuple(f"FO_{c}" for c in CORNERS)
TYRE_CHANNELS: tuple[str, ...] = tuple(f"FW_{c}" for c in CORNERS)
SCALE_CHANNELS = OUTRIGGER_CHANNELS + TYRE_CHANNELS
INCL_CHANNELS: tuple[str, ...] = ("phi1", "phi2", "phi3", "phi4", "psi1", "psi2", "psi3", "psi4")
#: The 16 sensor channels, in the order of the model outputs y (MODEL.md sec. 5).
SENSOR_CHANNELS = SCALE_CHANNELS + INCL_CHANNELS
Y_NAMES = SENSOR_CHANNELS
STRAIN_COLUMN = "ladder_strain"
#: y[:, :4] are the outrigger scales (they read the plate weight too), y[:, :8] all scales.
N_OUTRIGGER_CHANNELS = len(OUTRIGGER_CHANNELS)
N_SCALE_CHANNELS = len(SCALE_CHANNELS)

#: Where each field of `sim.Extensions` sits in the core's extension vector e (the columns of
#: dy_de), docs/CONTRACT.md: four values per corner each.
EXT_LAYOUT: dict[str, slice] = {
    "ground_outrigger": slice(0, 4),
    "ground_wheel": slice(4, 8),
    "kG_factor": slice(8, 12),
    "joint_k3": slice(12, 16),
    "tyre_k3": slice(16, 20),
    "hinge_factor": slice(20, 24),
    "tyre_factor": slice(24, 28),
    "hinge_damping_factor": slice(28, 32),
    "ground_damping_factor": slice(32, 36),
    "tyre_damping_factor": slice(36, 40),
}
NE = 40
#: Where each joint field of `sim.Extensions` sits in the core's joint array (columns of dy_dj).
JOINT_LAYOUT: dict[str, slice] = {
    "friction_torque": slice(0, 4),
    "stick_stiffness": slice(4, 5),
    "play": slice(5, 9),
}
NJ = 9
JOINT_PARAM_NAMES: tuple[str, ...] = (
    *(f"friction_torque_{c}" for c in CORNERS),
    "stick_stiffness",
    *(f"play_{c}" for c in CORNERS),
)
