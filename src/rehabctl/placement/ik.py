"""Inverse kinematics of a site pose with joint limits: q = IK(p) of paper 002 §II.

Why not ``mink`` for the maps. ``mink`` (the maintained differential-IK library for MuJoCo)
solves one QP per iteration with the joint limits as velocity-damper inequalities;
:class:`MinkIK` sets it up as mink's own examples do (a frame task on the site and the
configuration limits, no posture task) with the same error weighting and tolerances as
:class:`PoseIK` below. Measured in one run on this 2-core machine (Panda, handle down; times
depend on the load, compare the ratios):

* warm-started along a serpentine over a 16×16 patch at the 40×40 map's spacing (4.6 cm, each
  point seeded with its neighbour's solution): PoseIK converges on 211 of 256 points, mink on
  210; mink needs 10× the iterations (39 vs 3.9 per point) at about 2× the cost per iteration,
  ~20× the time per point — short of the 2,000 points/s per core the maps need;
* on 200 random targets from the home pose (FK of random configurations with the handle turned
  down, so about half are unreachable; ``rehabctl placement bench``): PoseIK reaches 109 to
  1e-4 m, mink 108; every target mink reached PoseIK reached too; both keep every joint inside
  its limits; the reached poses are within 1e-5 m (median 3e-7 m PoseIK, 3e-6 m mink); 4.2 ms
  vs 58 ms per solve (14×; the unreachable targets run to the iteration limit);
* with a light posture task towards the home pose (cost 1e-3), the set-up this module used
  before, mink converges on 158 of the 256 serpentine points and meets the 1e-5 m stopping
  tolerance on 55 of the random targets (108 without it): the posture task competes with the
  pose target, and it doubles mink's time again.

:class:`PoseIK` is a Levenberg–Marquardt iteration on MuJoCo's own Jacobians (``mj_jacSite``)
with an active set for the limits, 2–4 iterations per warm-started point.

Iteration (one step from q, target (p*, R*) of the site):

* error e = [p* − p(q); w·log(R* R(q)ᵀ)] (world-frame rotation vector, w = ``rotation_weight``
  m/rad), J = [J_p; w·J_ω] the matching 6×n Jacobian;
* damping (Sugihara's choice) λ = ½‖e‖² + λ₀: large far from the target, → λ₀ close to it, so
  the last iterations are Gauss–Newton steps (quadratic convergence);
* secondary task: a step z = −β·n·s²·∇w(q) down the joint-limit index of paper 002 eq. (32),
  w(q) = 1/(2n) Σ ((q_i − q̄_i)/(q_iM − q_im))² (q̄ the range middle, s = π the scale, β =
  ``null_gain``), faded out as the task converges (×min(1, ‖e‖/0.01 m)) so it does not stall the
  final quadratic phase; it moves the redundancy away from the limits while the arm travels;
* step Δq = z + (J_Fᵀ J_F + λ I)⁻¹ J_Fᵀ (e − J_F z) over the *free* joints F (z is thereby
  projected, to first order, onto the null space of the task); a joint sitting at a limit whose
  step points out of the range is removed from F and the step recomputed (active set), the
  step is scaled to ‖Δq‖_∞ ≤ ``max_step`` and q + Δq is clipped to the limits.

Stopping: converged when ‖p* − p‖ ≤ ``position_tol`` and ‖log(R* Rᵀ)‖ ≤ ``rotation_tol``;
failed after ``max_iter`` iterations or when the error has not dropped by 1 % over
``stall_iters`` iterations (a target outside the reachable set makes LM settle at the closest
pose). A converged q with a joint within ``limit_tol`` of a limit is flagged ``at_limit``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dposv as _dposv

from .._validate import positive, scalar, vector
from ..errors import ParameterError
from .arm import Arm, as_arm


@dataclass(frozen=True)
class IKOptions:
    """Tolerances and gains of :class:`PoseIK` (SI units; defaults used for the maps)."""

    position_tol: float = 1e-5  #: m, converged below this position error
    rotation_tol: float = 1e-4  #: rad, converged below this rotation error
    limit_tol: float = 1e-3  #: rad, a joint this close to a limit is "at a limit"
    max_iter: int = 60
    stall_iters: int = 5
    max_step: float = 0.5  #: rad, ‖Δq‖_∞ per iteration
    damping: float = 1e-6  #: λ₀
    rotation_weight: float = 0.5  #: w [m/rad] (a rotation error of 1 rad weighs like 0.5 m)
    null_gain: float = 0.05  #: β of the eq. (32) joint-limit step

    def __post_init__(self) -> None:
        positive("position_tol", self.position_tol)
        positive("rotation_tol", self.rotation_tol)
        scalar("limit_tol", self.limit_tol, low=0.0)
        if not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise ParameterError(f"'max_iter' must be an integer >= 1, got {self.max_iter!r}")
        if not isinstance(self.stall_iters, int) or self.stall_iters < 2:
            raise ParameterError(f"'stall_iters' must be an integer >= 2, got {self.stall_iters!r}")
        positive("max_step", self.max_step)
        positive("damping", self.damping)
        positive("rotation_weight", self.rotation_weight)
        scalar("null_gain", self.null_gain, low=0.0, high=1.0)


@dataclass(frozen=True)
class IKSolution:
    """Result of one IK solve."""

    q: NDArray  #: the final configuration [rad] (inside the limits)
    converged: bool  #: both errors within tolerance
    position_error: float  #: ‖p* − p(q)‖ [m]
    rotation_error: float  #: ‖log(R* R(q)ᵀ)‖ [rad]
    iterations: int
    limit_distance: float  #: min_i distance of q_i to its nearest limit [rad]
    at_limit: bool  #: converged with limit_distance ≤ limit_tol


def rotation_log(R: NDArray) -> NDArray:
    """The rotation vector ω (‖ω‖ ≤ π) with exp([ω]×) = R, robust near 0 and π.

    Args:
        R: A rotation matrix, shape (3, 3).

    Returns:
        ω = angle × axis [rad], shape (3,).
    """
    c = 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)
    v = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = 0.5 * math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if c > -0.99:  # angle < ~172°: the skew part is well conditioned
        th = math.atan2(s, c)
        return v * (0.5 if s < 1e-12 else th / (2.0 * s))
    # near π: the axis from the symmetric part, its sign from the skew part
    th = math.atan2(s, c)
    B = 0.5 * (R + R.T) - c * np.eye(3)
    k = int(np.argmax(np.diag(B)))
    axis = B[:, k] / max(float(np.linalg.norm(B[:, k])), 1e-300)
    if axis @ v < 0.0:
        axis = -axis
    return th * axis


def _spd_solve(H: NDArray, b: NDArray) -> NDArray:
    """x = H⁻¹b for the symmetric positive definite LM matrix (LAPACK dposv: a Cholesky solve,
    4× less call overhead than ``numpy.linalg.solve`` at this size)."""
    _, x, info = _dposv(H, b)
    if info != 0:  # pragma: no cover - H = JᵀJ + λI with λ > 0 is always SPD
        return np.linalg.solve(H, b)
    return x


class PoseIK:
    """Damped least-squares (Levenberg–Marquardt) IK with joint limits (module doc).

    Args:
        robot: a :class:`rehabctl.robots.Robot` or :class:`~rehabctl.placement.arm.Arm`.
        site: the site to place (default: the arm's force site).
        options: :class:`IKOptions`.
    """

    def __init__(self, robot, *, site: str | None = None, options: IKOptions | None = None):
        self.arm: Arm = as_arm(robot, site)
        self.options = options or IKOptions()
        if not isinstance(self.options, IKOptions):
            raise ParameterError(f"'options' must be IKOptions, got {type(self.options)}")
        a = self.arm
        self.data = mujoco.MjData(a.model)
        self.data.qpos[:] = a.qpos0
        self._sid = a.site_id
        nv = a.model.nv
        self._jacp = np.zeros((3, nv))
        self._jacr = np.zeros((3, nv))
        self._lo = np.asarray(a.lower, dtype=np.float64)
        self._hi = np.asarray(a.upper, dtype=np.float64)
        self._mid = 0.5 * (self._lo + self._hi)
        # z = −β n s² ∇w = −β s² (q − q̄)/(q_M − q_m)²  with s = π
        self._null = math.pi**2 / (self._hi - self._lo) ** 2
        self._eye = np.eye(a.n)
        self._model = a.model
        self._qids = np.asarray(a.qpos_ids)
        # views into the MjData buffers (no copies per iteration)
        self._qpos = self.data.qpos
        self._xpos = self.data.site_xpos[self._sid]
        self._xmat = self.data.site_xmat[self._sid].reshape(3, 3)

    # ------------------------------------------------------------------ public
    def solve(
        self, position: ArrayLike, rotation: ArrayLike, seed: ArrayLike | None = None
    ) -> IKSolution:
        """Configuration placing the site at ``position`` [m] with ``rotation`` (3×3).

        Args:
            position: Target position p* of the site [m], shape (3,), world frame.
            rotation: Target rotation R* of the site, a 3×3 rotation matrix (site to world).
            seed: Initial arm configuration [rad], shape (n,); default the arm's home pose;
                clipped into the joint limits first.

        Returns:
            The :class:`IKSolution` (final q [rad], convergence, position/rotation errors [m]/[rad],
            iterations, distance to the limits).
        """
        p = vector("position", position, 3)
        R = np.asarray(rotation, dtype=np.float64)
        if R.shape != (3, 3) or not np.all(np.isfinite(R)):
            raise ParameterError(f"'rotation' must be a finite 3×3 matrix, got {R!r}")
        if np.max(np.abs(R.T @ R - np.eye(3))) > 1e-6 or np.linalg.det(R) < 0:
            raise ParameterError("'rotation' must be a rotation matrix (orthonormal, det +1)")
        q0 = self.arm.home if seed is None else vector("seed", seed, self.arm.n)
        return self.solve_unchecked(p, R, np.clip(q0, self._lo, self._hi))

    def forward(self, q: ArrayLike) -> tuple[NDArray, NDArray]:
        """(p, R) of the site at ``q`` (uses and overwrites :attr:`data`).

        Args:
            q: Arm joint positions [rad], shape (n,).

        Returns:
            The site position [m], shape (3,), and rotation matrix, shape (3, 3), world frame.
        """
        self._set(vector("q", q, self.arm.n))
        return self._xpos.copy(), self._xmat.copy()

    # ------------------------------------------------------------------ the iteration
    def _set(self, q: NDArray) -> None:
        self._qpos[self._qids] = q
        mujoco.mj_kinematics(self._model, self.data)
        mujoco.mj_comPos(self._model, self.data)

    def solve_unchecked(self, p: NDArray, R: NDArray, q: NDArray) -> IKSolution:
        """:meth:`solve` without argument checks.

        On return :attr:`data` holds the kinematics (``mj_kinematics`` + ``mj_comPos``) of the
        returned q.

        Args:
            p: Target site position [m], shape (3,).
            R: Target site rotation matrix, shape (3, 3).
            q: Initial arm configuration [rad], shape (n,), inside the limits.

        Returns:
            The :class:`IKSolution`.
        """
        o = self.options
        beta, max_it = o.null_gain, o.max_iter
        w = o.rotation_weight
        lo, hi, dofs = self._lo, self._hi, self.arm.dof_ids
        n = len(q)
        eye = self._eye
        xpos, xmat = self._xpos, self._xmat
        jacp, jacr = self._jacp, self._jacr
        e = np.empty(6)
        J = np.empty((6, n))
        best = math.inf
        best_it = 0
        q = q.copy()
        it = 0
        while True:
            self._set(q)
            ep = p - xpos
            er = rotation_log(R @ xmat.T)
            pe = math.sqrt(ep @ ep)
            re = math.sqrt(er @ er)
            if pe <= o.position_tol and re <= o.rotation_tol:
                return self._result(q, True, pe, re, it)
            err = pe + w * re
            if err < 0.99 * best:
                best, best_it = err, it
            if it >= max_it or it - best_it >= o.stall_iters:
                return self._result(q, False, pe, re, it)
            it += 1
            mujoco.mj_jacSite(self._model, self.data, jacp, jacr, self._sid)
            J[:3] = jacp[:, dofs]
            J[3:] = jacr[:, dofs]
            J[3:] *= w
            e[:3] = ep
            e[3:] = er
            e[3:] *= w
            ee = e @ e
            lam = 0.5 * ee + o.damping
            fade = min(1.0, math.sqrt(ee) / 0.01)
            z = (-beta * fade) * self._null * (q - self._mid)
            H = J.T @ J + lam * eye
            dq = z + _spd_solve(H, J.T @ (e - J @ z))
            blocked = ((q <= lo) & (dq < 0.0)) | ((q >= hi) & (dq > 0.0))
            if blocked.any():  # active set: freeze joints pushing out of their range
                free = ~blocked
                for _ in range(n):
                    JF = J[:, free]
                    zF = z[free]
                    H = JF.T @ JF + lam * eye[: JF.shape[1], : JF.shape[1]]
                    dq = np.zeros(n)
                    dq[free] = zF + _spd_solve(H, JF.T @ (e - JF @ zF))
                    blocked = ((q <= lo) & (dq < 0.0)) | ((q >= hi) & (dq > 0.0))
                    if not blocked.any():
                        break
                    free &= ~blocked
                    if not free.any():
                        dq[:] = 0.0
                        break
            step = float(np.max(np.abs(dq)))
            if step > o.max_step:
                dq *= o.max_step / step
            q = np.minimum(np.maximum(q + dq, lo), hi)

    def _result(self, q: NDArray, ok: bool, pe: float, re: float, it: int) -> IKSolution:
        dist = float(np.min(np.minimum(q - self._lo, self._hi - q)))
        return IKSolution(
            q=q,
            converged=ok,
            position_error=pe,
            rotation_error=re,
            iterations=it,
            limit_distance=dist,
            at_limit=ok and dist <= self.options.limit_tol,
        )


class MinkIK:
    """The same problem solved with ``mink`` (frame task + configuration limits), for validation.

    Set up as mink's own examples do (``examples/arm_panda.py``: a ``FrameTask`` on the site
    with ``lm_damping=1``, ``mink.solve_ik(..., "daqp", damping=1e-3)`` with the default
    ``ConfigurationLimit``, the update integrated in place until both errors are below the
    tolerances), with the same rotation weight and stopping tolerances as :class:`PoseIK` (so
    both solve the same weighted problem) and up to 200 iterations. No posture task unless
    ``posture_cost`` is given: a posture task towards the home pose competes with the pose
    target (it halves mink's convergence on the benchmark's targets), so the comparison of
    ``rehabctl placement bench`` reports mink both without and with it.
    """

    def __init__(
        self,
        robot,
        *,
        site: str | None = None,
        options: IKOptions | None = None,
        posture_cost: float | None = None,
    ):
        try:
            import mink
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ParameterError("MinkIK needs the 'mink' package (pip install mink)") from exc
        self._mink = mink
        self.arm: Arm = as_arm(robot, site)
        self.options = replace(options or IKOptions(), max_iter=200)
        m = self.arm.model
        self._cfg = mink.Configuration(m, np.array(self.arm.qpos0))
        self._task = mink.FrameTask(
            self.arm.site,
            "site",
            position_cost=1.0,
            orientation_cost=self.options.rotation_weight,
            lm_damping=1.0,
        )
        self._tasks = [self._task]
        self.posture_cost = None if posture_cost is None else positive("posture_cost", posture_cost)
        if self.posture_cost is not None:
            posture = mink.PostureTask(m, cost=self.posture_cost)
            home = np.array(self.arm.qpos0)
            home[self.arm.qpos_ids] = self.arm.home
            posture.set_target(home)
            self._tasks.append(posture)
        self._limits = [mink.ConfigurationLimit(m)]

    def solve(
        self, position: ArrayLike, rotation: ArrayLike, seed: ArrayLike | None = None
    ) -> IKSolution:
        """The same problem as :meth:`PoseIK.solve`, iterated with ``mink.solve_ik``.

        Args:
            position, rotation, seed: As in :meth:`PoseIK.solve`.

        Returns:
            The :class:`IKSolution`, as from :meth:`PoseIK.solve`.
        """
        mink, o = self._mink, self.options
        p = vector("position", position, 3)
        R = np.asarray(rotation, dtype=np.float64)
        q0 = np.array(self.arm.qpos0)
        lo, hi = np.asarray(self.arm.lower), np.asarray(self.arm.upper)
        q0[self.arm.qpos_ids] = np.clip(
            self.arm.home if seed is None else vector("seed", seed, self.arm.n), lo, hi
        )
        self._cfg.update(q0)
        self._task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R), p))
        sid = self.arm.site_id
        it = 0
        while True:
            d = self._cfg.data
            pe = float(np.linalg.norm(p - d.site_xpos[sid]))
            re = float(np.linalg.norm(rotation_log(R @ d.site_xmat[sid].reshape(3, 3).T)))
            q = self._cfg.q[self.arm.qpos_ids].copy()
            if (pe <= o.position_tol and re <= o.rotation_tol) or it >= o.max_iter:
                ok = pe <= o.position_tol and re <= o.rotation_tol
                dist = float(np.min(np.minimum(q - lo, hi - q)))
                return IKSolution(q, ok, pe, re, it, dist, ok and dist <= o.limit_tol)
            v = mink.solve_ik(
                self._cfg, self._tasks, 1.0, "daqp", damping=1e-3, limits=self._limits
            )
            self._cfg.integrate_inplace(v, 1.0)
            it += 1
