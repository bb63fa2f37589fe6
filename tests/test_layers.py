"""One direction of imports, checked on the source against the layer table of the docs'
architecture page: every subpackage and top-level module of ``rehabctl`` has a rank, and a
unit imports only units of lower rank (its own modules aside) — function-level imports count
too, so there is no cycle between subpackages. Besides the ranks: the control layer never
imports the simulator, the reproductions never import the benchmarks, the virtual variant of an
experiment never imports its robot-in-the-loop variant, the live loop's process (the loop
and the controller it runs) reaches no experiment and no plotting library, and no module is named
like one of the package's subpackages."""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rehabctl"

#: The layer table (docs/architecture.md): rank → units. A unit may import units of a lower
#: rank only. Units of one rank are independent of each other.
LAYERS: dict[int, tuple[str, ...]] = {
    0: ("errors",),  # the exception types
    1: ("_validate", "_json", "cli_checks"),  # argument checks, JSON, CLI option checks
    2: ("constraints", "dynamics", "kernels", "paths", "robots", "engine"),
    3: ("control", "cli_engine"),  # the laws; the sweep commands' engine options
    4: ("safety",),  # guard, limiter, controlled stop between device and controller
    5: ("sim", "placement"),  # closed loops in MuJoCo; payload maps and placement
    6: ("devices",),  # the seam to a robot
    7: ("experiments",),  # the reproductions
    8: ("sessions",),  # therapy records, measures, adaptation, cohorts
    9: ("bench", "live"),  # benchmarks; the browser app
    10: ("study",),  # user studies (in the live app too)
    11: ("cli", "__init__"),  # the command line; the package's public API
    12: ("__main__",),  # python -m rehabctl
}
RANK = {unit: rank for rank, units in LAYERS.items() for unit in units}

#: Imports against the table that exist today, each with the file that makes it; the
#: architecture work removes them. The test fails when one is added and when one goes away
#: (so this list is always the truth).
KNOWN_VIOLATIONS: set[tuple[str, str]] = set()


def imported(path: Path) -> set[str]:
    """Dotted rehabctl modules a file imports (relative imports resolved), at any depth."""
    rel = path.relative_to(SRC.parent).with_suffix("").parts  # ('rehabctl', 'pkg', 'mod')
    package = list(rel[:-1])  # the package of the module (for __init__: the package itself)
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.startswith("rehabctl"))
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                base = (node.module or "").split(".")
            else:
                base = package[: len(package) - (node.level - 1)] + (
                    node.module.split(".") if node.module else []
                )
            if base and base[0] == "rehabctl":
                mod = ".".join(base)
                out.add(mod)
                out.update(f"{mod}.{a.name}" for a in node.names)  # from . import x
    return out


def imported_third_party(path: Path) -> set[str]:
    """Top-level names of the non-rehabctl modules a file imports, at any depth."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module.split(".")[0])
    return out - {"rehabctl"}


def unit_of(path: Path) -> str:
    """The layer unit of a source file: its subpackage, or the top-level module's name."""
    parts = path.relative_to(SRC).parts
    return parts[0] if len(parts) > 1 else parts[0].removesuffix(".py")


def units_imported(path: Path) -> set[str]:
    """The units (other than its own) a file imports."""
    return {m.split(".")[1] for m in imported(path) if m.count(".") >= 1} - {unit_of(path)}


def files(package: str):
    return sorted((SRC / package).rglob("*.py"))


def all_files():
    return sorted(f for f in SRC.rglob("*.py") if "migrations" not in f.parts)


def test_the_table_has_every_unit_once():
    units = {unit_of(f) for f in all_files()}
    listed = [u for us in LAYERS.values() for u in us]
    assert len(listed) == len(set(listed)), "a unit is listed twice"
    assert units == set(listed), (
        f"not in the table: {sorted(units - set(listed))}; "
        f"in the table but gone: {sorted(set(listed) - units)}"
    )


def violations() -> set[tuple[str, str]]:
    out = set()
    for f in all_files():
        for u in units_imported(f):
            if u in RANK and RANK[u] >= RANK[unit_of(f)]:
                out.add((str(f.relative_to(SRC)), u))
    return out


def test_units_import_only_lower_ranks():
    found = violations()
    new = found - KNOWN_VIOLATIONS
    gone = KNOWN_VIOLATIONS - found
    assert not new, "imports against the layer table:\n" + "\n".join(
        f"{f} imports {u} (rank {RANK[u]} >= its own)" for f, u in sorted(new)
    )
    assert not gone, f"fixed, take them off KNOWN_VIOLATIONS: {sorted(gone)}"


