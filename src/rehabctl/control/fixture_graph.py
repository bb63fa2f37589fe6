"""The guiding fixture's symbolic graph (paper 002 eq. 5–8, 24–27; the proxy, the elastic
terms, the storage function and the path), as kernel specs for :class:`~.fixture.GuidingFixture`.

Every quantity is a CasADi expression of the state (s, ṡ), the handle position x, the measured
force and the parameter vector ``p`` (named by :data:`PARAMS`).
"""

from __future__ import annotations

import casadi as ca

from ..kernels import KernelSpec, Port
from ..paths import Path

PARAMS = (
    "mass",
    "damping",
    "chi",
    "delta",
    "kappa",
    "max_force",
    "max_tangential_force",
    "force_range",
    "f_assist",
)
INFO = (
    "s_ddot",
    "tangential_force",
    "normal_deviation",
    "tangential_deviation",
    "barrier_saturated",
    "breached",
    "tangential_saturated",
    "force_clipped",
    "at_end",
    "laps",
)
_ERROR_RANGE = 10.0  # m: no handle is ten metres off its path
_TINY = 1e-300  # floor of scale factors (keeps 0/0 out of every branch)
_KAPPA_FLOOR = 1e-12  # κ = 0 is allowed; the saturation length uses max(κ, this)


def _max3(v: ca.SX) -> ca.SX:
    return ca.fmax(ca.fmax(ca.fabs(v[0]), ca.fabs(v[1])), ca.fabs(v[2]))


def _clip_norm(v: ca.SX, limit) -> tuple[ca.SX, ca.SX]:
    """(v scaled down to ‖v‖ = limit if longer, whether it was). The norm is taken of v/max|v_i|,
    so a reading as large as 1e308 cannot overflow it."""
    scale = ca.fmax(_max3(v), _TINY)
    unit = v / scale
    norm = ca.norm_2(unit)
    longer = scale * norm > limit
    return ca.if_else(longer, (limit / ca.fmax(norm, _TINY)) * unit, v), longer


def elastic_terms(xt: ca.SX, t: ca.SX, p: dict[str, ca.SX]) -> dict[str, ca.SX]:
    """Eq. (24)–(27) with saturation, as CasADi expressions of x̃ (3) and the unit tangent t.

    Computed on x̃ scaled by its largest component, so no finite x̃ overflows to NaN.

    Args:
        xt: x̃ = x − x_d, the deviation from the proxy point, (3,) [m].
        t: The unit tangent t̂ of the path at the proxy, (3,).
        p: The fixture's parameters by name (at least ``chi``, ``delta``, ``kappa``,
            ``max_force``, ``max_tangential_force``), CasADi scalars.

    Returns:
        The force ``F`` (= F_par + F_perp) [N], its parts ``F_par``, ``F_perp``, ``f_par``,
        ``x_perp`` [m], the scalar deviations ``y`` = t̂ᵀx̃ and ``z`` = ‖x̃_⊥‖ [m], the
        potentials ``U_par``, ``U_perp`` [J] and the saturation flags (0/1), by name.
    """
    chi, delta, kappa = p["chi"], p["delta"], p["kappa"]
    fmax, ftmax = p["max_force"], p["max_tangential_force"]
    scale = ca.fmax(_max3(xt), _TINY)
    xh = xt / scale
    yh = ca.dot(t, xh)
    ph = xh - t * yh  # x̃_⊥ / scale
    nh = ca.norm_2(ph)
    y = scale * yh
    z = scale * nh
    normal = ph / ca.fmax(nh, _TINY)  # unit normal direction (0 when x̃_⊥ = 0)
    d2 = delta * delta
    zs = 2.0 * fmax * delta / (chi * delta + ca.sqrt(chi * chi * d2 + 4.0 * fmax * fmax))
    inside = z < zs
    zc = ca.fmin(z, zs)
    f_perp = ca.if_else(inside, chi * d2 * zc / (d2 - zc * zc), fmax)  # eq. (26), saturated
    u_zs = -0.5 * chi * d2 * ca.log1p(-zs * zs / d2)
    U_perp = ca.if_else(inside, -0.5 * chi * d2 * ca.log1p(-zc * zc / d2), u_zs + fmax * (z - zs))
    ylim = ftmax / ca.fmax(kappa, _KAPPA_FLOOR)
    yc = ca.fmin(ca.fmax(y, -ylim), ylim)
    f_par = kappa * yc  # eq. (25), saturated at ±max_tangential_force
    lin = ca.fabs(y) <= ylim
    U_par = ca.if_else(lin, 0.5 * kappa * yc * yc, ftmax * ca.fabs(y) - 0.5 * kappa * ylim * ylim)
    F_par = f_par * t
    F_perp = f_perp * normal
    return {
        "F": F_par + F_perp,
        "F_par": F_par,
        "F_perp": F_perp,
        "f_par": f_par,
        "x_perp": scale * ph,
        "y": y,
        "z": z,
        "U_par": U_par,
        "U_perp": U_perp,
        "barrier_saturated": ca.if_else(inside, 0.0, 1.0),
        "breached": ca.if_else(z >= delta, 1.0, 0.0),
        "tangential_saturated": ca.if_else(lin, 0.0, 1.0),
    }


