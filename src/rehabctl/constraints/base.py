"""The constraint interface: h(θ; p) ∈ Rᵏ as a CasADi expression, Ω = {θ : h(θ) = 0}.

A constraint only states h. Its Jacobian J = ∂h/∂θ and the drift term (∂(Jθ̇)/∂θ)θ̇ are
obtained by automatic differentiation; the drift is the second directional derivative of h
along θ̇ (forward over forward mode), which is much cheaper than differentiating the product
Jθ̇ (docs/math.md, “Eq. (12)”). Numeric parameters (centres, radii, snapshots…) enter through a
parameter vector ``p``, so the generated code depends only on the structure and a constraint can
be changed at run time (e.g. the relative-pose snapshot of paper 000 §III-B) without recompiling.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from functools import cached_property

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import runtime_vector, vector
from ..errors import ParameterError


def directional_derivatives(h: ca.SX, theta: ca.SX, dtheta: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(J, J θ̇, (∂(Jθ̇)/∂θ) θ̇) of h with respect to θ, along the symbol θ̇.

    Args:
        h: The expression (k).
        theta: The symbol θ (n).
        dtheta: The symbol θ̇ (n).

    Returns:
        J (k×n), ḣ (k) and the drift (k), by AD.
    """
    J = ca.jacobian(h, theta)
    hdot = ca.jtimes(h, theta, dtheta)
    drift = ca.jtimes(hdot, theta, dtheta)
    return J, hdot, drift