def test_control_never_imports_the_simulator():
    for f in files("control"):
        bad = {m for m in imported(f) if m.startswith("rehabctl.sim")}
        assert not bad, f"{f.relative_to(SRC)} imports {sorted(bad)}"


def test_experiments_never_import_the_benchmarks():
    for f in files("experiments"):
        bad = {m for m in imported(f) if m.startswith("rehabctl.bench")}
        assert not bad, f"{f.relative_to(SRC)} imports {sorted(bad)}"


@pytest.mark.parametrize(
    ("virtual", "robot"),
    [("vcac_ellipse", "vcac_ellipse_robot"), ("vcac_bimanual", "vcac_bimanual_exo")],
)
def test_virtual_variant_never_imports_the_robot_variant(virtual, robot):
    package = SRC / "experiments" / virtual
    sources = sorted(package.rglob("*.py")) if package.is_dir() else [package.with_suffix(".py")]
    assert sources and all(f.is_file() for f in sources)
    mods = set().union(*(imported(f) for f in sources))
    target = f"rehabctl.experiments.{robot}"
    assert not {m for m in mods if m == target or m.startswith(target + ".")}


def module_file(module: str) -> Path | None:
    """The source file of a dotted rehabctl module (None for a name that is not a module)."""
    parts = module.split(".")[1:]
    if not parts:
        return SRC / "__init__.py"
    rel = Path(*parts)
    for cand in (SRC / rel.with_suffix(".py"), SRC / rel / "__init__.py"):
        if cand.is_file():
            return cand
    return None


@cache
def reach(module: str, stop: tuple[str, ...] = ()) -> frozenset[str]:
    """Every rehabctl module a module can import, transitively, function-level included,
    with the packages whose ``__init__`` runs on the way; modules under a ``stop`` prefix are
    listed but not followed."""
    seen: set[str] = set()
    todo = [module]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        f = module_file(m)
        if f is None:
            continue
        seen.add(m)
        if m.startswith(stop):
            continue
        parts = m.split(".")
        todo.extend(".".join(parts[:i]) for i in range(2, len(parts)))  # parent packages
        todo.extend(imported(f))
    return frozenset(seen)


#: The modules of the live loop's process: the 1 kHz loop and the controller it runs.
LIVE_PROCESS = ("rehabctl.live.loop", "rehabctl.live.controller")
#: The experiments the live process reaches today (``build_path`` of the cobot fixture's
#: demonstration); the architecture work moves what it needs to a lower layer. Past
#: them the reach is not followed, so the plotting check covers everything else.
KNOWN_LIVE_REACH: dict[str, set[str]] = {
    "rehabctl.live.controller": set(),
    "rehabctl.live.loop": set(),
}


@pytest.mark.parametrize("module", LIVE_PROCESS)
def test_the_live_process_reaches_no_experiment_and_no_plotting(module):
    mods = reach(module, stop=("rehabctl.experiments",))
    experiments = {m for m in mods if m.startswith("rehabctl.experiments.")}
    assert experiments == KNOWN_LIVE_REACH[module]
    plotting = {
        m
        for m in mods
        if m not in experiments and "matplotlib" in imported_third_party(module_file(m))
    }
    assert not plotting, f"{module} reaches plotting in {sorted(plotting)}"


def test_the_scanner_sees_imports(tmp_path, monkeypatch):
    """The checks above can fail: in a made-up tree, an upward import (sim → experiments,
    function-level) is a violation, a downward one is not, and the reach follows it."""
    root = tmp_path / "rehabctl"
    for unit in ("sim", "experiments"):
        (root / unit).mkdir(parents=True)
        (root / unit / "__init__.py").write_text("")
    (root / "experiments" / "trial.py").write_text("from ..sim import loop\n")
    (root / "sim" / "loop.py").write_text("def f():\n    from ..experiments import trial\n")
    monkeypatch.setattr(__import__(__name__), "SRC", root)
    reach.cache_clear()
    try:
        assert violations() == {("sim/loop.py", "experiments")}
        assert "rehabctl.experiments.trial" in reach("rehabctl.sim.loop")
    finally:
        reach.cache_clear()


def test_no_module_is_named_like_a_sibling_subpackage():
    """``devices/bench.py`` beside ``rehabctl/bench/`` makes a reader (and ``from . import``)
    guess which one is meant: a module inside a subpackage never takes the name of one of the
    package's subpackages."""
    subpackages = {p.name for p in SRC.iterdir() if (p / "__init__.py").exists()}
    clashes = [
        str(f.relative_to(SRC))
        for f in all_files()
        if len(f.relative_to(SRC).parts) > 1 and f.stem in subpackages
    ]
    assert not clashes, f"modules named like a subpackage of rehabctl: {clashes}"
