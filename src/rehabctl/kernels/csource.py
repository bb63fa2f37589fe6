"""C source of a kernel library: CasADi's code, the wrappers that check the inputs and the
outputs, the rollouts, the header."""

from __future__ import annotations

import re
from collections.abc import Sequence

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..errors import (
    KernelError,
)
from .spec import _STATUS_CASADI_FAILED, _STATUS_NONFINITE_OUTPUT, KernelSpec


# ----------------------------------------------------------------------------- C generation
def _casadi_source(specs: Sequence[KernelSpec], prefix: str) -> str:
    cg = ca.CodeGenerator(
        f"{prefix}_casadi",
        {"casadi_real": "double", "casadi_int": "long long int", "with_header": False},
    )
    for s in specs:
        pairs = [(s.function, _casadi_name(prefix, s))]
        if s.fast is not None:
            pairs.append((s.fast, _casadi_name(prefix, s, fast=True)))
        for fn, cname in pairs:
            xs = fn.sx_in()  # same graph under a prefixed C symbol name, with common
            outs = fn.call(xs)  # subexpressions merged (inlined stages repeat work)
            cg.add(ca.Function(cname, xs, ca.cse(outs) if hasattr(ca, "cse") else outs))
    return mark_unused_parameters(cg.dump())


#: a function definition on one line, its body on the next ones up to a ``}`` in column 0
_DEFINITION = re.compile(r"^[A-Za-z_][^;=(){}]*\b\w+\(([^()]*)\)\s*\{\s*$")


def mark_unused_parameters(source: str) -> str:
    """``source`` with ``(void)name;`` as the first statement of every function definition
    for each of its parameters the body does not use.

    CasADi's generated functions keep a fixed signature (``iw``, ``w``, ``mem``, …) whether
    they use it or not, and it has no code-generation option that marks the unused ones
    (casadi/casadi#1875, #2014; 3.8 still warns): with ``-Wextra`` every such parameter is a
    ``-Wunused-parameter`` warning, so an integrator's ``-Werror`` build fails. The casts
    generate no code.

    Args:
        source: C source whose function bodies close with a ``}`` in column 0 (CasADi's).

    Returns:
        The source with the casts inserted; everything else unchanged.
    """
    lines = source.split("\n")
    out: list[str] = []
    for i, line in enumerate(lines):
        out.append(line)
        m = _DEFINITION.match(line)
        if m is None or m.group(1).strip() in ("", "void"):
            continue
        names = [re.findall(r"\w+", param)[-1] for param in m.group(1).split(",")]
        end = i + 1
        while end < len(lines) and lines[end] != "}":
            end += 1
        body = "\n".join(lines[i + 1 : end])
        unused = [name for name in names if not re.search(rf"\b{name}\b", body)]
        if unused:
            out.append("  " + " ".join(f"(void){name};" for name in unused))
    return "\n".join(out)


def _casadi_name(prefix: str, spec: KernelSpec, fast: bool = False) -> str:
    return f"{prefix}_{spec.name}{'_fast' if fast else ''}_casadi"


def _wrapper_source(spec: KernelSpec, prefix: str) -> str:
    name = f"{prefix}_{spec.name}"
    in_off = spec.offsets(spec.inputs)
    out_off = spec.offsets(spec.outputs)
    lines = [
        f"int {name}(const double *in, const double *p, double *out, double *work) {{",
        f"  const casadi_real *arg[{max(spec._max('sz_arg'), 1)}];",
        f"  casadi_real *res[{max(spec._max('sz_res'), 1)}];",
        f"  casadi_int iw[{max(spec._max('sz_iw'), 1)}];",
        f"  double *tmp = work + {spec.sz_w};",
        "  long long i;",
    ]
    for idx, (port, off) in enumerate(zip(spec.inputs, in_off, strict=True)):
        if port.finite and port.size:
            lines.append(
                f"  for (i = {off}; i < {off + port.size}; ++i) "
                f"if (!isfinite(in[i])) return {idx + 1}; /* {port.name} */"
            )
    for idx, off in enumerate(in_off):
        lines.append(f"  arg[{idx}] = in + {off};")
    lines.append(f"  arg[{len(spec.inputs)}] = p;")
    for idx, off in enumerate(out_off):
        lines.append(f"  res[{idx}] = tmp + {off};")
    full = f"{_casadi_name(prefix, spec)}(arg, res, iw, work, 0)"
    if spec.fast is not None:  # the cheap function first; the full one where its flag says
        lines += [
            f"  res[{len(spec.outputs)}] = tmp + {spec.n_out}; /* the flag */",
            f"  if ({_casadi_name(prefix, spec, fast=True)}(arg, res, iw, work, 0)) "
            f"return {_STATUS_CASADI_FAILED};",
            f"  if (tmp[{spec.n_out}] != 0.0 && {full}) return {_STATUS_CASADI_FAILED};",
        ]
    else:
        lines.append(f"  if ({full}) return {_STATUS_CASADI_FAILED};")
    lines += [
        f"  for (i = 0; i < {spec.n_out}; ++i) "
        f"if (!isfinite(tmp[i])) return {_STATUS_NONFINITE_OUTPUT};",
        f"  for (i = 0; i < {spec.n_out}; ++i) out[i] = tmp[i];",
        "  return 0;",
        "}",
    ]
    return "\n".join(lines)


