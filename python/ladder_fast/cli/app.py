"""The `ladder-fast` application: every command module put together, the parser built from
them, and `main` (parse, run one command, write its JSON, print its summary, map errors to exit
codes). Imports flow one way: framework <- commands_* <- app."""

from __future__ import annotations

import argparse
import io
import json
import os
import sys
import time
import traceback
from pathlib import Path

import numpy as np

from ..errors import InputError, NativeModuleMissing
from ..io import recording
from ..io.io_safe import check_not_input, clip, guard_inputs
from ..io.vehicles import list_bundled
from . import (
    commands_diagnose,
    commands_dynamics,
    commands_envelope,
    commands_identify,
    commands_liftoff,
    commands_linear,
    commands_simulate,
)
from .framework import (
    EXIT_BAD_INPUT,
    EXIT_INTERNAL,
    EXIT_OK,
    MAX_WORKERS,
    PROG,
    Command,
    Context,
    HelpFormatter,
    Parser,
    check_numbers,
    check_writable_file,
    common_options,
    fail,
    input_paths,
    is_bad_input,
    is_simulation_failure,
    join_negative_values,
    jsonable,
    make_dir,
    one_line,
    write_text,
)

__all__ = ["COMMANDS", "build_parser", "main", "package_version"]

#: Every subcommand by name, in the order of `ladder-fast --help`.
COMMANDS: dict[str, Command] = {
    command.name: command
    for module in (
        commands_simulate,  # simulate
        commands_diagnose,  # diagnose
        commands_dynamics,  # impulse, modes
        commands_envelope,  # envelope
        commands_identify,  # identify, sensitivity
        commands_liftoff,  # liftoff, montecarlo
        commands_linear,  # linearize
    )
    for command in module.COMMANDS
}


def build_parser() -> argparse.ArgumentParser:
    """The `ladder-fast` parser with every subcommand of COMMANDS."""
    parser = Parser(
        prog=PROG,
        formatter_class=HelpFormatter,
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
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    common = common_options()
    for command in COMMANDS.values():
        p = sub.add_parser(
            command.name,
            help=command.help,
            description=command.description,
            epilog=command.epilog,
            parents=[common],
            formatter_class=HelpFormatter,
        )
        command.add_arguments(p)
    return parser


def package_version() -> str:
    """The package's version (ladder_fast.__version__, else the installed metadata)."""
    package = sys.modules.get("ladder_fast")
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
    argv = join_negative_values(sys.argv[1:] if argv is None else list(argv))
    try:
        args = build_parser().parse_args(argv)
    except InputError as exc:
        return fail(exc, EXIT_BAD_INPUT)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    if args.command is None:
        return fail(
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
        return fail(exc, EXIT_INTERNAL)
    except Exception as exc:
        if is_bad_input(exc):
            return fail(exc, EXIT_BAD_INPUT)
        if is_simulation_failure(exc):
            print(clip(f"{PROG}: simulation failed: {one_line(str(exc))}"), file=sys.stderr)
            return EXIT_INTERNAL
        if os.environ.get("LADDER_FAST_DEBUG"):
            traceback.print_exc()
        print(
            clip(f"{PROG}: internal error: {type(exc).__name__}: {one_line(str(exc))}", 220)
            + " (a bug: please report it; LADDER_FAST_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


def _run(args: argparse.Namespace, started: float) -> int:
    check_numbers(args)
    if args.workers is not None:
        if not 1 <= args.workers <= MAX_WORKERS:
            raise InputError(f"--workers {args.workers}: must be within 1 .. {MAX_WORKERS}")
        # Read by the Rust thread pool (rayon) when it starts, so set before the core loads.
        os.environ["RAYON_NUM_THREADS"] = str(args.workers)
    inputs = input_paths(args)
    json_to_stdout = args.json == "-"
    if args.json and not json_to_stdout:
        check_writable_file(Path(args.json), "--json")
        check_not_input(args.json, "--json", inputs)
    if getattr(args, "out", None):
        check_not_input(args.out, "--out", inputs)
    if args.plots:
        make_dir(Path(args.plots), "--plots")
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
        text = json.dumps(jsonable(result), indent=2, allow_nan=False) + "\n" if args.json else ""
        if args.json and not json_to_stdout:
            write_text(Path(args.json), text, "--json")
    if json_to_stdout:
        sys.stderr.write(summary.getvalue())
        sys.stdout.write(text)
    else:
        sys.stdout.write(summary.getvalue())
    sys.stdout.flush()
    return EXIT_OK
