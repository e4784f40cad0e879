"""The `ladder-fast` command line: subcommands, common options, exit codes, JSON and progress."""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import re
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from . import recording
from .errors import InputError, NativeModuleMissing
from .io_safe import atomic_write, check_not_input, clip, guard_inputs, protect, read_json
from .recording import SENSOR_CHANNELS, Recording, read_recording, recording_paths
from .vehicles import bundled_recording, find_vehicle, list_bundled

__all__ = [
    "COMMANDS",
    "EXIT_BAD_INPUT",
    "EXIT_INTERNAL",
    "EXIT_OK",
    "Command",
    "Context",
    "InputError",
    "load_params_file",
    "main",
    "parse_pose",
    "register",
]

EXIT_OK = 0
EXIT_INTERNAL = 1
EXIT_BAD_INPUT = 2

#: The stiffness parameters p in MODEL.md order (eq. 45); the names of every JSON file.
PARAM_NAMES = ("kL", "kG", "kT1", "kT2", "kT3", "kB1", "kB2", "kB3", "kWR", "kWF")
OUTRIGGERS = ("RR", "RL", "FR", "FL")
PROG = "ladder-fast"


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose usage errors become one line (exit 2), never a usage dump."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise InputError(f"{self.prog}: error: {message} (see {self.prog} --help)")


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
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

    def progress(self, total: int | None = None, desc: str = "", unit: str = "it") -> _Progress:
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
        return _Progress(bar, enabled)


_PROGRESS_DELAY = 1.0  # s: shorter work shows no bar


class _Progress:
    """A tqdm bar that keeps its clock running while one long call (the Rust core) blocks."""

    def __init__(self, bar: Any, enabled: bool) -> None:
        self.bar = bar
        self._enabled = enabled
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._start = time.monotonic()

    def __enter__(self) -> _Progress:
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
    run: Callable[[Context], dict]


COMMANDS: dict[str, Command] = {}


def register(command: Command) -> Command:
    """Add a subcommand to `ladder-fast`."""
    COMMANDS[command.name] = command
    return command


def _common_options() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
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