def fixture_specs(path: Path, integrator: str) -> list[KernelSpec]:
    """The fixture's four kernels: one proxy step, the elastic terms, the storage, the path.

    Args:
        path: The arc-length path φ(s) of the fixture.
        integrator: ``"zoh"`` (exact for constant force) or ``"rk4"`` for eq. (7).

    Returns:
        The specs ``step``, ``elastic``, ``storage`` and ``path``, in that order.
    """
    L = path.length
    path_fn = path.casadi_function("arc_length_path")
    pv = ca.SX.sym("p", len(PARAMS))
    p = {name: pv[i] for i, name in enumerate(PARAMS)}
    state = ca.SX.sym("state", 2)
    x = ca.SX.sym("x", 3)
    force = ca.SX.sym("force", 3)
    dt_in = ca.SX.sym("dt")
    s, sd = state[0], state[1]
    m, b, fa = p["mass"], p["damping"], p["f_assist"]

    def geometry(sv):
        phi, d1, d2 = path_fn(sv)
        return phi, d1, d2, d1 / ca.norm_2(d1)

    phi, d1, d2, t = geometry(s)
    # measured force, scaled down to force_range if beyond it (a faulty reading)
    fc, clipped = _clip_norm(force, p["force_range"])
    f_tan = ca.dot(t, fc)  # eq. (8)
    acc = (f_tan + fa - b * sd) / m  # eq. (7)
    s1, sd1 = _proxy_step(geometry, s, sd, fc, f_tan, acc, p, ca.fmax(dt_in, 0.0), integrator)
    s1c, sd1c, at_end, laps, acc_out = _path_ends(s, sd, s1, sd1, acc, L, path.closed)
    xd_dot = d1 * sd  # eq. (5) and below
    xd_ddot = d2 * sd * sd + d1 * acc_out
    # A position error beyond _ERROR_RANGE is a faulty reading (it also breaches the band):
    # scale it down so the norms below cannot overflow (x itself may be as large as 1e308).
    err, _ = _clip_norm(x - phi, _ERROR_RANGE)
    el = elastic_terms(err, t, p)
    info = ca.vertcat(
        acc_out,
        f_tan,
        el["z"],
        el["y"],
        el["barrier_saturated"],
        el["breached"],
        el["tangential_saturated"],
        ca.if_else(clipped, 1.0, 0.0),
        at_end,
        laps,
    )
    step = KernelSpec(
        "step",
        ca.Function(
            "step",
            [state, x, force, dt_in, pv],
            [ca.vertcat(s1c, sd1c), phi, xd_dot, xd_ddot, el["F"], t, info],
        ),
        (Port("state", 2), Port("x", 3), Port("force", 3), Port("dt", 1)),
        (
            Port("state", 2),
            Port("x_d", 3),
            Port("xd_dot", 3),
            Port("xd_ddot", 3),
            Port("elastic_force", 3),
            Port("tangent", 3),
            Port("info", len(INFO)),
        ),
        len(PARAMS),
        doc=f"one {integrator} step of the proxy (eq. 7-8); outputs at the state "
        "before the step; info = " + ", ".join(INFO),
    )
    s_in = ca.SX.sym("s")
    elastic = _elastic_spec(geometry, s_in, x, pv, p)
    storage = _storage_spec(state, x, pv, d1, d2, t, sd, m, el)
    return [step, elastic, storage, _path_spec(path_fn, s_in, pv)]


def _proxy_step(geometry, s, sd, fc, f_tan, acc, p, dt, integrator: str):
    """(s, ṡ) after one step of eq. (7) with the force held: exact (``zoh``) or RK4 along the
    path's tangent."""
    m, b, fa = p["mass"], p["damping"], p["f_assist"]
    if integrator == "zoh":
        alpha = b / m
        em1 = ca.expm1(-alpha * dt)  # E − 1 ∈ (−1, 0]
        v_ss = (f_tan + fa) / b
        sd1 = v_ss + (1.0 + em1) * (sd - v_ss)
        s1 = s + v_ss * dt - (sd - v_ss) * em1 / alpha
        return s1, sd1

    def rhs(sv, vv):
        tv = geometry(sv)[3]
        return vv, (ca.dot(tv, fc) + fa - b * vv) / m

    k1 = (sd, acc)
    k2 = rhs(s + 0.5 * dt * k1[0], sd + 0.5 * dt * k1[1])
    k3 = rhs(s + 0.5 * dt * k2[0], sd + 0.5 * dt * k2[1])
    k4 = rhs(s + dt * k3[0], sd + dt * k3[1])
    s1 = s + dt / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
    sd1 = sd + dt / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
    return s1, sd1


