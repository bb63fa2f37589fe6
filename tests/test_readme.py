"""The README's Python blocks run as written (issue 11 item 6): each block on its own, in a
fresh interpreter (a subprocess, in a scratch folder), and prints what its comments say.

Every ``print(...)`` line of a block carries a comment that starts with ``< X``, ``> X`` or
``= X`` (a number, then prose); the block's printed lines are read in order and checked
against them. The blocks are seeded (``np.random.default_rng(0)``), so the values are those of
one fixed run; the bounds say what the prose promises (e.g. "< 1e-9: the point stays on Ω").
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

README = Path(__file__).parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
CLAIM = re.compile(r"print\(.*\)\s*#\s*([<>=])\s*([-+0-9.eE]+)")


def claims(block: str) -> list[tuple[str, float]]:
    out = []
    for line in block.splitlines():
        if line.lstrip().startswith("print("):
            m = CLAIM.search(line)
            assert m, f"a README print has no '< X', '> X' or '= X' comment: {line!r}"
            out.append((m.group(1), float(m.group(2))))
    return out


def test_the_readme_has_python_blocks_and_each_states_what_it_prints():
    assert len(BLOCKS) >= 3
    for block in BLOCKS:
        assert claims(block), block
        assert "default_rng(0)" in block or "random" not in block  # seeded


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_block_runs_alone_and_prints_what_it_says(index, tmp_path):
    block = BLOCKS[index]
    script = tmp_path / f"block{index}.py"
    script.write_text(block)
    proc = subprocess.run(
        [sys.executable, str(script)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=600,
        env={**os.environ, "PYTHONWARNINGS": "ignore"},
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    printed = proc.stdout.strip().splitlines()
    expected = claims(block)
    assert len(printed) == len(expected), (printed, expected)
    for line, (op, bound) in zip(printed, expected, strict=True):
        value = float(line)
        ok = {"<": value < bound, ">": value > bound, "=": value == bound}[op]
        assert ok, f"block {index} printed {value}, its comment says {op} {bound}"
    if "export_c(" in block:  # the first example also writes the C pair
        assert (tmp_path / "export" / "vcac_ellipse.h").exists()


def test_readme_names_the_two_setup_commands():
    text = README.read_text()
    assert "pip install . && rehabctl reproduce all" in text
    assert "bash scripts/test.sh" in text
    assert "scripts/test.sh" in (Path(__file__).parents[1] / ".ci" / "run").read_text()
