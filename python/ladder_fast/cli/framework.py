"""The framework of the `ladder-fast` command line, shared by every command module: exit codes,
the parser classes and common options, the Context a command runs in (progress, summary), the
Command record, the mapping of errors to exit codes, and the input helpers (recordings, poses,
--params, the vehicle). It imports no command; `app` puts the commands together."""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any, NoReturn, TextIO

import numpy as np

from ..errors import InputError, NativeModuleMissing
from ..io.io_safe import atomic_write, clip, protect, read_json
from ..io.recording import Recording, read_recording, recording_paths
from ..io.vehicles import bundled_recording, find_vehicle, list_bundled
from ..names import PARAM_NAMES

if TYPE_CHECKING:
    from ..model.sim import Vehicle

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_OK",
    "MAX_WORKERS",
    "PROG",
    "Command",
    "Context",
    "HelpFormatter",
    "InputError",
    "Parser",
    "Progress",
    "check_numbers",
    "check_payload_holds",
    "check_writable_file",
    "common_options",
    "fail",
    "import_sim",
    "input_paths",
    "is_bad_input",
    "is_bundled_arg",
    "parse_angle_list",
    "is_simulation_failure",
    "join_negative_values",
    "jsonable",
    "load_params_file",
    "load_recording_arg",
    "load_vehicle",
    "vehicle_for_recordings",
    "make_dir",
    "one_line",
    "params_vector",
    "parse_pose",
    "recording_family",
    "resolve_recording_arg",
    "write_text",
]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2

PROG = "ladder-fast"


class Parser(argparse.ArgumentParser):
    """An argparse parser whose usage errors become one line (exit 2), never a usage dump."""

    def error(self, message: str) -> NoReturn:
        raise InputError(f"{self.prog}: error: {message} (see {self.prog} --help)")


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=32, width=100)


# ---------------------------------------------------------------------------------------------
# Commands and their context


@dataclass
class Context:
    """What a command gets: its parsed arguments, the random generator, progress and output."""

    command: str
    args: argparse.Namespace
    rng: np.random.Generator
    workers: int
    summary: TextIO
    started: float

    def say(self, text: str = "") -> None:
        """A line of the human summary: collected, and printed when the command has written
        its files (stdout; stderr when --json - takes stdout)."""
        print(text, file=self.summary)

    def progress(self, total: int | None = None, desc: str = "", unit: str = "it") -> Progress:
        """A progress bar on stderr for work over about a second, only on a terminal and without
        --quiet. Use as a context manager; `update()` per step, `stage(text)` to say what runs."""
        from tqdm import tqdm

        enabled = not self.args.quiet and sys.stderr.isatty()
        bar = tqdm(
            total=total,
            desc=desc,
            unit=unit,
            file=sys.stderr,
            disable=not enabled,
            delay=_PROGRESS_DELAY,
            leave=False,
        )
        return Progress(bar, enabled)


_PROGRESS_DELAY = 1.0  # s: shorter work shows no bar


class Progress:
    """A tqdm bar that keeps its clock running while one long call (the Rust core) blocks."""

    def __init__(self, bar: Any, enabled: bool) -> None:
        self.bar = bar
        self._enabled = enabled
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._start = time.monotonic()

    def __enter__(self) -> Progress:
        if self._enabled:
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        self.bar.close()

    def _tick(self) -> None:
        while not self._stop.wait(0.5):
            if time.monotonic() - self._start >= _PROGRESS_DELAY:
                self.bar.refresh()

    def update(self, n: int = 1) -> None:
        self.bar.update(n)

    def stage(self, text: str) -> None:
        self.bar.set_postfix_str(text, refresh=False)


@dataclass(frozen=True)
class Command:
    """A subcommand: `add_arguments(parser)` adds its options, `run(ctx)` returns its JSON dict
    (with key "vehicle" set to the vehicle's name; command, version and wall_s are added)."""

    name: str
    help: str
    description: str
    epilog: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[Context], dict[str, Any]]


def common_options() -> Parser:
    common = Parser(add_help=False)
    g = common.add_argument_group("common options")
    g.add_argument(
        "--vehicle",
        metavar="PATH",
        help="vehicle file (TOML) or a vehicle name; default: the recording's sidecar 'vehicle', "
        "looked for as NAME.toml beside the recording, in ../vehicles/, then among the bundled "
        "vehicles",
    )
    g.add_argument(
        "--json", metavar="PATH", help="write the result as one JSON object to PATH ('-': stdout)"
    )
    g.add_argument("--plots", metavar="DIR", help="write PNG figures into DIR (created if needed)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")
    g.add_argument(
        "--seed",
        type=_seed,
        metavar="N",
        help="seed for every random choice (reproducible runs), an integer 0 .. 2**64-1",
    )
    g.add_argument(
        "--workers", type=int, metavar="N", help=f"number of cores to use (default: all; at most "
        f"{MAX_WORKERS})",
    )  # fmt: skip
    return common


