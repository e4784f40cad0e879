"""The package's layout holds: imports inside `cli/` flow one way (framework <- commands <- app),
the command modules leave the domain work to the studies, no module imports another's private
name, and the model's vocabulary is defined once."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import ladder_fast

PACKAGE = Path(ladder_fast.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    """(absolute module, imported names) of every `from X import ...` in the file, at any depth."""
    mod = _module_name(path)
    base = mod.split(".") if path.name == "__init__.py" else mod.split(".")[:-1]
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                head = base[: len(base) - node.level + 1]
                target = ".".join(head + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out.append((target, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            out += [(a.name, []) for a in node.names]
    return out


def _cli_targets(path: Path) -> set[str]:
    """The modules of ladder_fast.cli a file imports (`from . import x` counts x)."""
    found = set()
    for target, names in _imports(path):
        if target == "ladder_fast.cli":
            found |= {f"ladder_fast.cli.{n}" for n in names}
        elif target.startswith("ladder_fast.cli."):
            found.add(target)
    return found


def test_cli_imports_flow_one_way():
    cli = PACKAGE / "cli"
    assert _cli_targets(cli / "framework.py") == set()
    commands = sorted(cli.glob("commands_*.py"))
    assert len(commands) >= 6
    for path in commands:
        assert _cli_targets(path) <= {"ladder_fast.cli.framework"}, path.name
    app = _cli_targets(cli / "app.py")
    assert {f"ladder_fast.cli.{p.stem}" for p in commands} <= app
    assert _cli_targets(cli / "__init__.py") == {"ladder_fast.cli.app"}
    # nothing outside cli/ imports it (studies and the diagnosis never reach the command line)
    for path in PACKAGE.rglob("*.py"):
        if cli not in path.parents and path.parent != PACKAGE:
            assert not any(t.startswith("ladder_fast.cli") for t, _ in _imports(path)), path


#: What a command module may not import: the numerics, the figures, the sensor model and the
#: native core belong to the studies (a command parses, calls its study, prints, maps errors).
DOMAIN_IMPORTS = (
    "numpy",
    "scipy",
    "ladder_fast.plots",
    "ladder_fast.io.sensors",
    "ladder_fast._core",
)


def test_commands_leave_the_domain_to_the_studies():
    commands = sorted((PACKAGE / "cli").glob("commands_*.py"))
    assert len(commands) >= 6
    for path in commands:
        targets = {t for t, _ in _imports(path)}
        targets |= {f"{t}.{n}" for t, names in _imports(path) for n in names}
        bad = sorted(t for t in targets for d in DOMAIN_IMPORTS if t == d or t.startswith(d + "."))
        assert not bad, f"{path.name} imports {bad}"


def test_commands_leave_the_json_of_results_to_the_studies():
    """A study writes its own results to JSON (`to_json`, `impulse.impulse_json`,
    `linear_models.linearize_json`, `linear_models.mode_json`): a command module defines no JSON
    builder of its own; it adds only the echo of its options and inputs."""
    commands = sorted((PACKAGE / "cli").glob("commands_*.py"))
    assert len(commands) >= 6
    for path in commands:
        tree = ast.parse(path.read_text())
        defs = {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
        builders = sorted(d for d in defs if d.endswith("_json") or d.startswith("to_json"))
        assert not builders, f"{path.name} builds JSON of a result: {builders}"


def test_names_agree_with_the_core():
    from ladder_fast import _core, names
    from ladder_fast.model import sim

    assert names.PARAM_NAMES == tuple(_core.PARAM_NAMES)
    assert names.Q_NAMES == tuple(_core.Q_NAMES)
    assert names.Y_NAMES == tuple(_core.Y_NAMES)
    assert names.JOINT_PARAM_NAMES == tuple(_core.JOINT_PARAM_NAMES)
    assert (names.NE, names.NJ) == (_core.NE, _core.NJ)
    assert names.CORNERS == tuple(_core.CORNERS)
    # The extension layout: the generator emits it from model.py's E_FIELDS.
    layout = {n: slice(start, start + n_values) for n, start, n_values in _core.E_FIELDS}
    assert names.EXT_LAYOUT == layout
    # the layouts tile e and the joint array, and each field lands where the layout says
    for layout, size, method in (
        (names.EXT_LAYOUT, names.NE, "vector"),
        (names.JOINT_LAYOUT, names.NJ, "joint_vector"),
    ):
        covered = sorted(i for s in layout.values() for i in range(size)[s])
        assert covered == list(range(size))
        for field, where in layout.items():
            ext = sim.Extensions()
            width = where.stop - where.start
            value = 7.0 if width == 1 else [7.0 + k for k in range(width)]
            setattr(ext, field, value)
            got = getattr(ext, method)()
            assert list(got[where]) == ([7.0] if width == 1 else value), field


def _top_level_assignments(path: Path) -> set[str]:
    names = set()
    for node in ast.parse(path.read_text()).body:
        targets = node.targets if isinstance(node, ast.Assign) else []
        if isinstance(node, ast.AnnAssign):
            targets = [node.target]
        names |= {t.id for t in targets if isinstance(t, ast.Name)}
    return names


def test_the_vocabulary_is_defined_once():
    """PARAM_NAMES, CORNERS, the channel names and the extension layout live in names.py; every
    other module imports them."""
    vocabulary = {
        "PARAM_NAMES",
        "Q_NAMES",
        "Y_NAMES",
        "CORNERS",
        "OUTRIGGERS",
        "WHEELS",
        "OUTRIGGER_CHANNELS",
        "TYRE_CHANNELS",
        "SCALE_CHANNELS",
        "INCL_CHANNELS",
        "SENSOR_CHANNELS",
        "STRAIN_COLUMN",
        "EXT_LAYOUT",
        "JOINT_LAYOUT",
    }
    for path in PACKAGE.rglob("*.py"):
        if path.name == "names.py":
            continue
        again = _top_level_assignments(path) & vocabulary
        assert not again, f"{path.relative_to(PACKAGE)} defines {sorted(again)} again"


def _package_module(dotted: str) -> bool:
    rel = Path(*dotted.split(".")[1:]) if dotted.startswith("ladder_fast.") else None
    return rel is not None and (
        (PACKAGE / rel).with_suffix(".py").is_file() or (PACKAGE / rel / "__init__.py").is_file()
    )


def test_no_private_name_crosses_a_module():
    """`from m import _x` and `m._x` on a module of the package are refused (the native module
    `_core` is the binding's one public face, so it is not private in this sense)."""
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        modules = set()  # local names bound to package modules
        for target, names in _imports(path):
            for n in names:
                if n.startswith("_") and n != "_core":
                    offenders.append(f"{path.relative_to(PACKAGE)}: from {target} import {n}")
                if _package_module(f"{target}.{n}"):
                    modules.add(n)
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in modules
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                offenders.append(f"{path.relative_to(PACKAGE)}: {node.value.id}.{node.attr}")
    assert not offenders, offenders


def test_the_rust_core_has_no_module_cycle():
    """The core's modules use each other one way (issue 12: `joints -> statics -> model ->
    joints` was a cycle; the joint laws the model holds now sit in `joint_laws`). A module's
    uses are its `crate::name` paths outside comments; `integrator/` counts as one module."""
    src = Path(__file__).resolve().parents[1] / "rust" / "ladder-core" / "src"
    uses: dict[str, set[str]] = {}
    for path in sorted(src.rglob("*.rs")):
        name = path.parent.name if path.parent != src else path.stem
        if name == "lib":
            continue
        code = "\n".join(line.split("//")[0] for line in path.read_text().splitlines())
        uses.setdefault(name, set()).update(set(re.findall(r"crate::([a-z_]+)", code)) - {name})
    cycles = []

    def walk(module: str, path: list[str]) -> None:
        for used in sorted(uses.get(module, ())):
            if used == path[0]:
                cycles.append(" -> ".join([*path, used]))
            elif used not in path and used in uses:
                walk(used, [*path, used])

    for module in sorted(uses):
        walk(module, [module])
    assert len(uses) > 15, sorted(uses)
    assert not cycles, cycles[:5]
