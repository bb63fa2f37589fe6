"""The kernel cache shared by the worker processes of a sweep: a kernel that several processes
need at the same moment is compiled once (file lock), and every process loads the same library.

Four processes start building the same new kernel at the same instant (they wait for a "go"
file) in an empty cache; the C compiler is a wrapper that logs each call and takes one extra
second, so without the lock every process would find the library missing and compile it.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

import rehabctl
from rehabctl.kernels import codegen

SRC = str(Path(rehabctl.__file__).resolve().parents[1])

_BUILDER = """
import json, os, sys, time
from pathlib import Path
import casadi as ca, numpy as np
from rehabctl.kernels import KernelSpec, Port, build

x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
f = ca.Function("f", [x, p], [x * p[0] + ca.sin(x)])
spec = KernelSpec("f", f, (Port("x", 2),), (Port("y", 2),), 1)
work = Path({work!r})
(work / f"ready-{{sys.argv[1]}}").touch()
while not (work / "go").exists():
    time.sleep(0.005)
lib = build([spec], np.array([3.0]), backend="compiled")
k = lib["f"]
k.call(np.array([0.5, -1.0]))
print(json.dumps([str(lib.path), k.out_buf.tolist()]))
"""


def test_concurrent_first_builds_compile_once(tmp_path):
    cache, work = tmp_path / "cache", tmp_path / "work"
    work.mkdir()
    log = tmp_path / "cc.log"
    cc = tmp_path / "cc"
    real = shutil.which(os.environ.get("CC") or "cc")  # scripts/test.sh installs gcc
    slow = f'case "$*" in *{cache}/kernels*) sleep 1;; esac'  # only the kernel, not the probes
    cc.write_text(f'#!/bin/sh\necho "$@" >> {log}\n{slow}\nexec {real} "$@"\n')
    cc.chmod(0o755)
    env = {
        **os.environ,
        "PYTHONPATH": SRC,
        "REHABCTL_CACHE_DIR": str(cache),
        "CC": str(cc),
    }
    code = textwrap.dedent(_BUILDER.format(work=str(work)))
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(i)], env=env, stdout=subprocess.PIPE, text=True
        )
        for i in range(4)
    ]
    deadline = time.monotonic() + 120
    while len(list(work.glob("ready-*"))) < 4 and time.monotonic() < deadline:
        time.sleep(0.01)
    (work / "go").touch()
    outs = [json.loads(p.communicate(timeout=180)[0]) for p in procs]
    assert all(p.returncode == 0 for p in procs)
    compiles = [line for line in log.read_text().splitlines() if str(cache / "kernels") in line]
    assert len(compiles) == 1, compiles  # one compilation for four processes
    libs = {path for path, _ in outs}
    assert len(libs) == 1 and Path(libs.pop()).exists()
    # every process computed y = 3x + sin x with the one library
    expected = [3 * 0.5 + math.sin(0.5), -3.0 + math.sin(-1.0)]
    for _, values in outs:
        assert values == pytest.approx(expected, abs=1e-15)
    assert list((cache / "kernels").glob("tmp*")) == []  # no temporary folder left
    assert codegen.cache_dir() != cache  # this process's cache was not touched