#: Largest --workers (threads of the Rust pool; more than this is a typo, not a machine).
MAX_WORKERS = 1024
_MAX_SEED = 2**64 - 1
# Integer options beyond 64 bits cannot reach numpy or the core: refused naming the option.
_MAX_INT_OPTION = 2**63 - 1


def _seed(text: str) -> int:
    """--seed: an integer 0 .. 2**64-1 (what numpy's generators and the core take)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {clip(text, 40)!r}") from None
    if not 0 <= value <= _MAX_SEED:
        raise argparse.ArgumentTypeError(f"{clip(text, 40)}: must be within 0 .. 2**64-1")
    return value


_NEGATIVE_LIST = re.compile(r"-\.?\d[\d.,eE+-]*")


def join_negative_values(argv: list[str]) -> list[str]:
    """'--pose -90,45,20,0' -> '--pose=-90,45,20,0': argparse takes '-90,...' for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        nxt = argv[i + 1] if i + 1 < len(argv) else None
        if arg.startswith("--") and "=" not in arg and nxt and _NEGATIVE_LIST.fullmatch(nxt):
            out.append(f"{arg}={nxt}")
            i += 2
            continue
        out.append(arg)
        i += 1
    return out


def is_bad_input(exc: BaseException) -> bool:
    """Bad input: a ValueError subclass of this package (recording, vehicle, core input errors)."""
    return isinstance(exc, ValueError) and type(exc).__module__.startswith("ladder_fast")


def is_simulation_failure(exc: BaseException) -> bool:
    """The core could not solve (e.g. no static equilibrium: the vehicle would tip over)."""
    return isinstance(exc, RuntimeError) and type(exc).__module__.startswith("ladder_fast")


def one_line(text: str) -> str:
    return "; ".join(part.strip() for part in text.strip().splitlines() if part.strip())


def fail(exc: BaseException, code: int) -> int:
    if os.environ.get("LADDER_FAST_DEBUG"):
        traceback.print_exc()
    message = one_line(str(exc)) or type(exc).__name__
    prefix = f"{PROG}: " if not message.startswith(PROG) else ""
    kind = "error" if code == EXIT_BAD_INPUT else "internal error"
    print(clip(f"{prefix}{kind}: {message}" if prefix else message), file=sys.stderr)
    return code


def check_numbers(args: argparse.Namespace) -> None:
    """Every numeric option finite and within 64 bits (a float option given 1e400 reads as inf,
    an integer one 10**400 reaches numpy as an OverflowError)."""
    for dest, value in vars(args).items():
        option = "--" + dest.replace("_", "-")
        if isinstance(value, bool):
            continue
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError(f"{option} {value}: must be a finite number")
        if isinstance(value, int) and abs(value) > _MAX_INT_OPTION and dest != "seed":
            raise InputError(f"{option} {clip(str(value), 30)}: too large (at most 2**63-1)")


#: Options (argparse dests) that name input files of a command.
_INPUT_OPTIONS = ("recording", "recordings", "params", "bounds", "spread", "vehicle", "maneuver")


def input_paths(args: argparse.Namespace) -> list[Path]:
    """The existing input files named on the command line: recordings (with the CSV and the
    sidecar of each, whichever was given), --params, --bounds, --spread, --vehicle."""
    out: list[Path] = []
    for dest in _INPUT_OPTIONS:
        value = getattr(args, dest, None)
        for arg in value if isinstance(value, list) else [value]:
            if not isinstance(arg, str) or not arg or arg == "-":
                continue
            if dest in ("recording", "recordings"):
                out += recording_family(resolve_recording_arg(arg))
            elif Path(arg).is_file():
                out.append(Path(arg))
    return out


def recording_family(path: Path) -> list[Path]:
    """The files of the recording `path` names that exist: NAME.csv, NAME.csv.gz, NAME.json."""
    try:
        csv_path, json_path = recording_paths(path)
    except InputError:
        return [path] if path.is_file() else []
    stem = json_path.with_suffix("")
    siblings = [csv_path, json_path]
    siblings += [stem.with_name(stem.name + ext) for ext in (".csv", ".csv.gz")]
    return [p for p in dict.fromkeys(siblings) if p.is_file()]


