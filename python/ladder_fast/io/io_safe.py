"""Safe file I/O: atomic writes, an output never replacing an input, bounded JSON reads."""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from ..errors import InputError

__all__ = [
    "MAX_JSON_BYTES",
    "MAX_MESSAGE",
    "atomic_path",
    "atomic_write",
    "check_not_input",
    "clip",
    "guard_inputs",
    "protected_inputs",
    "read_json",
    "save_figure",
]

#: Longest error line the package prints (characters); longer ones lose their middle.
MAX_MESSAGE = 300
#: Largest JSON input (sidecar, --params, --bounds, --spread) read: these are a few kB.
MAX_JSON_BYTES = 16 * 2**20
# Integers with more digits than a float can hold (1e308) are read as inf, so the checks that
# follow ("must be finite") name the key instead of an OverflowError escaping as a bug.
_MAX_INT_DIGITS = 308


def clip(text: str, limit: int = MAX_MESSAGE) -> str:
    """`text` cut to `limit` characters, the middle replaced by ' ... ' (start and end kept)."""
    text = str(text)
    if len(text) <= limit:
        return text
    head = (limit - 5) * 3 // 4
    tail = limit - 5 - head
    return f"{text[:head]} ... {text[-tail:]}" if tail > 0 else text[:limit]


# ---------------------------------------------------------------------------------------------
# Inputs that no output may replace

_PROTECTED: list[Path] = []


def protected_inputs() -> tuple[Path, ...]:
    """The input files registered for the running command."""
    return tuple(_PROTECTED)


@contextlib.contextmanager
def guard_inputs(paths: Iterable[str | os.PathLike[str]] = ()) -> Iterator[None]:
    """While active, `atomic_write` refuses to replace any registered input (more can be added
    with `protect`). The CLI wraps each command in it."""
    saved = list(_PROTECTED)
    try:
        for p in paths:
            protect(p)
        yield
    finally:
        _PROTECTED[:] = saved


def protect(path: str | os.PathLike[str]) -> None:
    """Register an input file of the running command (ignored outside `guard_inputs`)."""
    p = Path(path)
    if p not in _PROTECTED:
        _PROTECTED.append(p)


def _same_file(a: Path, b: Path) -> bool:
    try:
        if a.resolve() == b.resolve():
            return True
    except OSError:
        pass
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_not_input(
    path: str | os.PathLike[str], label: str = "", inputs: Iterable[Path] | None = None
) -> None:
    """Raise InputError naming both files if `path` is one of the inputs (by resolved path or
    os.path.samefile: links and other spellings of the same file count)."""
    out = Path(path)
    for inp in _PROTECTED if inputs is None else inputs:
        if _same_file(out, Path(inp)):
            what = f"{label} {out}" if label else str(out)
            raise InputError(
                f"{what}: would replace the input {inp} of this command; write the output "
                "under another name"
            )


# ---------------------------------------------------------------------------------------------
# Atomic writes


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike[str], label: str = "", error: type[Exception] = InputError
) -> Iterator[Path]:
    """A temporary path beside `path` (same folder, same extension) to write to; renamed onto
    `path` when the block ends without error, removed otherwise. A failed or interrupted write
    leaves the old file as it was. Refuses to replace a registered input."""
    p = Path(path)
    what = f"{label} {p}" if label else str(p)
    check_not_input(p, label)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        # The name ends with the real one, so writers that look at the extension
        # (matplotlib's savefig, numpy's savez) pick the right format.
        fd, tmp_name = tempfile.mkstemp(prefix=".", suffix=f".tmp-{p.name}", dir=folder)
    except OSError as exc:
        raise error(f"{what}: cannot write ({exc.strerror or exc})") from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        _fsync(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, p)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise error(f"{what}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write(
    path: str | os.PathLike[str],
    content: str | bytes,
    label: str = "",
    error: type[Exception] = InputError,
) -> Path:
    """Write `content` (str as UTF-8) to `path` through a temporary file and a rename."""
    data = content.encode("utf-8") if isinstance(content, str) else content
    with atomic_path(path, label, error) as tmp, open(tmp, "wb") as fh:
        fh.write(data)
    return Path(path)


def save_figure(fig: Any, path: str | os.PathLike[str], **kwargs: Any) -> Path:
    """`fig.savefig(path, **kwargs)` through a temporary file and a rename."""
    p = Path(path)
    kwargs.setdefault("format", p.suffix.lstrip(".") or "png")
    with atomic_path(p, "--plots") as tmp:
        fig.savefig(tmp, **kwargs)
    return p


def _fsync(p: Path) -> None:
    with open(p, "rb+") as fh:
        os.fsync(fh.fileno())


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ---------------------------------------------------------------------------------------------
# Bounded JSON input


def _parse_int(text: str) -> int | float:
    return int(text) if len(text.lstrip("-")) <= _MAX_INT_DIGITS else float(text)


def read_json(
    path: str | os.PathLike[str],
    label: str = "",
    error: type[Exception] = InputError,
    max_bytes: int | None = None,
) -> Any:
    """Parse a JSON file; every problem (missing, too big, not UTF-8, invalid, nested too deep)
    raises `error` with one line naming the file. Integers beyond float range come back as inf."""
    p = Path(path)
    what = f"{label} {p}" if label else str(p)
    max_bytes = MAX_JSON_BYTES if max_bytes is None else max_bytes
    if not p.exists():
        raise error(f"{what}: no such file")
    if not p.is_file():
        raise error(f"{what}: not a file")
    try:
        size = p.stat().st_size
        if size > max_bytes:
            raise error(
                f"{what}: {size} bytes, more than the {max_bytes} bytes a JSON input may have"
            )
        raw = p.read_bytes()
    except OSError as exc:
        raise error(f"{what}: cannot read ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{what}: not UTF-8 text (byte {exc.start})") from None
    if not text.strip():
        raise error(f"{what}: file is empty (expected JSON)")
    try:
        return json.loads(text, parse_int=_parse_int)
    except json.JSONDecodeError as exc:
        raise error(
            f"{what}: not valid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    except RecursionError:
        raise error(
            f"{what}: JSON nested too deeply (objects or lists inside each other)"
        ) from None
    except ValueError as exc:  # e.g. a number the parser refuses
        raise error(f"{what}: not valid JSON ({clip(str(exc), 80)})") from None


def finite_number(value: Any) -> float | None:
    """`value` as a finite float, or None (bools, strings, inf, nan and huge ints are not)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        v = float(value)
    except OverflowError:
        return None
    return v if math.isfinite(v) else None


def npz_bytes(arrays: dict[str, Any]) -> bytes:
    """The bytes of a numpy .npz archive of `arrays` (for atomic_write)."""
    import io

    import numpy as np

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def mat_bytes(variables: dict[str, Any]) -> bytes:
    """The bytes of a MATLAB .mat file of `variables` (scipy.io.savemat, 1-D as columns)."""
    import io

    from scipy.io import savemat

    buf = io.BytesIO()
    savemat(buf, variables, oned_as="column")
    return buf.getvalue()
