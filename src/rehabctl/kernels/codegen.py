"""Code generation, compilation, caching and calling of CasADi kernels (see package doc)."""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import hashlib
import os
import re
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..errors import (
    CompilerUnavailableWarning,
    KernelError,
    NonFiniteInputError,
    NumericalError,
    ParameterError,
)

CFLAGS = ("-std=c99", "-fno-fast-math", "-ffp-contract=off")  # code generation
SHARED_FLAGS = ("-fPIC", "-shared")  # linkage of the kernel libraries


def opt_flag(source: str) -> str:
    """Optimisation level by source size: -O3 for small kernels (the 3-D ellipse step gains
    ~10 %), -O2 for large straight-line kernels, where -O3 only adds compile time (measured:
    a 14-DoF relative-pose RK4 step, 640 kB of C, 10 s at -O2 and 11 s at -O3, same speed).
    -O1 would halve compile time again but slows the safety filter's compare-and-select
    chains twofold (2.1 vs 0.9 µs on the 14-DoF case)."""
    return "-O3" if len(source) < 150_000 else "-O2"


def arch_flags() -> tuple[str, ...]:
    """Target and linkage flags the compiler accepts, beyond :data:`CFLAGS`.

    * ``-march=native`` (``REHABCTL_MARCH`` overrides: a value such as ``x86-64-v3``, or empty
      for the compiler's default target). Measured on the 14-DoF relative-pose midpoint step
      (Xeon with AVX-512, gcc 12): 1.83 µs with the default SSE2 target, 1.28 µs with
      ``-mavx2`` or ``-march=native`` — mostly the SSE/AVX transition cost around glibc's AVX2
      ``sin``/``cos``/``exp``, plus three-operand encodings. FP contraction stays off
      (``-ffp-contract=off``), so every target computes the same IEEE operations and results
      do not depend on the machine. Native code is tied to the CPU, so the CPU's identity is
      part of the kernel cache key (:func:`cpu_id`).
    * ``-fno-semantic-interposition``: CasADi's helpers (``casadi_fmax``, ``casadi_sq``, …) are
      global functions; in a ``-fPIC`` shared library they could be interposed, so without this
      flag they are called through the PLT instead of inlined — 1.62 vs 1.28 µs per step.
    """
    return _arch_flags(os.environ.get("REHABCTL_MARCH", "native"))


@cache
def _arch_flags(march: str) -> tuple[str, ...]:
    wanted = ([f"-march={march}"] if march else []) + ["-fno-semantic-interposition"]
    return tuple(flag for flag in wanted if _accepts(flag))


@cache
def _accepts(flag: str) -> bool:
    """Whether the C compiler builds a shared library with ``flag`` (without warnings)."""
    comp = _compiler()
    if comp is None:
        return False
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "probe.c"
        src.write_text("double probe(double x) { return x * x; }\n")
        try:
            proc = subprocess.run(
                [
                    comp[0],
                    flag,
                    "-Werror",
                    "-fPIC",
                    "-shared",
                    str(src),
                    "-o",
                    str(Path(tmp) / "p.so"),
                ],
                capture_output=True,
                timeout=60,
            )
        except (OSError, subprocess.SubprocessError):
            return False
    return proc.returncode == 0


@cache
def cpu_id() -> str:
    """The CPU model and feature flags (Linux ``/proc/cpuinfo``), or the platform's name."""
    import platform

    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return f"{platform.machine()} {platform.processor()}"
    wanted = ("model name", "flags", "cpu model", "features", "isa")
    keep = [
        ln
        for ln in text.split("\n\n")[0].splitlines()
        if ln.split(":")[0].strip().lower() in wanted
    ]
    return "\n".join(keep) or f"{platform.machine()} {platform.processor()}"


def compile_flags(source: str, shared: bool = True) -> list[str]:
    """Every flag a kernel library is compiled with; ``shared=False``: the same code generation
    for an executable (the C benchmarks)."""
    return [opt_flag(source), *arch_flags(), *(SHARED_FLAGS if shared else ()), *CFLAGS]


_STATUS_NONFINITE_OUTPUT = -1
_STATUS_CASADI_FAILED = -2


@dataclass(frozen=True)
class Port:
    """A named block of a packed buffer. ``finite`` inputs are checked for NaN/inf."""

    name: str
    size: int
    finite: bool = True


