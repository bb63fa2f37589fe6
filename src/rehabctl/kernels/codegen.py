"""Code generation, compilation, caching and calling of CasADi kernels (see package doc)."""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import hashlib
import os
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
from .csource import _header_source, generate_source
from .spec import _STATUS_NONFINITE_OUTPUT, KernelSpec, Port

CFLAGS = ("-std=c99", "-fno-fast-math", "-ffp-contract=off")  # code generation
SHARED_FLAGS = ("-fPIC", "-shared")  # linkage of the kernel libraries


def opt_flag(source: str) -> str:
    """Optimisation level by source size.

    -O3 for small kernels (the 3-D ellipse step gains ~10 %), -O2 for large straight-line
    kernels, where -O3 only adds compile time (measured: a 14-DoF relative-pose RK4 step, 640 kB
    of C, 10 s at -O2 and 11 s at -O3, same speed). -O1 would halve compile time again but slows
    the safety filter's compare-and-select chains twofold (2.1 vs 0.9 µs on the 14-DoF case).

    Args:
        source: The C source to compile.

    Returns:
        ``"-O3"`` or ``"-O2"``.
    """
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

    Returns:
        The flags the compiler in use accepts (empty without a compiler).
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
    """The CPU model and feature flags (Linux ``/proc/cpuinfo``), or the platform's name.

    Returns:
        Text identifying the CPU, part of the kernel cache key.
    """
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
    """Every flag a kernel library is compiled with.

    Args:
        source: The C source (its size picks the optimisation level, :func:`opt_flag`).
        shared: True for a shared library; False gives the same code generation for an
            executable (the C benchmarks).

    Returns:
        The compiler flags, in order.
    """
    return [opt_flag(source), *arch_flags(), *(SHARED_FLAGS if shared else ()), *CFLAGS]


def cache_dir() -> Path:
    """Where compiled kernels live: ``$REHABCTL_CACHE_DIR`` or ``$XDG_CACHE_HOME/rehabctl``.

    Returns:
        The cache folder (not created here).
    """
    env = os.environ.get("REHABCTL_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "rehabctl"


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
        """Copy ``args`` into the first input ports and call the kernel.

        No allocation when the arguments are float64 arrays of the ports' sizes, or floats for
        size 1.

        Args:
            *args: The inputs, in port order (the parameter vector is shared and not passed).

        Returns:
            The status: 0 on success, ``i > 0`` when input port ``i`` (1-based) held NaN/inf, −1
            when a result was not finite (then the outputs are left untouched).
        """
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
        """Turn a non-zero status of :meth:`call` into the matching exception.

        Args:
            status: The status returned by :meth:`call`.

        Raises:
            NonFiniteInputError: Naming the input port that held NaN/inf.
            NumericalError: When a result was not finite.
            KernelError: For any other non-zero status.
        """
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

    Returns:
        The kernels by name, sharing one parameter buffer.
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

    ``fast_paths=False`` writes each kernel that has a fast path (:attr:`KernelSpec.fast`) as
    its full graph alone: the same numbers, no data-dependent branch, so every call costs the
    same — for a real-time loop that budgets the worst case rather than the median (the rare
    calls that take the full graph after the fast one run from cold caches; docs: Kernels).

    Args:
        specs: The kernels to write.
        directory: The folder (created if missing).
        prefix: The prefix of the files and of every C symbol.
        params: Written as ``const double prefix_params[]`` for convenience (optional).
        note: Text for the header's comment.
        fast_paths: Whether kernels keep their fast paths.

    Returns:
        The paths of the .c and the .h file.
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


class KernelLibraryOwner:
    """What an object that runs its kernels from one :class:`KernelLibrary` (``_lib``) shares:
    the backend they run on and writing them out as C."""

    _lib: KernelLibrary

    @property
    def backend(self) -> str:
        """``"compiled"`` or ``"interpreted"``: how the kernels run."""
        return self._lib.backend

    def _export_library(
        self, directory: str, prefix: str, note: str, specs: Sequence[KernelSpec] | None = None
    ) -> tuple[Path, Path]:
        """:func:`export_c` of the library's kernels (or of ``specs``) with its current
        parameters.

        Args:
            directory: The folder to write into.
            prefix: The C symbols' and the files' prefix.
            note: The header's note.
            specs: The kernels to write (default: all of the library's).

        Returns:
            The paths of the .c and the .h file.
        """
        if specs is None:
            specs = [k.spec for k in self._lib.kernels.values()]
        return export_c(specs, directory, prefix, self._lib.params, note)
