"""What a kernel is: its CasADi function, its named ports, its status codes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca

from ..errors import (
    KernelError,
)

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
        """The start of each port in its packed buffer.

        Args:
            ports: The ports, in buffer order (e.g. :attr:`inputs`).

        Returns:
            The offsets [doubles], one per port.
        """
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