class Constraint(ABC):
    """A smooth constraint h: Rⁿ → Rᵏ, 1 ≤ k ≤ n, with numeric parameters ``params``.

    Subclasses implement :meth:`expression`. Numeric helpers (``h``, ``jacobian``, ``drift``)
    evaluate the same graph through CasADi; they are for analysis and tests, not real-time loops
    (a controller compiles the graph into a kernel).
    """

    def __init__(
        self,
        n: int,
        k: int,
        params: ArrayLike = (),
        row_names: Sequence[str] | None = None,
    ) -> None:
        if not isinstance(n, int | np.integer) or n < 1:
            raise ParameterError(
                f"'n' (number of coordinates) must be a positive integer, got {n!r}"
            )
        if not isinstance(k, int | np.integer) or k < 1:
            raise ParameterError(f"'k' (number of rows of h) must be a positive integer, got {k!r}")
        if k > n:
            raise ParameterError(f"a constraint needs k <= n rows, got k = {k} > n = {n}")
        self.n = int(n)
        self.k = int(k)
        p = vector("params", params) if np.size(params) else np.zeros(0)
        p.setflags(write=False)
        self._params = p
        names = list(row_names) if row_names is not None else [f"h{i + 1}" for i in range(self.k)]
        if len(names) != self.k:
            raise ParameterError(f"'row_names' must have k = {self.k} entries, got {len(names)}")
        self.row_names: tuple[str, ...] = tuple(names)

    # -- the one thing a subclass provides -------------------------------------------------
    @abstractmethod
    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """h(θ; p) as a CasADi expression.

        Args:
            theta: Symbolic θ (n).
            p: Symbolic parameters (n_params).

        Returns:
            h, shape (k, 1).
        """

    def derivatives(
        self, theta: ca.SX, dtheta: ca.SX, p: ca.SX
    ) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """(h, J, ḣ, (∂(Jθ̇)/∂θ) θ̇) as CasADi expressions — what the control laws consume.

        The default differentiates :meth:`expression` by AD (J by ``jacobian``, ḣ and the
        drift by forward-over-forward ``jtimes``). Subclasses with cheaper closed forms (the
        kinematic constraints: geometric Jacobians and a bias-acceleration recursion) override
        it; the tests check every override against this default.

        Args:
            theta: Symbolic θ (n).
            dtheta: Symbolic θ̇ (n).
            p: Symbolic parameters.

        Returns:
            h (k), J (k×n), ḣ = J θ̇ (k) and the drift (k).
        """
        h = ca.SX(self.expression(theta, p))
        J, hdot, drift = directional_derivatives(h, theta, dtheta)
        return h, J, hdot, drift

    #: Whether h can have critical points (∇h_i = 0) where h_i ≠ 0 — the centre of a sphere,
    #: circle or ellipse, the extrema of a user's h. Where one is, the controllers need the
    #: second-order information of :meth:`curvature_along` to move the state off it.
    has_critical_points: bool = True

    def curvature_along(self, theta: ca.SX, p: ca.SX, e: ca.SX) -> ca.SX | None:
        """The rows' Hessians applied to a direction: [∇²h_i(θ) e]ᵀ.

        At a critical point of h_i with h_i ≠ 0 the gradient vanishes, so a gradient law has
        no direction to push; ∇²h_i e is the direction in which ∇h_i grows fastest away from
        it along e (the controllers' escape, :mod:`rehabctl.control.vcac`). By AD of
        :meth:`expression` (forward over reverse).

        Args:
            theta: Symbolic θ (n).
            p: Symbolic parameters.
            e: Symbolic direction (n).

        Returns:
            Shape (k, n), or ``None`` for constraints without critical points where h ≠ 0
            (:attr:`has_critical_points`).
        """
        if not self.has_critical_points:
            return None
        h = ca.SX(self.expression(theta, p))
        return ca.jacobian(ca.jtimes(h, theta, e), theta)

    # -- structure and parameters ----------------------------------------------------------
    @property
    def params(self) -> NDArray:
        """Numeric parameter vector (read-only); see :meth:`with_params`."""
        return self._params

    @property
    def n_params(self) -> int:
        return int(self._params.shape[0])

    def structure_key(self) -> str:
        """Identifies the generated code: the serialised graph of h, independent of p's values.

        Returns:
            The key.
        """
        return self._graph.serialize()

    def __and__(self, other: Constraint) -> Stack:
        return Stack([self, other])

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n={self.n}, k={self.k})"

    # -- numeric evaluation ----------------------------------------------------------------
    @cached_property
    def _graph(self) -> ca.Function:
        th = ca.SX.sym("theta", self.n)
        dth = ca.SX.sym("dtheta", self.n)
        p = ca.SX.sym("p", self.n_params)
        h, J, hdot, drift = (ca.SX(e) for e in self.derivatives(th, dth, p))
        if h.shape != (self.k, 1):
            raise ParameterError(
                f"{type(self).__name__}.expression must return shape ({self.k}, 1), got {h.shape}"
            )
        return ca.Function("constraint", [th, dth, p], [h, J, hdot, drift])

    def _eval(self, theta: ArrayLike, dtheta: ArrayLike | None) -> list[NDArray]:
        th = runtime_vector("theta", theta, self.n)
        dth = np.zeros(self.n) if dtheta is None else runtime_vector("dtheta", dtheta, self.n)
        return [np.array(o) for o in self._graph(th, dth, self._params)]

    def derivative_error(self, theta: ArrayLike, dtheta: ArrayLike) -> dict[str, float]:
        """Max |difference| of (h, J, ḣ, drift) between :meth:`derivatives` and AD of
        :meth:`expression` at one state.

        The check for a closed-form override (0 for the default; rounding, ~1e-15, for a correct
        override).

        Args:
            theta: θ (n).
            dtheta: θ̇ (n).

        Returns:
            The largest difference of each of h, J, ḣ and the drift, by name.
        """
        th = runtime_vector("theta", theta, self.n)
        dth = runtime_vector("dtheta", dtheta, self.n)
        ths, dths = ca.SX.sym("theta", self.n), ca.SX.sym("dtheta", self.n)
        p = ca.SX.sym("p", self.n_params)
        ad = Constraint.derivatives(self, ths, dths, p)
        f = ca.Function("ad", [ths, dths, p], list(ad))
        ref = [np.array(o) for o in f(th, dth, self._params)]
        own = self._eval(th, dth)
        names = ("h", "J", "hdot", "drift")
        return {
            k: float(np.max(np.abs(a - b), initial=0.0))
            for k, a, b in zip(names, own, ref, strict=True)
        }

    def h(self, theta: ArrayLike) -> NDArray:
        """h(θ), numerically.

        Args:
            theta: θ (n).

        Returns:
            h, shape (k,).
        """
        return self._eval(theta, None)[0].ravel()

    def jacobian(self, theta: ArrayLike) -> NDArray:
        """J = ∂h/∂θ, numerically.

        Args:
            theta: θ (n).

        Returns:
            J, shape (k, n).
        """
        return self._eval(theta, None)[1].reshape(self.k, self.n)

    def hdot(self, theta: ArrayLike, dtheta: ArrayLike) -> NDArray:
        """ḣ = J θ̇, numerically.

        Args:
            theta: θ (n).
            dtheta: θ̇ (n).

        Returns:
            ḣ, shape (k,).
        """
        return self._eval(theta, dtheta)[2].ravel()

    def drift(self, theta: ArrayLike, dtheta: ArrayLike) -> NDArray:
        """(∂(Jθ̇)/∂θ) θ̇, the velocity-product part of ḧ, numerically.

        Args:
            theta: θ (n).
            dtheta: θ̇ (n).

        Returns:
            The drift, shape (k,).
        """
        return self._eval(theta, dtheta)[3].ravel()

    def with_params(self, params: ArrayLike) -> Constraint:
        """A copy with another parameter vector (same structure, so kernels are reused).

        Args:
            params: The new parameters (n_params).

        Returns:
            The copy.
        """
        new = object.__new__(type(self))
        new.__dict__.update({k: v for k, v in self.__dict__.items() if k != "_graph"})
        p = vector("params", params, self.n_params)
        p.setflags(write=False)
        new._params = p
        return new


