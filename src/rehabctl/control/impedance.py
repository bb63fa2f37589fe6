"""Cartesian impedance control of a redundant arm (paper 002 eq. 9–15, 30–32, corrected).

The robot (paper 002 eq. 2) is M(q) q̈ + C(q, q̇) q̇ + g(q) = τ + Jₚᵀ F_h, with F_h the human force
at the grip point. The task is 6-D: the grip position x = p(q) follows the guiding fixture's
reference x_d (eq. 5) with the impedance of eq. (15), and the grip orientation R(q) is held at a
constant R_d (§IV-A: "the orientation of the end-effector has been kept constant").

Control law (eq. 9–10 with the sign fixes; J = [Jₚ; J_ω] is the 6×n geometric Jacobian of the
grip, J† = M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹ its dynamically consistent inverse, Λ = (JM⁻¹Jᵀ)⁻¹):

    τ = M J† (a − J̇q̇) + b(q, q̇) + τ_r,        b = C q̇ + g   (so M J† = Jᵀ Λ)        (9)
    a = [ ẍ_d − M_A⁻¹ ((K_D + C_A) x̃̇ + F_el) ;  −K_o e_o − D_o ω ]                  (10)
    M_A⁻¹ = Jₚ M⁻¹ Jₚᵀ  (the position block of Λ⁻¹),   x̃ = x − x_d,   e_o = log(R R_dᵀ)^∨

Substituting into the robot, J q̈ + J̇ q̇ = a + Λ⁻¹ [F_h; 0], whose position rows are

    M_A x̃̈ + (K_D + C_A) x̃̇ + F_el(x̃) = F_h                                           (15)

exactly (the orientation loop does not enter them). F_el is the fixture's elastic force
(eq. 24–27); the robot pushes the user with −F_el. The law uses no force feedback: F_h enters
eq. (15) through the robot's own dynamics; the measured force only drives the proxy (eq. 7–8).

C_A. Eq. (17)–(20) need x̃̇ᵀ(½Ṁ_A − C_A)x̃̇ = 0, i.e. the symmetric part of C_A must be ½Ṁ_A.
The paper writes "C_A = ½Ṁ_A", which does not *follow* from the skew-symmetry of Ṁ_A − 2C_A (any
C_A = ½Ṁ_A + skew works), but is a valid and the simplest choice, and it is the one made here:
C′_A x̃̇ = M_A⁻¹C_A x̃̇ = −½ (d/dt M_A⁻¹) M_A x̃̇. d/dt M_A⁻¹ is taken as the backward difference of
Jₚ M⁻¹ Jₚᵀ over the last control period (the controller has M(q) but not Ṁ; the first tick after
:meth:`CartesianImpedance.reset` uses 0). ``cartesian_coriolis=False`` drops the term.

Null space (eq. 30–32, corrected). τ_r = (I − Jᵀ J†ᵀ) τ₀ = τ₀ − Jᵀ Λ J M⁻¹ τ₀ with

    τ₀ = −k₀ (∂w/∂q)ᵀ − d₀ q̇,    w(q) = 1/(2n) Σᵢ ((qᵢ − q̄ᵢ)/(q_iM − q_im))²           (31, 32)

Eq. (32) as printed lacks the square (docs/math.md, “the Cartesian impedance”). The damping d₀ q̇ is an addition: the
self-motion is otherwise an undamped oscillator about the minimum of w. Because J M⁻¹ τ_r = 0,
τ_r produces no task acceleration (dynamically consistent), so eq. (15) and the passivity of
eq. (17)–(20) are unaffected. (Eq. 30 prints the torque projector I − JᵀJ†ᵀ; the text's
"I − J†J" is its transpose, the velocity projector.)

Torques are saturated component-wise at ``torque_limits`` (the URDF efforts) and the step is
flagged; a saturated step does not realise eq. (15).

Sign fixes of eq. (10). As printed (+K′_D x̃̇ + F′_el + C′_A x̃̇), eq. (9)–(10) give
x̃̈ − (K′_D + C′_A)x̃̇ − F′_el = M_A⁻¹F_h, the unstable mirror of eq. (11); the three terms enter
with a minus sign. Eq. (10) writes J⁻¹, which does not exist for the 7-joint Panda; J† above
is used (paper eq. 30 uses it too), and the square task (position + orientation) leaves one
null-space direction for eq. (30).

Sensing. :meth:`CartesianImpedance.sense` turns the F/T sensor's wrench (what the flange exerts
on the handle, in the sensor frame; see :mod:`rehabctl.robots.models`) into the operator's
wrench at the grip point, compensating the handle's weight m_h g with the controller's own
kinematics: F̂_h = −R_s f_s − m_h g, T̂_h = −R_s t_s + (c − s) × (R_s f_s), c the grip point and s
the sensor origin. The handle's inertial force m_h a is not compensated (as on a device
without an accelerometer). The controller sees only q, q̇ and this wrench; M(q) and b(q, q̇)
come from the controller's own model and are passed in (this module does not know the
simulator).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import positive, positive_vector, scalar, time_step, vector
from ..constraints.kinematic import so3_log
from ..dynamics.models import spd_solve
from ..errors import ParameterError
from ..kernels import KernelLibrary, KernelLibraryOwner, KernelSpec, Port, build
from .fixture import FixtureOutput, GuidingFixture

#: layout of the shared parameter vector (n = number of joints)
_SCALARS = (
    "orientation_stiffness",
    "orientation_damping",
    "nullspace_gain",
    "nullspace_damping",
    "cartesian_coriolis",
    "handle_mass",
)
CONTROL_INFO = ("saturated", "w", "orientation_error", "torque_ratio")


def _damping_matrix(value: ArrayLike) -> NDArray:
    """K_D from a scalar (d·I), a diagonal (3,) or a symmetric positive definite 3×3."""
    arr = np.array(value, dtype=np.float64)
    if arr.ndim == 0:
        arr = float(arr) * np.eye(3)
    elif arr.shape == (3,):
        arr = np.diag(arr)
    if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
        raise ParameterError(
            f"'damping' must be a number, a (3,) diagonal or a 3×3 matrix, got {value!r}"
        )
    if not np.allclose(arr, arr.T, rtol=0, atol=1e-12 * max(1.0, np.abs(arr).max())):
        raise ParameterError("'damping' (K_D) must be symmetric")
    if np.linalg.eigvalsh(arr).min() <= 0.0:
        raise ParameterError("'damping' (K_D) must be positive definite (K_D > 0, §III-A)")
    return 0.5 * (arr + arr.T)


@dataclass(frozen=True)
class ImpedanceGains:
    """Gains of the Cartesian impedance (none is printed in paper 002; these are ours).

    Attributes:
        damping: K_D of eq. (15) [N·s/m]: a number (isotropic), a (3,) diagonal or a 3×3 SPD
            matrix. 40 N·s/m: ζ ≈ 0.35 tangentially with κ = 1000 N/m and M_A ≈ 3 kg.
        orientation_frequency: ωₒ of the orientation loop e_o″ + 2ζωₒ e_o′ + ωₒ² e_o = 0 [rad/s].
        orientation_zeta: ζ of the orientation loop.
        nullspace_gain: k₀ of eq. (31) [N·m] (w is dimensionless).
        nullspace_damping: d₀ [N·m·s/rad] of the added null-space damping.
        cartesian_coriolis: include C_A = ½Ṁ_A (module doc) in eq. (10).
    """

    damping: float | tuple = 40.0
    orientation_frequency: float = 40.0
    orientation_zeta: float = 1.0
    nullspace_gain: float = 1000.0
    nullspace_damping: float = 2.0
    cartesian_coriolis: bool = True

    def __post_init__(self) -> None:
        _damping_matrix(self.damping)
        positive("orientation_frequency", self.orientation_frequency)
        positive("orientation_zeta", self.orientation_zeta)
        scalar("nullspace_gain", self.nullspace_gain, low=0.0)
        scalar("nullspace_damping", self.nullspace_damping, low=0.0)


def joint_range_objective(q: ArrayLike, ranges: ArrayLike) -> float:
    """w(q) of eq. (32) with the square: 1/(2n) Σ ((qᵢ − q̄ᵢ)/(q_iM − q_im))² (numpy).

    Args:
        q: Joint positions [rad] (n).
        ranges: The joint limits, (n, 2) rows (q_im, q_iM) [rad].

    Returns:
        w(q).
    """
    r = np.asarray(ranges, dtype=np.float64)
    qq = np.asarray(q, dtype=np.float64)
    mid, span = r.mean(axis=1), r[:, 1] - r[:, 0]
    return float(np.sum(((qq - mid) / span) ** 2) / (2 * len(qq)))


class SenseOutput:
    """Views into the sense kernel's outputs (overwritten by the next call): grip position
    ``x`` and velocity ``x_dot`` [m, m/s], operator ``force`` F̂_h [N] and ``torque`` T̂_h about
    the grip point [N·m], world frame."""

    __slots__ = ("force", "torque", "x", "x_dot")

    def __init__(self, outputs: dict[str, NDArray]) -> None:
        self.x, self.x_dot = outputs["x"], outputs["x_dot"]
        self.force, self.torque = outputs["force"], outputs["torque"]


class CartesianImpedance(KernelLibraryOwner):
    """The law of the module doc as two compiled kernels, ``sense`` and ``control``.

    Args:
        fk: CasADi ``fk(q) -> (p[3], R[3×3], J[6×n])`` of the grip point (J = [Jₚ; J_ω], world
            frame), e.g. :meth:`rehabctl.robots.Robot.fk` with ``jacobian=True``.
        sensor_fk: CasADi ``f(q) -> (p_s[3], R_s[3×3])`` of the F/T sensor frame.
        torque_limits: |τᵢ| ≤ ``torque_limits[i]`` [N·m] (the URDF efforts).
        joint_ranges: (n, 2) rows (q_im, q_iM) [rad] for eq. (32).
        orientation: R_d (3×3 rotation) held by the orientation loop.
        gains: :class:`ImpedanceGains`.
        handle_mass: m_h [kg], the mass beyond the sensor (compensated).
        gravity: g [m/s²] in the world frame.
        backend: see :func:`rehabctl.kernels.build`.

    Use :meth:`from_robot` for a :class:`rehabctl.robots.Robot`. Gains and R_d can be changed at
    run time (:meth:`set_gains`, :attr:`orientation`) without recompiling.
    """

    def __init__(
        self,
        fk: ca.Function,
        sensor_fk: ca.Function,
        torque_limits: ArrayLike,
        joint_ranges: ArrayLike,
        orientation: ArrayLike,
        gains: ImpedanceGains | None = None,
        *,
        handle_mass: float = 0.0,
        gravity: ArrayLike = (0.0, 0.0, -9.81),
        backend: str = "auto",
    ) -> None:
        if not isinstance(fk, ca.Function) or fk.n_out() < 3:
            raise ParameterError("'fk' must be a CasADi function q -> (p, R, J)")
        if not isinstance(sensor_fk, ca.Function) or sensor_fk.n_out() < 2:
            raise ParameterError("'sensor_fk' must be a CasADi function q -> (p_s, R_s)")
        n = int(fk.numel_in(0))
        if fk.size_out(2) != (6, n) or sensor_fk.numel_in(0) != n:
            raise ParameterError(f"'fk' must give a 6×{n} Jacobian and 'sensor_fk' take q[{n}]")
        self.n = n
        self.torque_limits = positive_vector("torque_limits", torque_limits, n)
        r = np.array(joint_ranges, dtype=np.float64)
        if r.shape != (n, 2) or not np.all(np.isfinite(r)) or np.any(r[:, 1] <= r[:, 0]):
            raise ParameterError(f"'joint_ranges' must be ({n}, 2) with lower < upper")
        self.joint_ranges = r
        self._slices = self._layout(n)
        self._params = np.zeros(self._slices["_size"])
        self._put("tau_max", self.torque_limits)
        self._put("q_mid", r.mean(axis=1))
        self._put("q_span", r[:, 1] - r[:, 0])
        self._put("handle_mass", scalar("handle_mass", handle_mass, low=0.0))
        self._put("gravity", vector("gravity", gravity, 3))
        self.orientation = orientation
        self.set_gains(gains or ImpedanceGains())
        self._lib: KernelLibrary = build(self._specs(fk, sensor_fk), self._params, backend)
        self._params = self._lib.params
        self._k_sense = self._lib["sense"]
        self._k_control = self._lib["control"]
        self.sensed = SenseOutput(self._k_sense.outputs)
        o = self._k_control.outputs
        self.tau: NDArray = o["tau"]
        self.cartesian_inertia: NDArray = o["cartesian_inertia"]  # M_A, 9 (symmetric)
        self.control_info: NDArray = o["info"]  # CONTROL_INFO of the last torque()
        self._a_prev = np.zeros(9)
        self._rate = 0.0
        self.saturated_steps = 0

    @classmethod
    def from_robot(
        cls,
        robot,
        orientation: ArrayLike | None = None,
        gains: ImpedanceGains | None = None,
        *,
        handle_mass: float | None = None,
        backend: str = "auto",
    ) -> CartesianImpedance:
        """Build from a :class:`rehabctl.robots.Robot` with an F/T handle (``panda()``).

        Args:
            robot: The robot (its model, grip site and F/T sensor).
            orientation: The desired grip orientation R_d (3×3); default: the grip's orientation
                at the robot's home pose.
            gains: The impedance gains (default :class:`ImpedanceGains`).
            handle_mass: The handle's mass [kg] the sensor carries; default: the handle body's
                mass in the robot model.
            backend: See :func:`rehabctl.kernels.build`.

        Returns:
            The impedance controller.
        """
        if robot.sensor_site is None or robot.handle_body is None:
            raise ParameterError(f"robot {robot.name!r} has no F/T sensor and handle")
        fk = robot.fk(jacobian=True)
        if orientation is None:
            orientation = np.array(fk(robot.home)[1])
        if handle_mass is None:
            model = robot.model
            handle_mass = float(model.body_subtreemass[model.body(robot.handle_body).id])
        return cls(
            fk,
            robot.fk(robot.sensor_site),
            robot.torque_limits,
            robot.joint_ranges,
            orientation,
            gains,
            handle_mass=handle_mass,
            gravity=np.asarray(robot.model.opt.gravity, dtype=np.float64),
            backend=backend,
        )

    # ------------------------------------------------------------------ parameters
    @staticmethod
    def _layout(n: int) -> dict[str, slice | int]:
        sizes = [("R_des", 9), ("K_D", 9), *((s, 1) for s in _SCALARS)]
        sizes += [("tau_max", n), ("q_mid", n), ("q_span", n), ("gravity", 3)]
        out: dict[str, slice | int] = {}
        off = 0
        for name, size in sizes:
            out[name] = slice(off, off + size)
            off += size
        out["_size"] = off
        return out

    def _put(self, name: str, value) -> None:
        self._params[self._slices[name]] = value

    def _get(self, name: str) -> NDArray:
        return self._params[self._slices[name]].copy()

    def set_gains(self, gains: ImpedanceGains) -> None:
        """Install new gains (validated; no recompilation).

        Args:
            gains: The new gains.
        """
        if not isinstance(gains, ImpedanceGains):
            raise ParameterError(f"'gains' must be an ImpedanceGains, got {gains!r}")
        w = gains.orientation_frequency
        self._put("K_D", _damping_matrix(gains.damping).ravel(order="F"))
        self._put("orientation_stiffness", w * w)
        self._put("orientation_damping", 2.0 * gains.orientation_zeta * w)
        self._put("nullspace_gain", gains.nullspace_gain)
        self._put("nullspace_damping", gains.nullspace_damping)
        self._put("cartesian_coriolis", 1.0 if gains.cartesian_coriolis else 0.0)
        self.gains = gains

    @property
    def orientation(self) -> NDArray:
        """R_d, the grip orientation held constant (3×3)."""
        return self._get("R_des").reshape(3, 3, order="F")

    @orientation.setter
    def orientation(self, value: ArrayLike) -> None:
        R = np.array(value, dtype=np.float64)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ParameterError(f"'orientation' must be a 3×3 rotation matrix, got {value!r}")
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0:
            raise ParameterError("'orientation' must be a proper rotation matrix (RᵀR = I)")
        self._put("R_des", R.ravel(order="F"))

    @property
    def damping_matrix(self) -> NDArray:
        """K_D (3×3) [N·s/m]."""
        return self._get("K_D").reshape(3, 3, order="F")

    @property
    def handle_mass(self) -> float:
        return float(self._get("handle_mass")[0])

    # ------------------------------------------------------------------ symbolic graph
    def _specs(self, fk: ca.Function, sensor_fk: ca.Function) -> list[KernelSpec]:
        n = self.n
        S = self._slices
        pv = ca.SX.sym("p", S["_size"])
        P = {k: pv[v] for k, v in S.items() if k != "_size"}
        q, dq = ca.SX.sym("q", n), ca.SX.sym("dq", n)
        p_grip, R, J = fk(q)[:3]
        v = ca.mtimes(J, dq)
        return [
            self._sense_spec(P, pv, q, dq, p_grip, v, sensor_fk),
            self._control_spec(P, pv, q, dq, R, J, v),
        ]

    def _sense_spec(self, P, pv, q, dq, p_grip, v, sensor_fk: ca.Function) -> KernelSpec:
        """The ``sense`` kernel: the grip's position ``p_grip`` and twist ``v`` = J q̇, and the
        operator's wrench at the grip (the handle's weight compensated) from the F/T sensor's
        (in the frame of ``sensor_fk``); ``P``, ``pv``: the parameters by name, as one vector."""
        n, S = self.n, self._slices
        wrench = ca.SX.sym("wrench", 6)
        p_s, R_s = sensor_fk(q)[:2]
        f_world = ca.mtimes(R_s, wrench[:3])
        force = -f_world - P["handle_mass"] * P["gravity"]
        torque = -ca.mtimes(R_s, wrench[3:]) + ca.cross(p_grip - p_s, f_world)
        return KernelSpec(
            "sense",
            ca.Function("sense", [q, dq, wrench, pv], [p_grip, v[:3], force, torque]),
            (Port("q", n), Port("dq", n), Port("wrench", 6)),
            (Port("x", 3), Port("x_dot", 3), Port("force", 3), Port("torque", 3)),
            S["_size"],
            doc="grip position/velocity and the operator wrench at the grip (handle weight "
            "compensated) from q, dq and the F/T sensor wrench (sensor frame)",
        )

    def _control_spec(self, P, pv, q, dq, R, J, v) -> KernelSpec:
        """The ``control`` kernel: eq. (9)-(10) with the sign fixes, the orientation held, the
        null-space joint-range objective eq. (30)-(32), the torque saturated; ``R``, ``J``, ``v``:
        the grip's rotation, Jacobian and twist at (q, q̇), the rest as in :meth:`_sense_spec`."""
        n, S = self.n, self._slices
        Mv, bias = ca.SX.sym("M", n * n), ca.SX.sym("bias", n)
        xd_dot, xd_ddot, f_el = (ca.SX.sym(k, 3) for k in ("xd_dot", "xd_ddot", "f_el"))
        a_prev, rate = ca.SX.sym("a_prev", 9), ca.SX.sym("rate")
        M = ca.reshape(Mv, n, n)
        M = 0.5 * (M + M.T)
        R_des = ca.reshape(P["R_des"], 3, 3)
        K_D = ca.reshape(P["K_D"], 3, 3)
        jdqd = ca.jtimes(v, q, dq)  # J̇ q̇ by forward-mode AD
        MinvJt = spd_solve(M, J.T)  # n × 6
        A = ca.mtimes(J, MinvJt)  # Λ⁻¹ = J M⁻¹ Jᵀ
        A = 0.5 * (A + A.T)
        A_pp = A[:3, :3]  # M_A⁻¹
        M_A = spd_solve(A_pp, ca.SX.eye(3))
        M_A = 0.5 * (M_A + M_A.T)
        xe_dot = v[:3] - xd_dot
        A_dot = (ca.reshape(A_pp, 9, 1) - a_prev) * rate
        coriolis = -0.5 * ca.mtimes(ca.reshape(A_dot, 3, 3), ca.mtimes(M_A, xe_dot))  # C′_A x̃̇
        a_pos = (
            xd_ddot
            - ca.mtimes(A_pp, ca.mtimes(K_D, xe_dot) + f_el)
            - P["cartesian_coriolis"] * coriolis
        )
        e_o = so3_log(ca.mtimes(R, R_des.T))
        a_rot = -P["orientation_stiffness"] * e_o - P["orientation_damping"] * v[3:]
        a = ca.vertcat(a_pos, a_rot) - jdqd
        span2 = P["q_span"] * P["q_span"]
        grad_w = (q - P["q_mid"]) / (n * span2)  # ∂w/∂q of eq. (32) with the square
        w = ca.sum1((q - P["q_mid"]) ** 2 / span2) / (2 * n)
        tau0 = -P["nullspace_gain"] * grad_w - P["nullspace_damping"] * dq
        lam = spd_solve(A, a - ca.mtimes(MinvJt.T, tau0))  # Λ (a − J M⁻¹ τ₀)
        tau = ca.mtimes(J.T, lam) + bias + tau0
        tau_max = P["tau_max"]
        clipped = ca.fmin(ca.fmax(tau, -tau_max), tau_max)
        ratio = ca.mmax(ca.fabs(tau) / tau_max)
        info = ca.vertcat(ca.if_else(ratio > 1.0, 1.0, 0.0), w, ca.norm_2(e_o), ratio)
        names = ("q", "dq", "M", "bias", "xd_dot", "xd_ddot", "f_el", "a_prev", "rate")
        sym = [q, dq, Mv, bias, xd_dot, xd_ddot, f_el, a_prev, rate]
        return KernelSpec(
            "control",
            ca.Function(
                "control",
                [*sym, pv],
                [clipped, ca.reshape(M_A, 9, 1), ca.reshape(A_pp, 9, 1), info],
            ),
            tuple(Port(k, int(s.numel())) for k, s in zip(names, sym, strict=True)),
            (
                Port("tau", n),
                Port("cartesian_inertia", 9),
                Port("inverse_inertia", 9),
                Port("info", len(CONTROL_INFO)),
            ),
            S["_size"],
            doc="Cartesian impedance eq. (9)-(15) (sign-corrected, J dynamically consistent), "
            "orientation held, null-space joint-range objective eq. (30)-(32); info = "
            + ", ".join(CONTROL_INFO),
        )

    # ------------------------------------------------------------------ run time
    def reset(self) -> None:
        """Forget the previous M_A⁻¹ (the next :meth:`torque` uses d/dt M_A⁻¹ = 0)."""
        self._rate = 0.0
        self.saturated_steps = 0

    def sense(self, q: ArrayLike, dq: ArrayLike, wrench: ArrayLike) -> SenseOutput:
        """Grip position/velocity and operator wrench from q, q̇ and the F/T reading.

        Args:
            q: Joint positions [rad].
            dq: Joint velocities [rad/s].
            wrench: The F/T reading (6: force then torque, sensor frame) [N, N·m].

        Returns:
            :attr:`sensed` (views, overwritten by the next call).
        """
        k = self._k_sense
        status = k.call(q, dq, wrench)
        if status:
            k.raise_for_status(status)
        return self.sensed

    def torque(
        self,
        q: ArrayLike,
        dq: ArrayLike,
        mass_matrix: ArrayLike,
        bias: ArrayLike,
        xd_dot: ArrayLike,
        xd_ddot: ArrayLike,
        elastic_force: ArrayLike,
        dt: float,
    ) -> NDArray:
        """Joint torques τ (saturated) for the reference velocity and acceleration (ẋ_d, ẍ_d)
        and the elastic force F_el (which carries x_d: F_el = F_el(x − x_d)).

        Args:
            q: joint positions [rad].
            dq: joint velocities [rad/s].
            mass_matrix: M(q), (n, n) symmetric (or its n² entries) [kg·m²].
            bias: b(q, q̇) = C(q, q̇) q̇ + g(q) [N·m].
            xd_dot: the fixture's reference velocity (eq. 5) [m/s].
            xd_ddot: the fixture's reference acceleration [m/s²].
            elastic_force: F_el (eq. 24, saturated) [N].
            dt: control period [s] (for the backward difference of M_A⁻¹).

        Returns:
            :attr:`tau` (a view overwritten by the next call); :attr:`cartesian_inertia` holds M_A
            (3×3 entries) and :meth:`info` the flags.
        """
        h = time_step(dt)
        Mflat = np.asarray(mass_matrix, dtype=np.float64).reshape(-1)
        k = self._k_control
        status = k.call(
            q, dq, Mflat, bias, xd_dot, xd_ddot, elastic_force, self._a_prev, self._rate
        )
        if status:
            k.raise_for_status(status)
        np.copyto(self._a_prev, k.outputs["inverse_inertia"])  # no view per tick
        self._rate = 1.0 / h
        if self.control_info.item(0):
            self.saturated_steps += 1
        return self.tau

    def info(self) -> dict[str, float]:
        """The flags and figures of the last :meth:`torque`.

        Returns:
            ``saturated`` (0/1), ``w`` (eq. 32), ``orientation_error`` ‖e_o‖ [rad],
            ``torque_ratio`` max |τᵢ|/τ_max,i before saturation.
        """
        return {k: float(v) for k, v in zip(CONTROL_INFO, self.control_info, strict=True)}

    def kernel(self, name: str = "control"):
        """The underlying :class:`rehabctl.kernels.Kernel`, for zero-copy loops.

        Args:
            name: ``"sense"`` (grip pose and wrench) or ``"control"`` (the torque law).

        Returns:
            The kernel: write its ``inputs``, call it, read its ``outputs``.
        """
        return self._lib[name]

    def export_c(self, directory: str, prefix: str = "impedance") -> tuple:
        """Write ``prefix.c``/``prefix.h`` (dependency-free C99) with the current parameters.

        Args:
            directory, prefix: As in :func:`rehabctl.kernels.export_c`.

        Returns:
            The paths of the .c and the .h file.
        """
        layout = ", ".join(
            f"{k}: [{v.start}, {v.stop})" for k, v in self._slices.items() if k != "_size"
        )
        note = (
            f"Cartesian impedance (paper 002 eq. 9-15, 30-32, corrected) for n = {self.n} "
            f"joints.\nParameter layout p[i]: {layout} (3x3 matrices column-major)."
        )
        return self._export_library(directory, prefix, note)

    def __repr__(self) -> str:
        return f"CartesianImpedance(n={self.n}, gains={self.gains}, backend={self.backend!r})"


