"""Compiled kernels: CasADi graph → C → shared library, called on preallocated buffers.

* :class:`KernelSpec` — one CasADi function with named, packed input and output ports.
* :func:`build` — generates C for a set of specs, compiles it with the system C compiler into
  a shared library cached by content hash (``cache_dir()``), and returns callable
  :class:`Kernel` objects; without a working compiler it falls back to CasADi's interpreter
  with one warning.
* :func:`export_c` — the same code as a dependency-free ``.c``/``.h`` pair.

Calling convention of every generated function (also documented in the exported header)::

    int PREFIX_NAME(const double *in, const double *p, double *out, double *work);

``in`` packs the input ports, ``p`` the parameter vector, ``out`` the output ports, ``work``
is scratch of ``PREFIX_NAME_SZ_WORK`` doubles. Returns 0 on success; ``i > 0`` when input port
``i`` (1-based) holds NaN/inf; −1 when a result was not finite. On any non-zero return ``out``
is left untouched.
"""

from .codegen import Kernel, KernelLibrary, KernelLibraryOwner, build, cache_dir, export_c
from .spec import KernelSpec, Port

__all__ = [
    "Kernel",
    "KernelLibrary",
    "KernelLibraryOwner",
    "KernelSpec",
    "Port",
    "build",
    "cache_dir",
    "export_c",
]