def _densified(f: ca.Function) -> ca.Function:
    """``f`` with every output dense.

    CasADi keeps structural zeros: an output that does not depend on some input entries —
    h that ignores coordinates (``Interval(index=0, n=3)``), a constant row, a force that
    vanishes identically on some axes — has a sparse pattern, i.e. fewer stored values than
    entries. The packed buffers of a kernel hold every entry, so such outputs are made dense
    here (structural zeros become stored zeros), once, when the spec is built.
    """
    if all(f.sparsity_out(i).is_dense() for i in range(f.n_out())):
        return f
    ins = f.sx_in() if f.is_a("SXFunction") else f.mx_in()
    outs = [ca.densify(o) for o in f.call(ins)]
    return ca.Function(f.name(), ins, outs, f.name_in(), f.name_out())


@dataclass(frozen=True)
class KernelSpec:
    """A CasADi function ``f(*inputs, p) -> outputs`` with dense column-vector ports."""

    name: str
    function: ca.Function
    inputs: tuple[Port, ...]
    outputs: tuple[Port, ...]
    n_params: int
    doc: str = ""
    rollout: bool = False  # also generate NAME_rollout: iterate the first input/output port
    # An optional cheaper function with the same inputs and outputs plus one last scalar output,
    # a flag: where the flag is 0 its outputs ARE those of ``function`` (the caller guarantees
    # it); where it is not, the compiled kernel evaluates ``function`` instead. E.g. a law whose
    # rare branches (here: the controllers' escape and speed rule) are exactly 0 most of the
    # time: the generated C then skips them, which straight-line SX code cannot.
    fast: ca.Function | None = None

    def __post_init__(self) -> None:
        f = _densified(self.function)
        object.__setattr__(self, "function", f)
        if self.fast is not None:
            g = _densified(self.fast)
            object.__setattr__(self, "fast", g)
            if g.n_in() != f.n_in() or g.n_out() != f.n_out() + 1 or g.numel_out(f.n_out()) != 1:
                raise KernelError(f"kernel {self.name!r}: 'fast' must add one flag output")
        if self.rollout and (
            not self.inputs or not self.outputs or self.inputs[0].size != self.outputs[0].size
        ):
            raise KernelError(f"kernel {self.name!r}: a rollout needs state in = state out")
        if f.n_in() != len(self.inputs) + 1 or f.n_out() != len(self.outputs):
            raise KernelError(f"kernel {self.name!r}: ports do not match the CasADi function")
        for i, port in enumerate(self.inputs):
            if f.numel_in(i) != port.size:
                raise KernelError(f"kernel {self.name!r}: input {port.name!r} size mismatch")
        if f.numel_in(len(self.inputs)) != self.n_params:
            raise KernelError(f"kernel {self.name!r}: parameter size mismatch")
        for i, port in enumerate(self.outputs):
            if f.numel_out(i) != port.size or not f.sparsity_out(i).is_dense():
                raise KernelError(f"kernel {self.name!r}: output {port.name!r} must be dense")

    @property
    def n_in(self) -> int:
        return sum(p.size for p in self.inputs)

    @property
    def n_out(self) -> int:
        return sum(p.size for p in self.outputs)

    def offsets(self, ports: Sequence[Port]) -> list[int]:
        off, out = 0, []
        for p in ports:
            out.append(off)
            off += p.size
        return out

    def _max(self, attr: str) -> int:
        fs = [self.function] if self.fast is None else [self.function, self.fast]
        return max(int(getattr(g, attr)()) for g in fs)

    @property
    def sz_w(self) -> int:
        """Work doubles of the CasADi function(s) (the wrapper's outputs come after)."""
        return self._max("sz_w")

    @property
    def sz_work(self) -> int:
        return self.sz_w + self.n_out + (1 if self.fast is not None else 0)

    @property
    def rollout_sizes(self) -> tuple[int, int, int]:
        """(state, per-step input, per-step output) sizes of the rollout form."""
        nx = self.inputs[0].size
        return nx, self.n_in - nx, self.n_out - nx

    @property
    def sz_work_rollout(self) -> int:
        return self.sz_work + self.n_in + self.n_out