class FixtureImpedanceController:
    """One 1 kHz tick of the paper 002 controller: sense → fixture (eq. 5–8, 24–27) →
    impedance (eq. 9–15, 30–32).

    Args:
        fixture: the guiding fixture (its proxy state is advanced by :meth:`step`).
        impedance: the Cartesian impedance law.

    :meth:`step` takes exactly what a device gives — q, q̇, the F/T wrench — plus M(q) and
    b(q, q̇) from the controller's own model, and returns the joint torques. The fixture's
    outputs of the tick are in :attr:`fixture_output` (at the proxy state before the step),
    the sensed grip state and force in :attr:`sensed`.
    """

    def __init__(self, fixture: GuidingFixture, impedance: CartesianImpedance) -> None:
        if not isinstance(fixture, GuidingFixture):
            raise ParameterError(f"'fixture' must be a GuidingFixture, got {fixture!r}")
        if not isinstance(impedance, CartesianImpedance):
            raise ParameterError(f"'impedance' must be a CartesianImpedance, got {impedance!r}")
        self.fixture, self.impedance = fixture, impedance
        self.fixture_output = FixtureOutput()
        self.sensed = impedance.sensed

    def reset(self, q: ArrayLike, s: float | None = None, s_dot: float = 0.0) -> None:
        """Reset the impedance and put the proxy on the path.

        Args:
            q: The joint configuration [rad].
            s: The proxy's arc length [m]; default: the path point closest to the grip at q
                (:meth:`rehabctl.paths.Path.closest_arc_length`).
            s_dot: The proxy's ṡ [m/s].
        """
        self.impedance.reset()
        if s is None:
            x = self.impedance.sense(q, np.zeros(self.impedance.n), np.zeros(6)).x
            s = self.fixture.path.closest_arc_length(x.copy())
        self.fixture.reset(s, s_dot)

    def step(
        self,
        q: ArrayLike,
        dq: ArrayLike,
        wrench: ArrayLike,
        mass_matrix: ArrayLike,
        bias: ArrayLike,
        dt: float,
    ) -> NDArray:
        """One tick: sense, the fixture's step, the impedance's torque.

        Args:
            q: Joint positions [rad].
            dq: Joint velocities [rad/s].
            wrench: The F/T reading (6, sensor frame) [N, N·m].
            mass_matrix: M(q) [kg·m²].
            bias: b(q, q̇) = C(q, q̇) q̇ + g(q) [N·m].
            dt: The control period [s].

        Returns:
            The joint torques for this tick (a view, overwritten by the next call).
        """
        sensed = self.impedance.sense(q, dq, wrench)
        out = self.fixture.step(sensed.x, sensed.force, dt, self.fixture_output)
        return self.impedance.torque(
            q, dq, mass_matrix, bias, out.xd_dot, out.xd_ddot, out.elastic_force, dt
        )
