"""Kernel generation, compilation cache, C export and the interpreter fallback."""

from __future__ import annotations

import shutil
import subprocess
import warnings

import numpy as np
import pytest

import rehabctl as rc
from rehabctl import constraints
from rehabctl.kernels import codegen

needs_cc = pytest.mark.skipif(codegen._compiler() is None, reason="no C compiler")


def ellipse_controller(**kw):
    return rc.VirtualConstraintController(
        rc.MassDamper([10.0] * 3, [15.0] * 3),
        constraints.Ellipse((0.0, -0.45), (0.15, 0.2)),
        (25.0, 10.0),
        0.7,
        **kw,
    )


@needs_cc
def test_compiled_library_is_cached_by_content():
    a = ellipse_controller()
    b = ellipse_controller()
    assert a.backend == "compiled" and a._lib.path == b._lib.path
    # different numbers, same structure → same library; different structure → another one
    c = rc.VirtualConstraintController(
        rc.MassDamper([1.0] * 3, [2.0] * 3), constraints.Ellipse((1.0, 0.0), (0.3, 0.1)), (4.0, 4.0)
    )
    assert c._lib.path == a._lib.path
    d = ellipse_controller(inverse="moore-penrose")
    assert d._lib.path != a._lib.path
    assert a._lib.path.with_suffix(".c").exists()  # the source is kept for inspection


@needs_cc
def test_c_reports_nonfinite_input_port_and_leaves_output():
    c = ellipse_controller()
    k = c.kernel("law")
    assert k.call(np.zeros(3), np.zeros(3), np.ones(3), 0.7) == 0
    before = k.out_buf.copy()
    assert k.call(np.zeros(3), np.array([0.0, np.nan, 0.0]), np.ones(3), 0.7) == 2
    assert k.call(np.zeros(3), np.zeros(3), np.array([np.inf, 0, 0]), 0.7) == 3
    np.testing.assert_array_equal(k.out_buf, before)
    with pytest.raises(rc.NonFiniteInputError, match="tau"):
        k.raise_for_status(3)


def test_interpreter_fallback_warns_once(monkeypatch):
    monkeypatch.setattr(codegen, "_compiler", lambda: None)
    monkeypatch.setattr(codegen, "_warned", False)
    with pytest.warns(rc.CompilerUnavailableWarning, match="interpreter"):
        a = ellipse_controller()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = ellipse_controller()  # no second warning
    assert a.backend == b.backend == "interpreted"
    th, _dth = a.step([-0.2, -0.45, 0.0], [0, 0, 0], [1.0, 2.0, 3.0], 1e-3)
    assert np.all(np.isfinite(th))
    with pytest.raises(rc.NonFiniteInputError, match="dtheta"):
        a.step([-0.2, -0.45, 0.0], [0, np.nan, 0], [1.0, 2.0, 3.0], 1e-3)
    with pytest.raises(rc.KernelError, match="compiler"):
        ellipse_controller(backend="compiled")


_MAIN = r"""
#include <stdio.h>
#include "vcac_ellipse.h"
int main(void) {
  double in[VCAC_ELLIPSE_STEP_N_IN], out[VCAC_ELLIPSE_STEP_N_OUT], work[VCAC_ELLIPSE_STEP_SZ_WORK];
  double lin[VCAC_ELLIPSE_LAW_N_IN], lout[VCAC_ELLIPSE_LAW_N_OUT], lwork[VCAC_ELLIPSE_LAW_SZ_WORK];
  int i, s;
  for (i = 0; i < VCAC_ELLIPSE_STEP_N_IN; ++i) if (scanf("%lf", &in[i]) != 1) return 9;
  for (i = 0; i < VCAC_ELLIPSE_LAW_N_IN; ++i) lin[i] = in[i];
  s = vcac_ellipse_step(in, vcac_ellipse_params, out, work);
  if (s) return 10 + s;
  for (i = 0; i < VCAC_ELLIPSE_STEP_N_OUT; ++i) printf("%.17g\n", out[i]);
  s = vcac_ellipse_law(lin, vcac_ellipse_params, lout, lwork);
  if (s) return 20 + s;
  for (i = 0; i < VCAC_ELLIPSE_LAW_N_OUT; ++i) printf("%.17g\n", lout[i]);
  in[VCAC_ELLIPSE_STEP_IN_TAU + 1] = 1.0 / 0.0;  /* a non-finite force is refused */
  printf("%d\n", vcac_ellipse_step(in, vcac_ellipse_params, out, work));
  return 0;
}
"""


