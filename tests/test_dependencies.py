"""Every import of the package is a declared dependency: a module-level import of a third-party
package needs it in ``[project] dependencies`` (``pip install .`` alone must run the main
command); a function-level one may come from an extra (ray, pylibfranka, playwright, mink),
which the code then asks for by name. The test extra must not hide a missing one: CI also runs
the first commands in a fresh environment without extras (.ci/run)."""

from __future__ import annotations

import ast
import re
import sys
import tomllib
from functools import cache
from importlib.metadata import packages_distributions
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "rehabctl"


def _names(reqs: list[str]) -> set[str]:
    return {re.split(r"[\s\[<>=!~;]", r, maxsplit=1)[0].lower().replace("_", "-") for r in reqs}


def _declared() -> tuple[set[str], set[str]]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    extras = set().union(*(_names(v) for v in project["optional-dependencies"].values()))
    return _names(project["dependencies"]), extras


def _imports(tree: ast.Module):
    """(top-level name, at module level?) of every absolute import."""
    top = {id(n) for n in tree.body}
    for stmt in ast.walk(tree):
        if isinstance(stmt, ast.Import):
            for a in stmt.names:
                yield a.name.split(".")[0], id(stmt) in top
        elif isinstance(stmt, ast.ImportFrom) and stmt.level == 0 and stmt.module:
            yield stmt.module.split(".")[0], id(stmt) in top


@cache
def _installed() -> dict[str, list[str]]:
    return packages_distributions()  # reads every installed distribution's records: once


def _distribution(module: str) -> str | None:
    dists = _installed().get(module)
    return dists[0].lower().replace("_", "-") if dists else None


def test_every_import_is_declared():
    core, extras = _declared()
    missing = []
    for f in sorted(SRC.rglob("*.py")):
        if "migrations" in f.parts:
            continue
        for module, module_level in _imports(ast.parse(f.read_text())):
            if module in sys.stdlib_module_names or module in ("rehabctl", "__future__"):
                continue
            dist = _distribution(module)
            where = core if module_level else core | extras
            if dist is None or dist not in where:
                missing.append(f"{f.relative_to(SRC)}: {module} ({dist or 'not installed'})")
    # cli_checks falls back to click only for a typer that has no copy of its own (< 0.20),
    # and such a typer depends on click itself
    missing = [m for m in missing if not m.startswith("cli_checks.py: click")]
    assert not missing, "undeclared imports:\n" + "\n".join(missing)


def test_the_check_sees_an_undeclared_import():
    """The check above can fail: a module-level import of an extra is caught."""
    core, extras = _declared()
    tree = ast.parse("import ray\n\ndef f():\n    import ray\n")
    seen = list(_imports(tree))
    assert seen == [("ray", True), ("ray", False)]
    assert _distribution("ray") not in core and _distribution("ray") in extras
