"""The documentation builds in strict mode (a broken reference or a missing page fails), fetches
nothing from the internet, and nothing in the repository cites a file outside it."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    r = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    return out


def test_docs_build_strict_with_the_api_reference(site):
    for page in (
        "index",
        "math",
        "defaults",
        "models",
        "reproductions",
        "kernels",
        "safety",
        "hardening",
    ):
        assert (site / page / "index.html").exists() or (site / f"{page}.html").exists(), page
    api = (site / "api" / "control" / "index.html").read_text()
    assert "VirtualConstraintController" in api  # generated from the docstrings
    assert "dynamically consistent" in api


def test_docs_fetch_nothing_from_the_internet(site):
    fetched = re.compile(r"<(script|link|img)[^>]+(src|href)=\"https?://", re.I)
    for page in site.rglob("*.html"):
        assert not fetched.search(page.read_text()), page
    for css in site.rglob("*.css"):
        assert "fonts.googleapis" not in css.read_text(), css


def test_nothing_cites_a_design_note_outside_the_repository():
    files = [ROOT / "README.md", *ROOT.glob("docs/**/*.md")]
    files += [*(ROOT / "src").rglob("*.py"), *(ROOT / "tests").rglob("*.py")]
    offenders = [
        str(f.relative_to(ROOT))
        for f in files
        if f.name != "test_docs.py" and "DESIGN." in f.read_text(encoding="utf-8")
    ]
    assert not offenders