#: an integrator's strict build: the exported pair must compile without a single warning
STRICT = ("-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror")


def _compile_strict(cc: str, main, c_file, exe) -> None:
    proc = subprocess.run(
        [cc, *STRICT, "-O2", str(main), str(c_file), "-o", str(exe), "-lm"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stderr == "", proc.stderr[-3000:]  # not one warning


@needs_cc
@pytest.mark.parametrize("fast_paths", [True, False])
@pytest.mark.parametrize(
    "theta",
    [
        pytest.param([-0.21, -0.44, 0.02], id="near-the-ellipse"),
        # the centre: ∇h = 0, the escape acts — the fast path's flag sends it to the full graph
        pytest.param([0.0, -0.45, 0.0], id="critical-point"),
    ],
)
def test_exported_c_compiles_standalone_and_matches_python(tmp_path, fast_paths, theta):
    ctrl = ellipse_controller(max_correction=200.0)
    c_file, h_file = ctrl.export_c(tmp_path, "vcac_ellipse", fast_paths=fast_paths)
    text = h_file.read_text()
    assert "VCAC_ELLIPSE_STEP_IN_TAU" in text and "Calling convention" in text
    # straight-line export: the full step alone, no branch on the fast path's flag
    assert ("vcac_ellipse_step_fast_casadi" in c_file.read_text()) == fast_paths
    (tmp_path / "main.c").write_text(_MAIN)
    exe = tmp_path / "main"
    cc = codegen._compiler()[0]
    _compile_strict(cc, tmp_path / "main.c", c_file, exe)
    th, dth, tau = (
        np.array(theta),
        np.array([0.1, -0.2, 0.05]),
        np.array([5.0, -3.0, 2.0]),
    )
    dt = 1e-3
    stdin = " ".join(repr(float(v)) for v in (*th, *dth, *tau, 0.7, dt))
    proc = subprocess.run([str(exe)], input=stdin, capture_output=True, text=True, check=True)
    vals = np.array([float(v) for v in proc.stdout.split()])
    k_step, k_law = ctrl.kernel("step").spec, ctrl.kernel("law").spec
    step_n, law_n = k_step.n_out, k_law.n_out  # (θ, θ̇, u, info), (u, h, ḣ, …, info)
    th1, dth1 = ctrl.step(th, dth, tau, dt)
    np.testing.assert_allclose(vals[0:3], th1, rtol=0, atol=1e-15)
    np.testing.assert_allclose(vals[3:6], dth1, rtol=0, atol=1e-15)
    terms = ctrl.evaluate(th, dth, tau)
    law = vals[step_n : step_n + law_n]
    np.testing.assert_allclose(law[0:3], terms.u, atol=1e-13)
    np.testing.assert_allclose(law[3:5], terms.h, atol=1e-15)
    np.testing.assert_allclose(law[7:10], terms.restoring, atol=1e-13)
    np.testing.assert_allclose(law[10:13], terms.removed, atol=1e-13)
    assert int(vals[-1]) == 3  # port 3 (tau) reported


_LAW_MAIN = r"""
#include <stdio.h>
#include "PREFIX.h"
int main(void) {
  double in[PFX_LAW_N_IN], out[PFX_LAW_N_OUT], work[PFX_LAW_SZ_WORK];
  int i, s;
  while (scanf("%lf", &in[0]) == 1) {
    for (i = 1; i < PFX_LAW_N_IN; ++i) if (scanf("%lf", &in[i]) != 1) return 9;
    for (i = 0; i < PFX_LAW_SZ_WORK; ++i) work[i] = 0.0;
    s = PREFIX_law(in, PREFIX_params, out, work);
    if (s) return 10 + s;
    for (i = 0; i < PFX_LAW_N_OUT; ++i) printf("%a ", out[i]);
    printf("| %a\n", work[PFX_LAW_SZ_WORK - 1]); /* the fast path's flag, if there is one */
  }
  return 0;
}
"""

#: (θ, θ̇, τ) where the law's fast path's flag is 0 (near the ellipse, slow), where the escape
#: acts (the centre: ∇h = 0) and where the speed rule acts (1.8 m/s along the ellipse's side)
LAW_STATES = {
    "neither": ([-0.21, -0.44, 0.02], [0.1, -0.2, 0.05], [5.0, -3.0, 2.0]),
    "escape": ([0.0, -0.45, 0.0], [0.1, -0.2, 0.05], [5.0, -3.0, 2.0]),
    "speed-rule": ([-0.15, -0.45, 0.0], [0.0, 1.8, 0.0], [20.0, 30.0, 5.0]),
}


@needs_cc
def test_exported_law_is_the_same_to_the_last_bit_on_both_paths(tmp_path):
    """The exported ``law`` runs its fast path (the law without the escape and the speed rule,
    plus a flag) and the full graph only where the flag is set: both exports — with fast
    paths and straight-line — give the same bits on every output, where the flag is 0 and
    where either rule acts; and they are the Python kernels' numbers."""
    ctrl = ellipse_controller(max_correction=200.0)
    cc = codegen._compiler()[0]
    rows = []
    for th, dth, tau in LAW_STATES.values():
        rows.append(" ".join(repr(float(v)) for v in (*th, *dth, *tau, 0.7)))
    printed = {}
    for prefix, fast_paths in (("lawfast", True), ("lawfull", False)):
        c_file, _ = ctrl.export_c(tmp_path, prefix, fast_paths=fast_paths)
        has_fast = f"{prefix}_law_fast_casadi" in c_file.read_text()
        assert has_fast == fast_paths
        main = tmp_path / f"{prefix}_main.c"
        main.write_text(_LAW_MAIN.replace("PREFIX", prefix).replace("PFX", prefix.upper()))
        exe = tmp_path / prefix
        _compile_strict(cc, main, c_file, exe)
        proc = subprocess.run(
            [str(exe)], input="\n".join(rows), capture_output=True, text=True, check=True
        )
        printed[prefix] = [ln.split(" | ") for ln in proc.stdout.strip().splitlines()]
    fast, full = printed["lawfast"], printed["lawfull"]
    assert len(fast) == len(full) == len(LAW_STATES)
    flags = [float.fromhex(f[1]) for f in fast]
    assert flags == [0.0, 1.0, 1.0]  # the fast path alone, then the full graph twice
    for (name, (th, dth, tau)), a, b in zip(LAW_STATES.items(), fast, full, strict=True):
        assert a[0] == b[0], name  # every output, bit for bit (hexadecimal floats)
        t = ctrl.evaluate(np.array(th), np.array(dth), np.array(tau))
        out = np.array([float.fromhex(v) for v in a[0].split()])
        np.testing.assert_allclose(out[:3], t.u, rtol=0, atol=1e-12)
        held = out[-8:-5]  # (…, held[3], info[5])
        np.testing.assert_allclose(held, t.held, rtol=0, atol=1e-12)
        if name == "escape":
            assert t.escaping and np.linalg.norm(held) > 1.0
        if name == "speed-rule":
            assert 0.0 < t.speed_limited < 1.0 and np.linalg.norm(held) > 1.0
        if name == "neither":
            assert t.speed_limited == 0.0 and not t.escaping and not held.any()


@needs_cc
def test_python_law_kernel_takes_the_fast_path_with_the_full_graphs_numbers():
    """The compiled ``law`` kernel behind :meth:`evaluate` carries the fast path; on both of
    its paths it gives the numbers of the full graph (CasADi's interpreter) to rounding."""
    ctrl = ellipse_controller(max_correction=200.0)
    interp = ellipse_controller(max_correction=200.0, backend="interpreted")
    k = ctrl.kernel("law")
    assert k.spec.fast is not None
    for th, dth, tau in LAW_STATES.values():
        a = ctrl.evaluate(np.array(th), np.array(dth), np.array(tau))
        b = interp.evaluate(np.array(th), np.array(dth), np.array(tau))
        for key in ("u", "h", "hdot", "restoring", "removed", "held"):
            np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=0, atol=1e-12)
        assert a.speed_limited == pytest.approx(b.speed_limited, rel=1e-12, abs=0.0)
        assert a.escaping == b.escaping


def test_export_cli(tmp_path):
    from typer.testing import CliRunner

    from rehabctl.cli import app

    res = CliRunner().invoke(app, ["export", "ellipse", "--out", str(tmp_path), "--prefix", "ell"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "ell.c").exists() and (tmp_path / "ell.h").exists()
    assert "ell_step_fast_casadi" in (tmp_path / "ell.c").read_text()
    res = CliRunner().invoke(
        app, ["export", "ellipse", "--out", str(tmp_path), "--prefix", "sl", "--straight-line"]
    )
    assert res.exit_code == 0, res.output
    assert "sl_step_fast_casadi" not in (tmp_path / "sl.c").read_text()
    res = CliRunner().invoke(app, ["export", "no-such-thing", "--out", str(tmp_path)])
    assert res.exit_code != 0 and "unknown controller" in res.output


def test_kernel_call_converts_and_names_bad_arguments():
    c = ellipse_controller()
    k = c.kernel("h")
    assert k.call([0.0, -0.25, 0.0]) == 0  # a list is converted
    assert k.outputs["h"][0] == pytest.approx(0.0)
    with pytest.raises(rc.ParameterError, match="theta"):
        k.call(np.zeros(4))
    with pytest.raises(rc.ParameterError, match="theta"):
        k.call(np.zeros((3, 1)))


def test_bench_json_smoke():
    from rehabctl.bench import runner

    (r,) = runner.run(["ellipse"], quick=True)
    for key in ("c_ns", "c_law_ns", "python_kernel_ns", "python_step_ns", "numpy_oracle_ns"):
        assert key in r
    assert r["n"] == 3 and r["k"] == 2
    if codegen._compiler() is None:
        assert r["c_ns"] is None and r["c_law_ns"] is None
    else:  # both C loops ran and printed a time
        assert r["c_ns"] > 0 and r["c_law_ns"] > 0
    assert r["python_step_ns"] > 0 and r["law_instructions_fast"] < r["law_instructions"]
    # the targets travel with the figures; the verdict is computed, not asserted here
    assert r["targets"] == {
        "c_ns": 200.0,
        "c_law_ns": 100.0,
        "python_step_ns": 2000.0,
        "speedup_vs_oracle": 20.0,
    }
    assert set(r["meets_targets"]) == set(r["targets"])
    assert runner.meets(
        {"c_ns": 140.0, "c_law_ns": 101.0, "speedup_vs_oracle": 19.0}, r["targets"]
    ) == {
        "c_ns": True,
        "c_law_ns": False,
        "python_step_ns": None,
        "speedup_vs_oracle": False,
    }


def test_bench_prints_the_same_run_ratios_against_the_law_without_the_rules():
    from rehabctl.bench import runner

    results = [
        {"case": "ellipse", "c_ns": 165.0, "c_law_ns": 80.0, "python_step_ns": 1500.0},
        {"case": "ellipse-no-rules", "c_ns": 160.0, "c_law_ns": 70.0, "python_step_ns": 1500.0},
    ]
    (row,) = runner.overheads(results)
    assert row["c_overhead"] == pytest.approx(165 / 160 - 1, rel=1e-12)
    assert row["c_law_overhead"] == pytest.approx(80 / 70 - 1, rel=1e-12)
    line = runner.overhead_line(row)
    # the step within 10 %, the law not (1.14×)
    assert "C step 1.03× ✓" in line and "C law 1.14× ✗" in line and "Python step 1.00×" in line
    assert runner.overheads(results[:1]) == []  # no reference in the run: no ratio


def test_the_compiler_is_found_and_a_missing_or_broken_one_is_detected(monkeypatch, tmp_path):
    # CI always has cc (scripts/test.sh installs gcc): it is found, with its version banner
    cc = shutil.which("cc")
    assert cc is not None, "no cc on PATH (scripts/test.sh installs gcc)"
    find = codegen._compiler.__wrapped__  # the search itself, not its cached answer
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.delenv("REHABCTL_KERNELS", raising=False)
    found = find()
    assert found is not None and found[0] == cc
    banner = subprocess.run([cc, "--version"], capture_output=True, text=True, check=True)
    assert found[1] == banner.stdout.splitlines()[0] != ""
    # forced off
    monkeypatch.setenv("REHABCTL_KERNELS", "interpreted")
    assert find() is None
    monkeypatch.delenv("REHABCTL_KERNELS")
    # a CC that runs but fails
    broken = tmp_path / "broken-cc"
    broken.write_text("#!/bin/sh\nexit 3\n")
    broken.chmod(0o755)
    monkeypatch.setenv("CC", str(broken))
    assert find() is None
    # none on PATH at all: the kernels fall back to the interpreter, with the warning
    monkeypatch.delenv("CC")
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    assert find() is None
    monkeypatch.setattr(codegen, "_compiler", find)
    monkeypatch.setattr(codegen, "_warned", False)
    with pytest.warns(rc.CompilerUnavailableWarning, match="no working C compiler"):
        assert ellipse_controller().backend == "interpreted"


@needs_cc
def test_target_flags_key_the_cache_and_can_be_turned_off(monkeypatch):
    """-march=native kernels are tied to the CPU: its identity and the flags enter the cache
    key; REHABCTL_MARCH='' builds for the compiler's default target, a bad value is ignored."""
    src = "int f(void) { return 0; }"
    cc = codegen._compiler()
    native = codegen._key(src, cc)
    assert codegen.arch_flags() == ("-march=native", "-fno-semantic-interposition")
    assert "-ffp-contract=off" in codegen.compile_flags(src)
    monkeypatch.setenv("REHABCTL_MARCH", "")
    assert "-march=native" not in codegen.arch_flags() and codegen._key(src, cc) != native
    monkeypatch.setenv("REHABCTL_MARCH", "no-such-cpu")
    assert codegen.arch_flags() == ("-fno-semantic-interposition",)
    assert codegen.cpu_id()  # reads something on this machine
    monkeypatch.setattr(codegen, "cpu_id", lambda: "another cpu")
    monkeypatch.setenv("REHABCTL_MARCH", "native")
    assert codegen._key(src, cc) != native  # same flags, other machine: other library


@needs_cc
def test_portable_and_native_kernels_compute_the_same_numbers(monkeypatch, tmp_path):
    """FP contraction is off, so the target changes speed, not results (bit-identical)."""
    monkeypatch.setenv("REHABCTL_CACHE_DIR", str(tmp_path))
    args = (np.array([-0.21, -0.44, 0.02]), np.array([0.1, -0.2, 0.05]), np.array([5, -3, 2.0]))
    native = ellipse_controller().step(*args, 1e-3)
    monkeypatch.setenv("REHABCTL_MARCH", "")
    portable = ellipse_controller()
    assert portable.backend == "compiled"
    for a, b in zip(native, portable.step(*args, 1e-3), strict=True):
        np.testing.assert_array_equal(a, b)


def test_info_cli_names_compiler_flags_and_cache():
    from typer.testing import CliRunner

    from rehabctl.cli import app

    res = CliRunner().invoke(app, ["info"])
    assert res.exit_code == 0, res.output
    assert "kernel cache" in res.output and "casadi" in res.output
    if codegen._compiler() is not None:
        assert "-ffp-contract=off" in res.output