def jsonable(obj: Any) -> Any:
    """Plain JSON values: numpy to Python, NaN and inf to null, paths to strings."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ---------------------------------------------------------------------------------------------
# Input helpers shared by the commands


def check_writable_file(p: Path, option: str) -> None:
    if p.is_dir():
        raise InputError(f"{option} {p}: is a directory, expected a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{option} {p}: folder {parent} does not exist")


def make_dir(p: Path, option: str) -> None:
    if p.exists() and not p.is_dir():
        raise InputError(f"{option} {p}: exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(
            f"{option} {p}: cannot create the folder ({exc.strerror or exc})"
        ) from None


def write_text(p: Path, text: str, option: str) -> None:
    """Write a file atomically (temporary name beside it, then a rename); never over an input."""
    atomic_write(p, text, option)


def is_bundled_arg(arg: str) -> bool:
    """Whether a recording argument names a bundled recording (no file of that name here)."""
    return resolve_recording_arg(arg) != Path(arg)


def resolve_recording_arg(arg: str) -> Path:
    """A recording argument as a path: a file path, or the name of a bundled recording."""
    p = Path(arg)
    if p.exists() or p.with_name(p.name + ".json").exists():
        return p
    if p.name == arg and arg in list_bundled():
        return bundled_recording(arg)
    return p  # read_recording names what is missing


def load_recording_arg(arg: str) -> Recording:
    """Read a recording given on the command line (path or bundled name)."""
    p = resolve_recording_arg(arg)
    if not p.exists() and not p.with_name(p.name + ".json").exists():
        raise InputError(
            f"{p}: no such recording (give NAME.csv, NAME.csv.gz or NAME.json, or a bundled "
            f"name: {', '.join(list_bundled())})"
        )
    for f in recording_family(p):
        protect(f)
    return read_recording(p)


def parse_pose(text: str) -> tuple[float, float, float, float]:
    """--pose THETA_DEG,ALPHA_DEG,L,PAYLOAD -> (theta rad, alpha rad, L m, payload kg)."""
    parts = [s.strip() for s in text.split(",")]
    usage = "expected THETA_DEG,ALPHA_DEG,L,PAYLOAD, e.g. 90,45,20,0"
    if len(parts) != 4:
        raise InputError(f"--pose {text!r}: {usage} (4 numbers, got {len(parts)})")
    values = []
    for label, s in zip(("THETA_DEG", "ALPHA_DEG", "L", "PAYLOAD"), parts, strict=True):
        try:
            v = float(s)
        except ValueError:
            raise InputError(f"--pose {text!r}: {label} {s!r} is not a number; {usage}") from None
        if not math.isfinite(v):
            raise InputError(f"--pose {text!r}: {label} must be finite, got {s!r}")
        values.append(v)
    theta_deg, alpha_deg, length, payload = values
    if not -90.0 <= alpha_deg <= 90.0:
        raise InputError(f"--pose {text!r}: ALPHA_DEG {alpha_deg:g} must be within -90..90 deg")
    if length <= 0:
        raise InputError(f"--pose {text!r}: L {length:g} m must be > 0")
    if payload < 0:
        raise InputError(f"--pose {text!r}: PAYLOAD {payload:g} kg must be >= 0")
    return math.radians(theta_deg), math.radians(alpha_deg), length, payload


def load_params_file(path: str | os.PathLike[str]) -> dict[str, float]:
    """Stiffness parameters from --params: {"p": {name: value}} (identify's JSON), {"p": [10]},
    or a flat {name: value}. A subset is allowed (the rest keeps the vehicle's nominal values).
    Raises InputError naming the file and key."""
    p = Path(path)
    obj = read_json(p)
    expected = ", ".join(PARAM_NAMES)
    if not isinstance(obj, dict):
        raise InputError(f"{p}: expected a JSON object with key 'p' (as written by identify)")
    if "p" in obj:
        values, prefix = obj["p"], "p."
    elif obj and set(obj) <= set(PARAM_NAMES):
        values, prefix = obj, ""
    else:
        raise InputError(
            f'{p}: key \'p\' is missing (expected {{"p": {{"kL": ..., ...}}}} with names '
            f"{expected})"
        )
    if isinstance(values, list):
        if len(values) != len(PARAM_NAMES):
            raise InputError(
                f"{p}: key 'p' is a list of {len(values)} values, expected {len(PARAM_NAMES)} "
                f"({expected}) or an object by name"
            )
        values = dict(zip(PARAM_NAMES, values, strict=True))
    if not isinstance(values, dict):
        raise InputError(f"{p}: key 'p' must be an object {{name: value}} ({expected})")
    if not values:
        raise InputError(f"{p}: key 'p' holds no parameters (names: {expected})")
    out: dict[str, float] = {}
    for name, value in values.items():
        key = f"{prefix}{name}"
        if name not in PARAM_NAMES:
            raise InputError(f"{p}: key '{key}': unknown parameter (expected one of {expected})")
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{p}: key '{key}': expected a number, got {clip(repr(value), 40)}")
        if not math.isfinite(value) or value <= 0:
            raise InputError(f"{p}: key '{key}': a stiffness must be finite and > 0, got {value!r}")
        out[name] = float(value)
    return out


def import_sim() -> ModuleType:
    """The simulator module (imported lazily: reading and checking input needs no native code)."""
    try:
        from ..model import sim
    except ImportError as exc:
        raise NativeModuleMissing(
            f"{PROG}: internal error: the simulator is not available ({exc}); build the native "
            "module with 'maturin develop' or install the package with 'pip install .'"
        ) from exc
    return sim


def load_vehicle(sim: ModuleType, path: Path) -> Vehicle:
    """sim.load_vehicle, with any complaint about the file reported as bad input naming it."""
    protect(path)
    try:
        vehicle: Vehicle = sim.load_vehicle(path)
        return vehicle
    except (ValueError, OSError, KeyError, TypeError) as exc:
        message = one_line(str(exc))
        if str(path) not in message and path.name not in message:
            message = f"{path}: {message}"
        raise InputError(message) from None


def vehicle_for_recordings(ctx: Context, recs: list[Recording]) -> tuple[Vehicle, Path]:
    """The vehicle of recordings (--vehicle, else the one their sidecars name; recordings that
    name different vehicles need --vehicle), loaded, and its file."""
    args = ctx.args
    if args.vehicle is None:
        names = sorted({r.vehicle for r in recs})
        if len(names) > 1:
            raise InputError(
                f"the recordings name different vehicles ({', '.join(names)}): give --vehicle"
            )
    first = recs[0]
    path = find_vehicle(
        args.vehicle,
        name=first.vehicle,
        recording_path=first.path,
        source=f"{first.sidecar_path} key 'vehicle'",
    )
    sim = import_sim()
    return load_vehicle(sim, path), path


def params_vector(vehicle: Vehicle, overrides: dict[str, float]) -> np.ndarray:
    """The vehicle's nominal p (10) with the given values put in by name."""
    p = np.array(vehicle.nominal_p, dtype=np.float64).copy()
    for name, value in overrides.items():
        p[PARAM_NAMES.index(name)] = value
    return p


#: The most swing angles one option takes: a half-degree grid over a full turn.
_MAX_ANGLES = 721


def parse_angle_list(text: str, option: str = "--theta-deg") -> list[float]:
    """'90,120,150' or 'START:STOP:STEP' (STOP excluded) -> degrees."""
    text = text.strip()
    parts: list[float] = []
    try:
        if ":" in text:
            parts = [float(x) for x in text.split(":")]
            if len(parts) != 3 or not parts[2] > 0 or not parts[1] > parts[0]:
                raise ValueError
        else:
            values = [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise InputError(
            f"{option} {text!r}: expected a list of degrees (90,120,150) or START:STOP:STEP "
            "with STOP > START and STEP > 0"
        ) from None
    if parts:
        count = (parts[1] - parts[0]) / parts[2]  # before allocating: 0:1e12:1 is no list
        if not count <= _MAX_ANGLES:
            raise InputError(f"{option} {clip(text, 40)!r}: about {count:.3g} angles; at most "
                             f"{_MAX_ANGLES}")  # fmt: skip
        values = list(np.arange(parts[0], parts[1] - 1e-9, parts[2]))
    if not values or not all(math.isfinite(v) for v in values):
        raise InputError(f"{option} {text!r}: give at least one finite angle")
    if len(values) > _MAX_ANGLES:
        raise InputError(f"{option} {text!r}: {len(values)} angles; at most {_MAX_ANGLES}")
    return [float(v) for v in values]


def check_payload_holds(
    sim: ModuleType,
    vehicle: Vehicle,
    vehicle_path: Path,
    thetas: list[float],
    alpha_deg: float,
    payload: float,
    p: np.ndarray,
) -> None:
    """--payload within what the vehicle can carry (liftoff.first_tipping_angle: with nominal
    inputs the chassis must stand at the shortest ladder length at every angle). `sim` is the
    native-checked model module of the caller (import_sim)."""
    from ..liftoff.liftoff import first_tipping_angle

    th = first_tipping_angle(vehicle, thetas, alpha_deg, payload, p)
    if th is not None:
        length_min = float(vehicle.ladder["length_min"])
        raise InputError(
            f"--payload {payload:g} kg: more than vehicle {vehicle.name} ({vehicle_path}) "
            f"carries: no static equilibrium (it tips over) at theta {th:g} deg, alpha "
            f"{alpha_deg:g} deg, even at the shortest ladder length {length_min:g} m"
        )