def _path_ends(s, sd, s1, sd1, acc, L, closed: bool):
    """The step at the path's ends: wrapped with a lap count on a closed path; on an open one
    held at the end it crossed (ṡ = 0, ``at_end``), with no acceleration while resting against
    it. Returns (s, ṡ, at_end, laps, s̈)."""
    if closed:
        laps = ca.floor(s1 / L)
        s1c = ca.fmin(ca.fmax(s1 - L * laps, 0.0), L)
        return s1c, sd1, ca.SX(0.0), laps, acc
    out_of_range = ca.logic_or(s1 > L, s1 < 0.0)
    s1c = ca.fmin(ca.fmax(s1, 0.0), L)
    sd1c = ca.if_else(out_of_range, 0.0, sd1)
    at_end = ca.if_else(out_of_range, 1.0, 0.0)
    laps = ca.SX(0.0)
    pushed_out = ca.logic_or(
        ca.logic_and(ca.logic_and(s >= L, acc > 0), sd >= 0),
        ca.logic_and(ca.logic_and(s <= 0.0, acc < 0), sd <= 0),
    )
    acc_out = ca.if_else(pushed_out, 0.0, acc)  # resting against an end
    return s1c, sd1c, at_end, laps, acc_out


def _elastic_spec(geometry, s_in, x, pv, p) -> KernelSpec:
    """Eq. (24)–(27) with saturation at a given s (the ``elastic`` kernel)."""
    phi_s, _, _, t_s = geometry(s_in)
    el_s = elastic_terms(x - phi_s, t_s, p)
    return KernelSpec(
        "elastic",
        ca.Function(
            "elastic",
            [s_in, x, pv],
            [
                el_s["F"],
                ca.vertcat(el_s["U_par"], el_s["U_perp"]),
                ca.vertcat(
                    el_s["z"],
                    el_s["y"],
                    el_s["barrier_saturated"],
                    el_s["breached"],
                    el_s["tangential_saturated"],
                ),
            ],
        ),
        (Port("s", 1), Port("x", 3)),
        (Port("force", 3), Port("potential", 2), Port("info", 5)),
        len(PARAMS),
        doc="eq. (24)-(27) with saturation; info = z, y, barrier_saturated, breached, "
        "tangential_saturated",
    )


def _storage_spec(state, x, pv, d1, d2, t, sd, m, el) -> KernelSpec:
    """The storage function of eq. (17) and its parts, with the curvature power (module doc of
    :mod:`.fixture`)."""
    x_dot = ca.SX.sym("x_dot", 3)
    inertia_v = ca.SX.sym("inertia", 9)
    inertia = ca.reshape(inertia_v, 3, 3)
    xe_dot = x_dot - d1 * sd
    t_dot = sd * (d2 - t * ca.dot(t, d2)) / ca.norm_2(d1)  # d t̂/dt
    curv_power = ca.dot(el["f_par"] * el["x_perp"] - el["y"] * el["F_perp"], t_dot)
    k_proxy = 0.5 * m * sd * sd
    k_err = 0.5 * ca.dot(xe_dot, ca.mtimes(inertia, xe_dot))
    return KernelSpec(
        "storage",
        ca.Function(
            "storage",
            [state, x, x_dot, inertia_v, pv],
            [
                ca.vertcat(
                    k_proxy + k_err + el["U_par"] + el["U_perp"],
                    k_proxy,
                    k_err,
                    el["U_par"],
                    el["U_perp"],
                    curv_power,
                )
            ],
        ),
        (Port("state", 2), Port("x", 3), Port("x_dot", 3), Port("inertia", 9)),
        (Port("values", 6),),
        len(PARAMS),
        doc="storage function eq. (17): total, proxy kinetic, error kinetic, U_par, "
        "U_perp, curvature power",
    )


def _path_spec(path_fn, s_in, pv) -> KernelSpec:
    """φ(s), φ′(s), φ″(s) of the arc-length path (the ``path`` kernel)."""
    phi_p, d1_p, d2_p = path_fn(s_in)
    return KernelSpec(
        "path",
        ca.Function("path", [s_in, pv], [phi_p, d1_p, d2_p]),
        (Port("s", 1),),
        (Port("phi", 3), Port("dphi", 3), Port("ddphi", 3)),
        len(PARAMS),
        doc="phi(s), phi'(s), phi''(s) of the arc-length path",
    )