def _rollout_source(spec: KernelSpec, prefix: str) -> str:
    name = f"{prefix}_{spec.name}"
    nx, nw, ny = spec.rollout_sizes
    return f"""int {name}_rollout(long long n, const double *x0, const double *w, const double *p,
    double *y, double *work, long long *done) {{
  double *in = work + {spec.sz_work}, *out = in + {spec.n_in};
  long long k, i;
  int s;
  for (i = 0; i < {nx}; ++i) in[i] = x0[i];
  for (k = 0; k < n; ++k) {{
    for (i = 0; i < {nw}; ++i) in[{nx} + i] = w[k * {nw} + i];
    s = {name}(in, p, out, work);
    if (s) {{ *done = k; return s; }}
    for (i = 0; i < {ny}; ++i) y[k * {ny} + i] = out[{nx} + i];
    for (i = 0; i < {nx}; ++i) in[i] = out[i];
  }}
  *done = n;
  return 0;
}}"""


def _header_source(
    specs: Sequence[KernelSpec], prefix: str, params: NDArray | None, note: str
) -> str:
    P = prefix.upper()
    out = [
        f"/* {prefix}.h — generated by rehabctl; dependency-free C99 (needs only <math.h>).",
        " *",
        " * Calling convention of every function below:",
        " *   int f(const double *in, const double *p, double *out, double *work);",
        " *   in   : the input ports packed back to back (offsets: *_IN_<PORT>)",
        " *   p    : the parameter vector (length " + f"{P}_N_PARAMS; defaults: {prefix}_params)",
        " *   out  : the output ports packed back to back (offsets: *_OUT_<PORT>)",
        " *   work : scratch of *_SZ_WORK doubles (caller-owned: no allocation, re-entrant)",
        " * Returns 0 on success; i > 0 when input port i (1-based) holds NaN/inf; -1 when a",
        " * result is not finite. On any non-zero return `out` is left untouched.",
        " *",
        " * Build flags as rehabctl uses them: -std=c99 -O2 -march=native -ffp-contract=off,",
        " * plus -fno-semantic-interposition in a shared library (never -ffast-math: it",
        " * removes the NaN/inf checks). Without -march (or at least -mavx2) on x86-64, calls",
        " * into glibc's AVX math cost ~1.4x the time per step.",
    ]
    if note:
        out += [" *", *[f" * {line}" for line in note.splitlines()]]
    out += [
        " */",
        f"#ifndef {P}_H",
        f"#define {P}_H",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
    ]
    n_params = specs[0].n_params if specs else 0
    out.append(f"#define {P}_N_PARAMS {n_params}")
    if params is not None:
        out.append(f"extern const double {prefix}_params[{max(n_params, 1)}];")
    for s in specs:
        S = f"{P}_{s.name.upper()}"
        out += ["", f"/* {s.name}: {s.doc} */" if s.doc else f"/* {s.name} */"]
        out.append(f"#define {S}_N_IN {s.n_in}")
        for port, off in zip(s.inputs, s.offsets(s.inputs), strict=True):
            out.append(f"#define {S}_IN_{port.name.upper()} {off} /* size {port.size} */")
        out.append(f"#define {S}_N_OUT {s.n_out}")
        for port, off in zip(s.outputs, s.offsets(s.outputs), strict=True):
            out.append(f"#define {S}_OUT_{port.name.upper()} {off} /* size {port.size} */")
        out.append(f"#define {S}_SZ_WORK {max(s.sz_work, 1)}")
        out.append(
            f"int {prefix}_{s.name}(const double *in, const double *p, double *out, double *work);"
        )
    out += ["", "#ifdef __cplusplus", "}", "#endif", f"#endif /* {P}_H */", ""]
    return "\n".join(out)


def _c_double(v: float) -> str:
    v = float(v)
    if np.isnan(v):
        raise KernelError("parameters must not be NaN")
    if np.isinf(v):
        return "HUGE_VAL" if v > 0 else "-HUGE_VAL"  # <math.h>, C99
    return repr(v)


def generate_source(
    specs: Sequence[KernelSpec], prefix: str, params: NDArray | None = None, header: str = ""
) -> str:
    """The C99 source of a kernel library: CasADi's generated functions, then rehabctl's
    packed-buffer wrappers (and a rollout loop for each rollout kernel).

    Args:
        specs: The kernels.
        prefix: The prefix of every C symbol.
        params: Written as ``const double prefix_params[]`` (at least one entry); None
            writes none.
        header: The header to ``#include`` (e.g. ``"prefix.h"``); "" includes ``<math.h>``
            only.

    Returns:
        The source text.

    Raises:
        KernelError: A parameter is NaN.
    """
    parts = [_casadi_source(specs, prefix), "/* ---- rehabctl packed-buffer wrappers ---- */"]
    if header:
        parts.append(f'#include "{header}"')
    else:
        parts.append("#include <math.h>")
    if params is not None:
        vals = ", ".join(_c_double(v) for v in params) if len(params) else "0.0"
        parts.append(f"const double {prefix}_params[{max(len(params), 1)}] = {{{vals}}};")
    parts += [_wrapper_source(s, prefix) for s in specs]
    parts += [_rollout_source(s, prefix) for s in specs if s.rollout]
    return "\n\n".join(parts) + "\n"
