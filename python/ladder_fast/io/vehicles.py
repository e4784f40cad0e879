"""Find vehicle files (INTERFACE.md search order) and the data bundled with the package."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import InputError

__all__ = [
    "DATA_DIR",
    "VehicleNotFoundError",
    "bundled_recording",
    "bundled_vehicle",
    "find_vehicle",
    "list_bundled",
    "list_bundled_vehicles",
    "vehicle_search_path",
]

#: Package data: `vehicles/NAME.toml` and `recordings/NAME.csv.gz` + `NAME.json`.
DATA_DIR = Path(__file__).resolve().parent.parent / "data"
_VEHICLES = DATA_DIR / "vehicles"
_RECORDINGS = DATA_DIR / "recordings"


class VehicleNotFoundError(InputError):
    """No vehicle file where one was looked for; the message lists every place searched."""


def list_bundled_vehicles() -> list[str]:
    """Names of the vehicle files shipped with the package."""
    return sorted(p.stem for p in _VEHICLES.glob("*.toml"))


def bundled_vehicle(name: str) -> Path:
    """Path of a bundled vehicle file by name (e.g. "alpha")."""
    p = _VEHICLES / f"{name}.toml"
    if not _is_plain_name(name) or not p.is_file():
        raise VehicleNotFoundError(
            f"no bundled vehicle {name!r} (bundled: {', '.join(list_bundled_vehicles()) or 'none'})"
        )
    return p


def list_bundled() -> list[str]:
    """Names of the recordings shipped with the package."""
    return sorted(p.stem for p in _RECORDINGS.glob("*.json"))


def bundled_recording(name: str) -> Path:
    """Path of a bundled recording's data file (NAME.csv.gz) by name, e.g. "alpha_sweep_clean".

    `read_recording` and every CLI command accept this path (its sidecar sits beside it).
    """
    if _is_plain_name(name):
        for ext in (".csv.gz", ".csv"):
            p = _RECORDINGS / f"{name}{ext}"
            if p.is_file() and (_RECORDINGS / f"{name}.json").is_file():
                return p
    raise ValueError(f"no bundled recording {name!r} (bundled: {', '.join(list_bundled())})")


def _is_plain_name(name: str) -> bool:
    return bool(name) and name not in (".", "..") and "/" not in name and os.sep not in name


def vehicle_search_path(
    name: str, recording_path: str | os.PathLike[str] | None = None
) -> list[Path]:
    """Where a vehicle named `name` is looked for, in order (INTERFACE.md).

    Beside the recording (NAME.toml in its folder, then in ../vehicles/), then the vehicles
    bundled with the package.
    """
    places: list[Path] = []
    if recording_path is not None:
        folder = Path(recording_path).resolve().parent
        places += [folder / f"{name}.toml", folder.parent / "vehicles" / f"{name}.toml"]
    places.append(_VEHICLES / f"{name}.toml")
    unique: list[Path] = []
    for p in places:
        if p not in unique:
            unique.append(p)
    return unique


def find_vehicle(
    vehicle: str | os.PathLike[str] | None = None,
    *,
    name: str | None = None,
    recording_path: str | os.PathLike[str] | None = None,
    source: str = "",
) -> Path:
    """The vehicle file to use.

    `vehicle` is what the user gave (`--vehicle`): a path to a TOML file, or a bare name such as
    "alpha" that is searched like a sidecar's name. Without it, `name` (the sidecar's `vehicle`)
    is searched beside `recording_path` and then among the bundled vehicles. `source` says where
    the name came from, for the error message (e.g. "alpha_sweep_clean.json key 'vehicle'").
    Raises `VehicleNotFoundError` naming what was searched.
    """
    if vehicle is not None:
        given = str(vehicle)
        p = Path(given)
        looks_like_path = p.suffix == ".toml" or "/" in given or os.sep in given or p.exists()
        if looks_like_path:
            if p.is_file():
                return p
            what = "is a directory" if p.is_dir() else "no such file"
            raise VehicleNotFoundError(f"--vehicle {given}: {what}")
        name, source = given, "--vehicle"
    if name is None:
        raise VehicleNotFoundError("no vehicle given: use --vehicle PATH (or a recording)")
    origin = f" (from {source})" if source else ""
    if not _is_plain_name(name):
        raise VehicleNotFoundError(
            f"vehicle name {name!r}{origin} must be a plain name, not a path"
        )
    places = vehicle_search_path(name, recording_path)
    for p in places:
        if p.is_file():
            return p
    raise VehicleNotFoundError(
        f"vehicle {name!r}{origin} not found; searched: {', '.join(str(p) for p in places)}"
    )
