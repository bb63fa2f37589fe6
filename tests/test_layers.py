"""One direction of imports (the layers of the docs' architecture page), checked on the source:
lower layers never import higher ones, the reproductions never import the benchmarks, and the
virtual variant of an experiment never imports its robot-in-the-loop variant (the robot module
imports the virtual one). Function-level imports count too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "rehabctl"

#: packages below the reproductions: none of them may import a package of HIGHER
LOWER = ("constraints", "dynamics", "control", "kernels", "robots", "sim", "paths", "placement")
HIGHER = ("experiments", "bench", "cli")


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


def files(package: str):
    return sorted((SRC / package).rglob("*.py"))


@pytest.mark.parametrize("package", LOWER)
def test_lower_layers_never_import_higher_ones(package):
    for f in files(package):
        bad = {m for m in imported(f) for h in HIGHER if m.startswith(f"rehabctl.{h}")}
        assert not bad, f"{f.relative_to(SRC)} imports {sorted(bad)}"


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
    mods = imported(SRC / "experiments" / f"{virtual}.py")
    assert f"rehabctl.experiments.{robot}" not in mods
    assert f"rehabctl.experiments.{virtual}" in imported(SRC / "experiments" / f"{robot}.py")


def test_table_i_lives_with_the_experiment():
    from rehabctl.bench import cases
    from rehabctl.experiments import vcac_bimanual

    assert vcac_bimanual.TABLE_I_INERTIA.tolist() == [0.5, 0.5, 0.25, 0.25, 0.125, 0.05, 0.05]
    assert not hasattr(cases, "TABLE_I_INERTIA")  # one place: the experiment


def test_the_scanner_sees_imports():
    """The checks above can fail: the scanner finds a known relative import."""
    assert "rehabctl.experiments.vcac_ellipse" in imported(
        SRC / "experiments" / "vcac_ellipse_robot.py"
    )
    assert "rehabctl.bench.cases" in imported(SRC / "safety" / "demo.py")
