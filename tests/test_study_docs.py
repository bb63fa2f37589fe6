"""docs/study.md: its Python example runs as printed, and its complete protocol is the
shipped paper002 preset."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from rehabctl.study.protocol import Protocol, load

DOC = Path(__file__).parents[1] / "docs" / "study.md"


def test_the_python_example_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(tmp_path)
    exec(compile(blocks[0], str(DOC), "exec"), {})
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[:3] for ln in lines] == [
        ["0", "soft", "answered"],
        ["1", "stiff", "answered"],
    ]
    assert {float(ln.split()[3]) for ln in lines} <= {2.0, 4.0}


def test_the_complete_protocol_in_the_docs_is_the_preset():
    blocks = re.findall(r"```yaml\n(.*?)```", DOC.read_text(), flags=re.S)
    assert Protocol.from_dict(yaml.safe_load(blocks[0])) == load("paper002")
    assert Protocol.from_dict(
        {**yaml.safe_load(blocks[0]), **yaml.safe_load(blocks[1])}
    ).questionnaire.keys == ("comfort",)