class Implicit(Constraint):
    """A constraint from a user expression: ``Implicit(lambda x: x[0]**2 + x[1]**2 - 1, n=2)``.

    Args:
        fn: ``fn(theta)`` or, when ``params`` is given, ``fn(theta, p)``, returning a CasADi
            expression (or a list of them) of the symbolic θ — use ``casadi`` functions
            (``ca.sin``, ``ca.sumsqr``, …), not numpy. Any smooth curve or surface, any k ≤ n.
        n: number of coordinates of θ.
        params: optional numeric parameters passed to ``fn`` as a symbolic vector.
        row_names: labels of the rows of h (figures, reports).
    """

    def __init__(
        self,
        fn,
        n: int,
        params: ArrayLike = (),
        row_names: Sequence[str] | None = None,
    ) -> None:
        if not callable(fn):
            raise ParameterError(f"'fn' must be callable, got {fn!r}")
        self._fn = fn
        self._with_p = bool(np.size(params))
        th = ca.SX.sym("theta", int(n)) if isinstance(n, int | np.integer) and n > 0 else None
        if th is None:
            raise ParameterError(f"'n' must be a positive integer, got {n!r}")
        p = ca.SX.sym("p", int(np.size(params)))
        try:
            out = self._call(th, p)
        except Exception as exc:  # the user's expression: say where it failed
            raise ParameterError(
                f"'fn' could not be evaluated on a symbolic theta of length {n}: {exc}"
            ) from exc
        super().__init__(int(n), int(out.shape[0]), params, row_names)

    def _call(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        out = self._fn(theta, p) if self._with_p else self._fn(theta)
        if isinstance(out, list | tuple):
            out = ca.vertcat(*out)
        out = ca.SX(out)
        if out.shape[1] != 1:
            if out.shape[0] == 1:
                out = out.T
            else:
                raise ParameterError(f"'fn' must return a vector, got shape {out.shape}")
        return out

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """h = fn(θ, p), the user's function, made a column.

        Args:
            theta: The symbol θ ``fn`` is called on.
            p: The parameter symbols passed to ``fn``.

        Returns:
            fn's result as a (k, 1) column.
        """
        return self._call(theta, p)


class Stack(Constraint):
    """Several constraints on the same θ as one: h = [h¹; h²; …], parameters concatenated."""

    def __init__(self, constraints: Sequence[Constraint]) -> None:
        parts: list[Constraint] = []
        for c in constraints:
            if not isinstance(c, Constraint):
                raise ParameterError(f"Stack takes Constraint objects, got {c!r}")
            parts.extend(c.parts if isinstance(c, Stack) else [c])
        if not parts:
            raise ParameterError("Stack needs at least one constraint")
        ns = {c.n for c in parts}
        if len(ns) != 1:
            raise ParameterError(f"stacked constraints must share n, got n = {sorted(ns)}")
        self.parts = tuple(parts)
        names = [name for c in parts for name in c.row_names]
        super().__init__(
            parts[0].n,
            sum(c.k for c in parts),
            np.concatenate([c.params for c in parts]),
            names,
        )

    def expression(self, theta: ca.SX, p: ca.SX) -> ca.SX:
        """The rows of every stacked constraint, in order.

        Args:
            theta: θ, shared by all parts.
            p: All parts' parameters, concatenated in order.

        Returns:
            The stacked h (k = Σ k_i).
        """
        rows, offset = [], 0
        for c in self.parts:
            rows.append(c.expression(theta, p[offset : offset + c.n_params]))
            offset += c.n_params
        return ca.vertcat(*rows)

    def derivatives(self, theta: ca.SX, dtheta: ca.SX, p: ca.SX):
        """Each stacked constraint's own :meth:`~Constraint.derivatives`, rows in order.

        Args:
            theta: θ, shared by all parts.
            dtheta: θ̇, likewise.
            p: All parts' parameters, concatenated in order.

        Returns:
            The four stacked terms (h, J, ḣ, drift).
        """
        parts, offset = [], 0
        for c in self.parts:  # each part's own (possibly closed-form) derivatives
            parts.append(c.derivatives(theta, dtheta, p[offset : offset + c.n_params]))
            offset += c.n_params
        return tuple(ca.vertcat(*[d[i] for d in parts]) for i in range(4))

    @property
    def has_critical_points(self) -> bool:  # type: ignore[override]
        return any(c.has_critical_points for c in self.parts)

    def curvature_along(self, theta: ca.SX, p: ca.SX, e: ca.SX) -> ca.SX | None:
        """Each stacked constraint's rows, in order (zero rows for one without critical points).

        Args:
            theta: θ, shared by all parts.
            p: All parts' parameters, concatenated in order.
            e: The direction the Hessians are applied to.

        Returns:
            The stacked (k, n) rows, or ``None`` when no part has critical points.
        """
        if not self.has_critical_points:
            return None
        rows, offset = [], 0
        for c in self.parts:
            H = c.curvature_along(theta, p[offset : offset + c.n_params], e)
            rows.append(ca.SX.zeros(c.k, self.n) if H is None else H)
            offset += c.n_params
        return ca.vertcat(*rows)


def stack(*constraints: Constraint) -> Stack:
    """Stack constraints: ``stack(plane, sphere)`` has the rows of both.

    Args:
        *constraints: Constraints on the same n.

    Returns:
        The stack.
    """
    return Stack(constraints)
