"""docs/sessions.md: its Python example (the live app's recording API) runs as printed."""

from __future__ import annotations

import re
from pathlib import Path

DOC = Path(__file__).parents[1] / "docs" / "sessions.md"


def test_the_recording_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], str(DOC), "exec"), {})
    out = capsys.readouterr().out.splitlines()
    rms, completed = out[0].split()
    assert float(rms) < 1e-6 and completed == "True"  # the samples lie on the path
    assert out[1].startswith("integrity: ok")
    assert (tmp_path / "therapy.db").exists() and (tmp_path / "therapy-series").is_dir()


def test_the_reports_name_a_page_and_sections_the_documentation_has():
    """The session and cohort reports point to the documentation in words (a pip user has no
    docs/ folder): the page title and the sections they name exist."""
    from rehabctl.sessions.reports import DOCS_WORDS

    text = DOC.read_text()
    title = re.search(r"^# (.+)$", text, flags=re.M).group(1)
    assert f"page “{title}”" in DOCS_WORDS
    nav = (DOC.parents[1] / "mkdocs.yml").read_text()
    assert f"- {title}: sessions.md" in nav
    headings = {h.lower() for h in re.findall(r"^## (.+)$", text, flags=re.M)}
    for section in ("measures", "virtual patients", "cohorts"):
        assert section in DOCS_WORDS and section in headings