def build_parser() -> argparse.ArgumentParser:
    """The `ladder-fast` parser with every registered subcommand."""
    parser = _Parser(
        prog=PROG,
        formatter_class=_HelpFormatter,
        description="Simulate a turntable-ladder chassis (Rust core), compare it with recordings.",
        epilog=(
            "Run 'ladder-fast COMMAND --help' for a command's options and examples.\n"
            "Exit codes: 0 success, 2 bad input (one line on stderr naming file, row, column or "
            "key), 1 internal error.\nA closed stdout (e.g. '| head -1') is no error: every file "
            "is written before the summary goes to stdout,\nand the exit code stays 0.\n"
            "Outputs never go into the current folder unasked: only to the paths given (--out, "
            "--json, --plots),\nor beside the input recording; no output may replace an input.\n"
            f"Recordings: at most {recording.MAX_CSV_BYTES // 2**20} MiB of CSV text (after gzip), "
            f"{recording.MAX_ROWS:,} rows and a span of {recording.MAX_DURATION_S:g} s.\n"
            f"Bundled recordings (give the name instead of a path): {', '.join(list_bundled())}"
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {package_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    common = _common_options()
    for command in COMMANDS.values():
        p = sub.add_parser(
            command.name,
            help=command.help,
            description=command.description,
            epilog=command.epilog,
            parents=[common],
            formatter_class=_HelpFormatter,
        )
        command.add_arguments(p)
    return parser


def package_version() -> str:
    """The package's version (ladder_fast.__version__, else the installed metadata)."""
    package = sys.modules.get(__package__ or "ladder_fast")
    version = getattr(package, "__version__", None)
    if isinstance(version, str) and version:
        return version
    try:
        from importlib.metadata import PackageNotFoundError
        from importlib.metadata import version as dist_version

        return dist_version("ladder_fast")
    except PackageNotFoundError:
        return "0+unknown"


# ---------------------------------------------------------------------------------------------
# Entry point


def main(argv: list[str] | None = None) -> int:
    """Run `ladder-fast`; returns the exit code (0 ok, 2 bad input, 1 internal error)."""
    started = time.perf_counter()
    argv = _join_negative_values(sys.argv[1:] if argv is None else list(argv))
    try:
        args = build_parser().parse_args(argv)
    except InputError as exc:
        return _fail(exc, EXIT_BAD_INPUT)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    if args.command is None:
        return _fail(
            InputError(f"{PROG}: error: give a command ({', '.join(COMMANDS)}); see {PROG} --help"),
            EXIT_BAD_INPUT,
        )
    try:
        return _run(args, started)
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of stdout went away (e.g. `| head`): not worth a message. Point stdout at
        # devnull so the interpreter's final flush does not complain either.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except NativeModuleMissing as exc:
        return _fail(exc, EXIT_INTERNAL)
    except Exception as exc:
        if _is_bad_input(exc):
            return _fail(exc, EXIT_BAD_INPUT)
        if _is_simulation_failure(exc):
            print(clip(f"{PROG}: simulation failed: {_one_line(str(exc))}"), file=sys.stderr)
            return EXIT_INTERNAL
        if os.environ.get("LADDER_FAST_DEBUG"):
            traceback.print_exc()
        print(
            clip(f"{PROG}: internal error: {type(exc).__name__}: {_one_line(str(exc))}", 220)
            + " (a bug: please report it; LADDER_FAST_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


_NEGATIVE_LIST = re.compile(r"-\.?\d[\d.,eE+-]*")


def _join_negative_values(argv: list[str]) -> list[str]:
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


def _is_bad_input(exc: BaseException) -> bool:
    """Bad input: a ValueError subclass of this package (recording, vehicle, core input errors)."""
    return isinstance(exc, ValueError) and type(exc).__module__.startswith("ladder_fast")


def _is_simulation_failure(exc: BaseException) -> bool:
    """The core could not solve (e.g. no static equilibrium: the vehicle would tip over)."""
    return isinstance(exc, RuntimeError) and type(exc).__module__.startswith("ladder_fast")


def _one_line(text: str) -> str:
    return "; ".join(part.strip() for part in text.strip().splitlines() if part.strip())


def _fail(exc: BaseException, code: int) -> int:
    if os.environ.get("LADDER_FAST_DEBUG"):
        traceback.print_exc()
    message = _one_line(str(exc)) or type(exc).__name__
    prefix = f"{PROG}: " if not message.startswith(PROG) else ""
    kind = "error" if code == EXIT_BAD_INPUT else "internal error"
    print(clip(f"{prefix}{kind}: {message}" if prefix else message), file=sys.stderr)
    return code


def _check_numbers(args: argparse.Namespace) -> None:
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


def _input_paths(args: argparse.Namespace) -> list[Path]:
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


def _run(args: argparse.Namespace, started: float) -> int:
    _check_numbers(args)
    if args.workers is not None:
        if not 1 <= args.workers <= MAX_WORKERS:
            raise InputError(f"--workers {args.workers}: must be within 1 .. {MAX_WORKERS}")
        # Read by the Rust thread pool (rayon) when it starts, so set before the core loads.
        os.environ["RAYON_NUM_THREADS"] = str(args.workers)
    inputs = _input_paths(args)
    json_to_stdout = args.json == "-"
    if args.json and not json_to_stdout:
        _check_writable_file(Path(args.json), "--json")
        check_not_input(args.json, "--json", inputs)
    if getattr(args, "out", None):
        check_not_input(args.out, "--out", inputs)
    if args.plots:
        _make_dir(Path(args.plots), "--plots")
    # The human summary is collected and printed last: files first, so that a reader of stdout
    # that goes away (`| head -1`) cannot cost the JSON; bad input leaves stdout empty.
    summary = io.StringIO()
    ctx = Context(
        command=args.command,
        args=args,
        rng=np.random.default_rng(args.seed),
        workers=args.workers or os.cpu_count() or 1,
        summary=summary,
        started=started,
    )
    with guard_inputs(inputs):
        result = COMMANDS[args.command].run(ctx)
        head = {
            "command": args.command,
            "version": package_version(),
            "vehicle": result.pop("vehicle", None),
            "wall_s": round(time.perf_counter() - started, 6),
        }
        result = {**head, **result}
        text = json.dumps(_jsonable(result), indent=2, allow_nan=False) + "\n" if args.json else ""
        if args.json and not json_to_stdout:
            _write_text(Path(args.json), text, "--json")
    if json_to_stdout:
        sys.stderr.write(summary.getvalue())
        sys.stdout.write(text)
    else:
        sys.stdout.write(summary.getvalue())
    sys.stdout.flush()
    return EXIT_OK


def _jsonable(obj: Any) -> Any:
    """Plain JSON values: numpy to Python, NaN and inf to null, paths to strings."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ---------------------------------------------------------------------------------------------
# Input helpers shared by the commands


def _check_writable_file(p: Path, option: str) -> None:
    if p.is_dir():
        raise InputError(f"{option} {p}: is a directory, expected a file name")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{option} {p}: folder {parent} does not exist")


def _make_dir(p: Path, option: str) -> None:
    if p.exists() and not p.is_dir():
        raise InputError(f"{option} {p}: exists and is not a folder")
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(
            f"{option} {p}: cannot create the folder ({exc.strerror or exc})"
        ) from None


def _write_text(p: Path, text: str, option: str) -> None:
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


def load_params_file(path: str | os.PathLike) -> dict[str, float]:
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


def import_sim():
    """The simulator module (imported lazily: reading and checking input needs no native code)."""
    try:
        from . import sim
    except ImportError as exc:
        raise NativeModuleMissing(
            f"{PROG}: internal error: the simulator is not available ({exc}); build the native "
            "module with 'maturin develop' or install the package with 'pip install .'"
        ) from exc
    if tuple(sim.PARAM_NAMES) != PARAM_NAMES or tuple(sim.Y_NAMES) != SENSOR_CHANNELS:
        raise RuntimeError("ladder_fast.sim PARAM_NAMES / Y_NAMES disagree with MODEL.md")
    return sim


def load_vehicle(sim, path: Path):
    """sim.load_vehicle, with any complaint about the file reported as bad input naming it."""
    protect(path)
    try:
        return sim.load_vehicle(path)
    except (ValueError, OSError, KeyError, TypeError) as exc:
        message = _one_line(str(exc))
        if str(path) not in message and path.name not in message:
            message = f"{path}: {message}"
        raise InputError(message) from None


def params_vector(vehicle, overrides: dict[str, float]) -> np.ndarray:
    """The vehicle's nominal p (10) with the given values put in by name."""
    p = np.array(vehicle.nominal_p, dtype=np.float64).copy()
    for name, value in overrides.items():
        p[PARAM_NAMES.index(name)] = value
    return p


# ---------------------------------------------------------------------------------------------
# simulate

_SIMULATE_DESCRIPTION = """\
Replay a recording's pose history through the model, or hold one ladder pose, and write the
16 model outputs (outrigger forces FO_*, tyre forces FW_*, chassis angles phi*, psi*) to a CSV.

With a recording, the outputs are compared with what the scales and inclinometers logged: the
RMS residual per channel (over the cells holding a reading, the plate weight added to FO_*)
next to the noise a channel should show (sqrt(noise^2 + resolution^2/12)).

Modes: --static solves the static equilibrium at every logged pose (quasi-static, fast);
--dynamic integrates the equations of motion with the ladder's elevation drive and bending
mode (MODEL.md sec. 7), locating each outrigger lift-off and touch-down.
Default: --dynamic for impulse recordings, --static for sweep and lift-off recordings (their
2 deg/s and 0.1 m/s are quasi-static) and for --pose.

Stiffness: the vehicle file's nominal values, or --params P.json as written by
'ladder-fast identify' ({"p": {"kL": ..., "kT1": ..., ...}}; names kL kG kT1 kT2 kT3 kB1 kB2
kB3 kWR kWF, N/m or N m/rad; values not given keep their nominal value).
"""

_SIMULATE_EPILOG = """\
examples:
  # replay the bundled identification sweep, figures into figs/, result as JSON
  ladder-fast simulate alpha_sweep_clean --plots figs --json result.json

  # a recording of your own, dynamically, with identified stiffness
  ladder-fast simulate runs/sweep_0815.csv.gz --dynamic --params identified.json --out sim.csv

  # one pose on the bundled vehicle: theta 90 deg (right side), alpha 45 deg, L 28 m, 180 kg
  ladder-fast simulate --vehicle alpha --pose 90,45,28,180
  ladder-fast simulate --vehicle alpha --pose -90,45,28,180 --dynamic --duration 5

output CSV: t (s), then FO_RR FO_RL FO_FR FO_FL FW_RR FW_RL FW_FR FW_FL (N, model forces
without plate weight), phi1..phi4, psi1..psi4 (rad). --out OUT.csv names the file;
--out FOLDER/ writes NAME_simulated.csv into that folder (NAME = recording name, or 'pose').
Default: NAME_simulated.csv beside the recording; for a bundled recording or --pose no CSV is
written unless --out is given (never into the current folder unasked). No output may replace an
input (exit 2).
--pose --dynamic: --duration at most 3600 s and at most 1000000 output rows (--duration/--dt).
JSON keys: command, version, vehicle, wall_s, mode, recording, outputs_csv, events (list of
{t, outrigger, kind: liftoff|touchdown}; static mode: the first row showing the new contact
state), rms_residual and noise (per channel, null without a recording), params, rows, plots.
"""


def _add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "recording",
        nargs="?",
        metavar="RECORDING",
        help="NAME.csv, NAME.csv.gz or NAME.json (the pair is found from either), or the name "
        "of a bundled recording",
    )
    p.add_argument(
        "--pose",
        metavar="THETA_DEG,ALPHA_DEG,L,PAYLOAD",
        help="hold one pose instead of a recording (needs --vehicle): swing angle and elevation "
        "in degrees, ladder length in m, cage payload in kg",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--static", dest="mode", action="store_const", const="static", help="static equilibria"
    )
    mode.add_argument(
        "--dynamic", dest="mode", action="store_const", const="dynamic", help="time integration"
    )
    p.add_argument("--params", metavar="P.json", help="stiffness parameters (default: nominal)")
    p.add_argument(
        "--out",
        metavar="OUT.csv",
        help="outputs CSV, or a folder for NAME_simulated.csv (default: beside the recording; "
        "none for a bundled recording or --pose)",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=10.0,
        metavar="S",
        help=f"with --pose --dynamic: how long to hold the pose (s, default 10, at most "
        f"{MAX_DURATION_S:g})",
    )
    p.add_argument(
        "--dt",
        type=float,
        default=0.01,
        metavar="S",
        help=f"with --pose --dynamic: output step (s, default 0.01; at most {MAX_SAMPLES} rows)",
    )


#: simulate --pose --dynamic: longest --duration (s) and most output rows (--duration / --dt),
#: checked before anything is allocated (the 16 outputs of a million rows are 128 MB).
MAX_DURATION_S = 3600.0
MAX_SAMPLES = 1_000_000


def _simulate_out_path(args: argparse.Namespace, name: str, rec: Recording | None) -> Path | None:
    """Where simulate writes its CSV: --out (a file, or a folder for NAME_simulated.csv), else
    beside a recording of the user's; None for a bundled recording or --pose without --out."""
    filename = f"{name}_simulated.csv"
    if args.out:
        out = Path(args.out)
        if out.is_dir() or args.out.endswith(("/", os.sep)):
            _make_dir(out, "--out")
            out = out / filename
        _check_writable_file(out, "--out")
        return out
    if rec is None or rec.path is None or is_bundled_arg(args.recording):
        return None
    return Path(rec.path).parent / filename


def _check_pose_time_axis(duration: float, dt: float) -> None:
    if not (math.isfinite(duration) and 0 < duration <= MAX_DURATION_S):
        raise InputError(f"--duration {duration:g}: must be > 0 s and at most {MAX_DURATION_S:g} s")
    if not (math.isfinite(dt) and 0 < dt <= duration):
        raise InputError(f"--dt {dt:g}: must be > 0 s and at most --duration ({duration:g} s)")
    rows = math.floor(duration / dt + 0.5) + 1
    if rows > MAX_SAMPLES:
        raise InputError(
            f"--dt {dt:g}: {duration:g} s / {dt:g} s gives {rows} output rows, more than "
            f"{MAX_SAMPLES}; give a larger --dt"
        )


def _events_from_contact(t: np.ndarray, contact: np.ndarray) -> list[dict]:
    """Lift-offs and touch-downs of a static path: the first row showing the new contact state."""
    c = np.asarray(contact, dtype=bool)
    events = []
    for r in np.flatnonzero(np.any(c[1:] != c[:-1], axis=1)) + 1:
        for m in np.flatnonzero(c[r] != c[r - 1]):
            kind = "touchdown" if c[r, m] else "liftoff"
            events.append({"t": float(t[r]), "outrigger": OUTRIGGERS[m], "kind": kind})
    return events


def _normalise_events(events: Iterable[Any]) -> list[dict]:
    out = []
    for ev in events or []:
        if not isinstance(ev, dict):
            ev = {"t": ev[0], "outrigger": ev[1], "kind": ev[2]}
        who = ev["outrigger"]
        if isinstance(who, int | np.integer):
            who = OUTRIGGERS[int(who)]
        out.append({"t": float(ev["t"]), "outrigger": str(who), "kind": str(ev["kind"])})
    return out


def write_outputs_csv(path: Path, t: np.ndarray, y: np.ndarray) -> None:
    """t and the 16 model outputs, one row per time (forces to 1 mN, angles to 10 significant)."""
    fmt = ",".join(["%.6f"] + ["%.3f"] * 8 + ["%.9e"] * 8)
    lines = [",".join(("t",) + SENSOR_CHANNELS)]
    lines += [fmt % tuple(row) for row in np.column_stack([t, y]).tolist()]
    _write_text(path, "\n".join(lines) + "\n", "--out")


def _run_simulate(ctx: Context) -> dict:
    from .sensors import noise_by_channel, noise_levels, residuals, rms_by_channel, sensor_view

    args = ctx.args
    if args.recording and args.pose:
        raise InputError("simulate: give either RECORDING or --pose, not both")
    if not args.recording and not args.pose:
        raise InputError("simulate: give a RECORDING, or --vehicle V --pose THETA,ALPHA,L,PAYLOAD")
    rec: Recording | None = None
    if args.pose:
        if not args.vehicle:
            raise InputError("simulate --pose needs --vehicle PATH (or a bundled name: alpha)")
        pose = parse_pose(args.pose)
        vehicle_path = find_vehicle(args.vehicle)
        name = "pose"
    else:
        rec = load_recording_arg(args.recording)
        vehicle_path = find_vehicle(
            args.vehicle,
            name=rec.vehicle,
            recording_path=rec.path,
            source=f"{rec.sidecar_path} key 'vehicle'",
        )
        name = rec.name
    overrides = load_params_file(args.params) if args.params else {}
    mode = args.mode or ("dynamic" if rec is not None and rec.test == "impulse" else "static")
    if args.pose and mode == "dynamic":
        _check_pose_time_axis(args.duration, args.dt)
    out_path = _simulate_out_path(args, name, rec)
    if out_path is not None:
        check_not_input(out_path, "--out")

    with ctx.progress(total=4, desc=f"simulate {name}", unit="step") as bar:
        bar.stage("loading the vehicle")
        sim = import_sim()
        vehicle = load_vehicle(sim, vehicle_path)
        p = params_vector(vehicle, overrides)
        bar.update()
        bar.stage(f"{mode} simulation")
        if rec is not None:
            t = rec.t
            poses = np.asarray(sim.poses_from_recording(rec), dtype=np.float64)
        elif mode == "static":
            t = np.zeros(1)
            poses = np.array([[*pose, 0.0]])
        else:
            t = np.arange(0.0, args.duration + 0.5 * args.dt, args.dt)
            poses = np.tile([*pose, 0.0], (len(t), 1))
        if mode == "static":
            result = sim.simulate_static(vehicle, poses, p=p)
            y = np.asarray(result.y, dtype=np.float64)
            events = _events_from_contact(t, result.contact)
        else:
            result = sim.simulate_dynamic(vehicle, t, poses, t_out=t, p=p)
            t_res = np.asarray(result.t, dtype=np.float64)
            y = np.asarray(result.y, dtype=np.float64)
            if len(t_res) != len(t) or not np.allclose(t_res, t, rtol=0, atol=1e-9):
                y = np.column_stack([np.interp(t, t_res, y[:, i]) for i in range(y.shape[1])])
            events = _normalise_events(result.events)
        bar.update()
        bar.stage("writing outputs")
        if out_path is not None:
            write_outputs_csv(out_path, t, y)
        rms = noise = None
        if rec is not None:
            sensors = rec.sensors.with_vehicle_noise(vehicle.sensors, where=str(vehicle_path))
            rms = rms_by_channel(residuals(rec, y, sensors))
            noise = noise_by_channel(sensors)
        bar.update()
        bar.stage("plotting")
        plots: list[Path] = []
        if args.plots:
            from .plots import plot_channels

            if rec is not None:
                x, x_label = _x_axis(rec)
                sim_view = sensor_view(y, rec.sensors)
                plots = plot_channels(
                    args.plots,
                    name,
                    x,
                    x_label,
                    sim_view,
                    rec.y,
                    sigma=noise_levels(sensors),
                    title=f"{name} ({mode}; measured vs simulated as the sensors see it)",
                )
            else:
                plots = plot_channels(
                    args.plots, name, t, "t (s)", y, None, title=f"{name} ({mode})"
                )
        bar.update()

    ctx.say(
        f"simulate: {name}"
        + (f" ({rec.test}, {len(rec)} rows)" if rec is not None else f" {args.pose}")
        + f" on vehicle {vehicle.name} ({vehicle_path}), {mode}, "
        + (f"params from {args.params}" if args.params else "nominal stiffness")
    )
    if out_path is not None:
        ctx.say(f"outputs: {out_path} ({len(t)} rows)")
    else:
        ctx.say(f"outputs: {len(t)} rows, no CSV written (give --out FILE.csv or --out FOLDER/)")
    if rec is None and len(t) == 1:
        for key, value in zip(SENSOR_CHANNELS, y[0] + 0.0, strict=True):  # + 0.0: no "-0"
            if key.startswith("F"):
                note = "  (unloaded: lifted off)" if key.startswith("FO") and value == 0 else ""
                ctx.say(f"{key:<8} {value:>12.1f} N{note}")
            else:
                ctx.say(f"{key:<8} {value:>12.4e} rad")
    if events:
        shown = ", ".join(f"{e['outrigger']} {e['kind']} at t={e['t']:.3f} s" for e in events[:8])
        more = f" (+{len(events) - 8} more)" if len(events) > 8 else ""
        ctx.say(f"events: {len(events)}: {shown}{more}")
    else:
        ctx.say("events: none (no outrigger lifts off or touches down)")
    if rms is not None and noise is not None:
        ctx.say(f"{'channel':<8} {'rms residual':>14} {'noise':>12} {'ratio':>7}")
        for key in SENSOR_CHANNELS:
            r, s = rms[key], noise[key]
            unit = "N" if key.startswith("F") else "rad"
            if r is None:
                ctx.say(f"{key:<8} {'no samples':>14} {s:>10.4g} {unit:<3}")
            else:
                ctx.say(f"{key:<8} {r:>12.4g} {unit:<3} {s:>8.4g} {unit:<3} {r / s:>5.2f}")
    for path in plots:
        ctx.say(f"plot: {path}")
    return {
        "vehicle": vehicle.name,
        "mode": mode,
        "recording": rec.name if rec is not None else None,
        "vehicle_file": str(vehicle_path),
        "outputs_csv": None if out_path is None else str(out_path),
        "rows": len(t),
        "events": events,
        "rms_residual": rms,
        "noise": noise,
        "params": dict(zip(PARAM_NAMES, p.tolist(), strict=True)),
        "params_file": args.params,
        "plots": [str(x) for x in plots],
    }


def _x_axis(rec: Recording) -> tuple[np.ndarray, str]:
    """What a recording is best plotted against: swing angle, ladder length or time."""
    if rec.test == "sweep":
        return np.degrees(rec.theta), "swing angle theta (deg)"
    if rec.test == "liftoff":
        return rec.L, "ladder length L (m)"
    return rec.t, "t (s)"


register(
    Command(
        name="simulate",
        help="replay a recording (or hold one pose) through the model",
        description=_SIMULATE_DESCRIPTION,
        epilog=_SIMULATE_EPILOG,
        add_arguments=_add_simulate_arguments,
        run=_run_simulate,
    )
)

# Subcommands that live in their own modules register themselves on import.
from . import (  # noqa: E402, F401
    commands_diagnose,  # diagnose
    commands_dynamics,  # impulse, modes
    commands_envelope,  # envelope
    commands_identify,  # identify, sensitivity
    commands_liftoff,  # liftoff, montecarlo
    commands_linear,  # linearize
)