def cache_dir() -> Path:
    """Where compiled kernels live: ``$REHABCTL_CACHE_DIR`` or ``$XDG_CACHE_HOME/rehabctl``."""
    env = os.environ.get("REHABCTL_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "rehabctl"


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
    f = spec.function
    name = f"{prefix}_{spec.name}"
    in_off = spec.offsets(spec.inputs)
    out_off = spec.offsets(spec.outputs)
    del f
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


# ----------------------------------------------------------------------------- compilation
@cache
def _compiler() -> tuple[str, str] | None:
    """(path, version banner) of the C compiler, or None."""
    if os.environ.get("REHABCTL_KERNELS", "").lower() == "interpreted":
        return None
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if not cc or not shutil.which(cc):
        return None
    try:
        ver = subprocess.run([cc, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    if ver.returncode != 0:
        return None
    return cc, ver.stdout.splitlines()[0] if ver.stdout else ""


_warned = False


def _warn_interpreted(reason: str) -> None:
    global _warned
    if not _warned:
        warnings.warn(
            f"{reason}; rehabctl kernels run in CasADi's interpreter (correct, but ~10-100x "
            "slower). Install a C compiler (e.g. gcc) for real-time performance.",
            CompilerUnavailableWarning,
            stacklevel=3,
        )
        _warned = True


@contextlib.contextmanager
def _exclusive(path: Path) -> Iterator[None]:
    """Hold an exclusive advisory lock on ``path`` (created if missing) — across processes on
    this machine (``fcntl.flock``; where it is missing, e.g. Windows, no lock: the atomic
    rename in :func:`_compile` still keeps the cache valid, builders may just duplicate work)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _compile(source: str, key: str) -> Path:
    """The cached library of ``source`` (compiled if missing). Worker processes that need the
    same kernel at the same time compile it once: the first takes the key's lock file and
    compiles, the others wait for the lock and then find the library."""
    cc, _ = _compiler()  # type: ignore[misc]
    folder = cache_dir() / "kernels"
    lib = folder / f"{key}.so"
    if lib.exists():
        return lib
    folder.mkdir(parents=True, exist_ok=True)
    with _exclusive(folder / f"{key}.lock"):
        if not lib.exists():  # not built by another process while this one waited
            _build(cc, source, key, folder, lib)
    return lib


def _build(cc: str, source: str, key: str, folder: Path, lib: Path) -> None:
    with tempfile.TemporaryDirectory(dir=folder) as tmp:
        src = Path(tmp) / f"{key}.c"
        src.write_text(source)
        out = Path(tmp) / f"{key}.so"
        proc = subprocess.run(
            [cc, *compile_flags(source), str(src), "-o", str(out), "-lm"],
            capture_output=True,
            text=True,
            timeout=900,
        )
        if proc.returncode != 0:
            raise KernelError(f"C compilation failed ({cc}):\n{proc.stderr[-4000:]}")
        shutil.copy(src, folder / f"{key}.c")  # kept for inspection
        os.replace(out, lib)  # atomic: concurrent builders never see a partial library


# ----------------------------------------------------------------------------- calling
try:  # optional C front end (see _fastcall.c); ctypes alone works too, ~5x slower per call
    from . import _fastcall  # type: ignore[attr-defined]
except ImportError:  # pragma: no cover - depends on the installation
    _fastcall = None


def _as_port(port: Port, value) -> NDArray:
    """``value`` as a float64 vector of the port's size, or a ParameterError naming it."""

    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{port.name!r} must be an array of numbers, got {value!r}") from exc
    if arr.shape != (port.size,) and not (port.size == 1 and arr.shape == ()):
        raise ParameterError(f"{port.name!r} must have shape ({port.size},), got {arr.shape}")
    return arr.reshape(port.size)


@dataclass(eq=False)
class Kernel:
    """One kernel bound to its own preallocated buffers.

    Write inputs into ``inputs[name]`` (views into the packed buffer ``in_buf``), call
    ``kernel()`` (returns the status code, see the package doc), read ``outputs[name]``.
    ``params`` is shared by all kernels of one library. No allocation happens per call.
    """

    spec: KernelSpec
    params: NDArray
    backend: str
    in_buf: NDArray = field(init=False)
    out_buf: NDArray = field(init=False)
    inputs: dict[str, NDArray] = field(init=False)
    outputs: dict[str, NDArray] = field(init=False)

    def __post_init__(self) -> None:
        s = self.spec
        self.in_buf = np.zeros(max(s.n_in, 1))
        self.out_buf = np.zeros(max(s.n_out, 1))
        self._work = np.zeros(max(s.sz_work, 1))
        self.inputs = {
            p.name: self.in_buf[o : o + p.size]
            for p, o in zip(s.inputs, s.offsets(s.inputs), strict=True)
        }
        self.outputs = {
            p.name: self.out_buf[o : o + p.size]
            for p, o in zip(s.outputs, s.offsets(s.outputs), strict=True)
        }
        self._fn = None
        self._ptrs: tuple = ()
        self._caller = None
        self._rollout_fn = None

    def _bind(self, cfunc) -> None:
        cfunc.argtypes = [ctypes.c_void_p] * 4
        cfunc.restype = ctypes.c_int
        self._fn = cfunc
        self._ptrs = (
            self.in_buf.ctypes.data,
            self.params.ctypes.data,
            self.out_buf.ctypes.data,
            self._work.ctypes.data,
        )
        if _fastcall is not None:
            s = self.spec
            self._caller = _fastcall.Caller(
                ctypes.cast(cfunc, ctypes.c_void_p).value,
                self.in_buf,
                self.params,
                self.out_buf,
                self._work,
                tuple(s.offsets(s.inputs)),
                tuple(p.size for p in s.inputs),
            )

    def __call__(self) -> int:
        if self._caller is not None:
            return self._caller()
        if self._fn is not None:
            return self._fn(*self._ptrs)
        return self._interpret()

    def call(self, *args) -> int:
        """Copy ``args`` into the first input ports, call, return the status (no allocation
        when the arguments are float64 arrays of the ports' sizes, or floats for size 1)."""
        if self._caller is not None:
            status = self._caller(*args)
            if status > -1000:
                return status
        ports = self.spec.inputs
        if len(args) > len(ports):
            raise TypeError(f"kernel {self.spec.name!r} takes at most {len(ports)} inputs")
        for port, value in zip(ports, args, strict=False):
            self.inputs[port.name][:] = _as_port(port, value)
        return self()

    def rollout(self, x0: NDArray, w: NDArray) -> tuple[NDArray, int, NDArray]:
        """Iterate the kernel ``len(w)`` times from state ``x0`` (rollout specs only).

        Args:
            x0: initial state (the first input port).
            w: per-step values of the other input ports, shape (steps, n_in − n_state).
        Returns:
            (y, status, x): per-step values of the other output ports, shape (steps, ·), the
            status of the first failing step (0 if all succeeded; ``y`` rows after it are 0),
            and the state after the last successful step.
        """
        s = self.spec
        if not s.rollout:
            raise KernelError(f"kernel {s.name!r} was not generated with rollout=True")
        nx, nw, ny = s.rollout_sizes
        x0 = np.ascontiguousarray(x0, dtype=np.float64)
        w = np.ascontiguousarray(w, dtype=np.float64)
        if x0.shape != (nx,) or w.ndim != 2 or w.shape[1] != nw:
            raise KernelError(f"rollout needs x0 ({nx},) and w (steps, {nw})")
        steps = w.shape[0]
        y = np.zeros((steps, ny))
        if self._rollout_fn is not None:
            work = np.zeros(s.sz_work_rollout)
            done = ctypes.c_longlong(0)
            status = self._rollout_fn(
                steps,
                x0.ctypes.data,
                w.ctypes.data,
                self.params.ctypes.data,
                y.ctypes.data,
                work.ctypes.data,
                ctypes.byref(done),
            )
            return y, int(status), work[s.sz_work : s.sz_work + nx].copy()
        self.in_buf[:nx] = x0
        for k in range(steps):
            self.in_buf[nx : s.n_in] = w[k]
            status = self()
            if status:
                return y, status, self.in_buf[:nx].copy()
            y[k] = self.out_buf[nx : s.n_out]
            self.in_buf[:nx] = self.out_buf[:nx]
        return y, 0, self.in_buf[:nx].copy()

    def _interpret(self) -> int:
        s = self.spec
        for i, port in enumerate(s.inputs):
            if port.finite and not np.all(np.isfinite(self.inputs[port.name])):
                return i + 1
        res = s.function(*[self.inputs[p.name] for p in s.inputs], self.params)
        res = res if isinstance(res, list | tuple) else [res]
        vals = [np.asarray(r, dtype=float).ravel(order="F") for r in res]
        if not all(np.all(np.isfinite(v)) for v in vals):
            return _STATUS_NONFINITE_OUTPUT
        for port, v in zip(s.outputs, vals, strict=True):
            self.outputs[port.name][:] = v
        return 0

    def raise_for_status(self, status: int) -> None:
        """Turn a non-zero status into the matching exception."""
        if status > 0:
            port = self.spec.inputs[status - 1].name
            raise NonFiniteInputError(port, f"got {self.inputs[port]}")
        if status == _STATUS_NONFINITE_OUTPUT:
            raise NumericalError(
                f"kernel {self.spec.name!r} produced a non-finite result; output discarded"
            )
        if status != 0:
            raise KernelError(f"kernel {self.spec.name!r} failed with status {status}")


@dataclass(eq=False)
class KernelLibrary:
    """The kernels built from one set of specs, sharing one parameter buffer."""

    kernels: dict[str, Kernel]
    params: NDArray
    backend: str
    path: Path | None
    key: str

    def __getitem__(self, name: str) -> Kernel:
        return self.kernels[name]


def _key(source: str, compiler: tuple[str, str]) -> str:
    h = hashlib.sha256()
    flags = compile_flags(source)
    machine = cpu_id() if any(f.startswith("-march") for f in flags) else ""
    for part in (source, *compiler, " ".join(flags), machine, ca.__version__):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


def build(specs: Sequence[KernelSpec], params: NDArray, backend: str = "auto") -> KernelLibrary:
    """Compile ``specs`` into one library (cached) and bind each to preallocated buffers.

    Args:
        specs: the kernels; all take the same parameter vector.
        params: initial parameter values (copied into the shared buffer).
        backend: ``"auto"`` (compiled if a C compiler works, else interpreted with one
            warning), ``"compiled"`` (error without a compiler) or ``"interpreted"``.
    """
    if backend not in ("auto", "compiled", "interpreted"):
        raise KernelError(f"'backend' must be 'auto', 'compiled' or 'interpreted', got {backend!r}")
    pbuf = np.array(params, dtype=float).copy() if len(params) else np.zeros(1)
    compiler = _compiler() if backend != "interpreted" else None
    if compiler is None and backend == "compiled":
        raise KernelError("backend='compiled' but no working C compiler was found")
    if compiler is None:
        if backend == "auto":
            _warn_interpreted("no working C compiler found")
        kernels = {s.name: Kernel(s, pbuf, "interpreted") for s in specs}
        return KernelLibrary(kernels, pbuf, "interpreted", None, "")
    # The prefix is part of the source, so derive it from a structural hash first.
    probe = hashlib.sha256(
        "|".join(
            s.name + s.function.serialize() + (s.fast.serialize() if s.fast else "") for s in specs
        ).encode()
    ).hexdigest()[:12]
    prefix = f"rc{probe}"
    source = generate_source(specs, prefix)
    key = _key(source, compiler)
    lib_path = _compile(source, key)
    try:
        lib = ctypes.CDLL(str(lib_path))
    except OSError as exc:
        raise KernelError(f"could not load compiled kernel {lib_path}: {exc}") from exc
    kernels = {}
    for s in specs:
        k = Kernel(s, pbuf, "compiled")
        k._bind(getattr(lib, f"{prefix}_{s.name}"))
        if s.rollout:
            fn = getattr(lib, f"{prefix}_{s.name}_rollout")
            fn.argtypes = [ctypes.c_longlong, *([ctypes.c_void_p] * 5), ctypes.c_void_p]
            fn.restype = ctypes.c_int
            k._rollout_fn = fn
        k._lib = lib  # keep the library alive as long as the kernel
        kernels[s.name] = k
    return KernelLibrary(kernels, pbuf, "compiled", lib_path, key)


def export_c(
    specs: Sequence[KernelSpec],
    directory: str | os.PathLike,
    prefix: str,
    params: NDArray | None = None,
    note: str = "",
    fast_paths: bool = True,
) -> tuple[Path, Path]:
    """Write ``prefix.c`` and ``prefix.h``: the kernels as dependency-free C99.

    ``params`` (optional) is written as ``const double prefix_params[]`` for convenience.
    ``fast_paths=False`` writes each kernel that has a fast path (:attr:`KernelSpec.fast`) as
    its full graph alone: the same numbers, no data-dependent branch, so every call costs the
    same — for a real-time loop that budgets the worst case rather than the median (the rare
    calls that take the full graph after the fast one run from cold caches; docs: Kernels).
    """
    if not prefix.isidentifier():
        raise KernelError(f"'prefix' must be a C identifier, got {prefix!r}")
    if not fast_paths:
        specs = [s if s.fast is None else dataclasses.replace(s, fast=None) for s in specs]
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    h = out / f"{prefix}.h"
    c = out / f"{prefix}.c"
    h.write_text(_header_source(specs, prefix, params, note))
    c.write_text(generate_source(specs, prefix, params, header=h.name))
    return c, h
