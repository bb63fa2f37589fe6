"""Adversarial input streams and the invariants every safety-filtered run must satisfy.

Shared by the property tests (``tests/test_safety_fuzz.py``, which let hypothesis choose the
segments) and ``rehabctl soak`` (which draws them from a seeded generator for 10⁷ steps).

A *scenario* is a sequence of segments; each segment is a kind of trouble for a number of
cycles: NaN, ±inf, ±1e9, single-sample spikes, sign flips every cycle, frozen sample ids,
readings off the command, constraint strength flipping every cycle or out of [0, 1], stop
requests, resets. Runs go through the compiled rollout kernels (C), so 10⁵ steps take well
under a second.

:func:`check` states the invariants: every output finite; lower ≤ θ ≤ upper; |θ̇| ≤ V;
|Δθ̇/Δt| ≤ A; |Δθ̈| ≤ J; |u| and |τ| within their bounds; every change of the proposal or of a
valid sample is flagged; a stop begins in the cycle its cause is complete (an independent
re-count of the guard's counters) and reaches rest within ``config.stop_cycles`` cycles.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from numpy.typing import NDArray

from ..kernels import KernelSpec, Port, build
from .config import SafetyConfig
from .controller import SafeController, pack_inputs, split_outputs
from .events import N_KERNEL_KINDS, EventKind
from .filter import SafetyFilter, _max, initial_state, proposal_ok
from .invariants import (  # noqa: F401
    Report,
    _bad_offset,
    _check_limits,
    _check_silent,
    _check_stops,
    _check_triggers,
    _expected_stop_bits,
    check,
    readings_bad,
)
from .scenarios import (  # noqa: F401
    EXTRA_KINDS,
    KINDS,
    WRENCH_KINDS,
    Scenario,
    Segment,
    build_scenario,
    random_segments,
)


# ----------------------------------------------------------------------------- harnesses
class FilterHarness:
    """The standalone :class:`SafetyFilter` around a mass–damper admittance, as one rollout.

    Per cycle: guard → proposal = exact ZOH step of m θ̈ + b θ̇ = τ from the command, plus an
    adversarial disturbance (on θ and on θ̇, NaN/inf/1e9 allowed) → limit. The readings are the
    command plus an adversarial offset. This fuzzes the limiter against a controller that
    misbehaves in every way.
    """

    def __init__(self, filt: SafetyFilter, mass: NDArray, damping: NDArray) -> None:
        self.filter = filt
        cfg = filt.config
        n = cfg.n
        lay, play = filt.state_layout, filt.param_layout
        f_guard, f_limit = filt.functions()
        s = ca.SX.sym("state", lay.size)
        # per cycle: wrench, sample id, reading offsets (θ, θ̇), stop, reset, disturbance (θ, θ̇)
        w = ca.SX.sym("w", 5 * n + 3)
        p = ca.SX.sym("p", play.size)
        wrench, sid = w[:n], w[n]
        rel_x, rel_v = w[n + 1 : 2 * n + 1], w[2 * n + 1 : 3 * n + 1]
        stop, reset = w[3 * n + 1], w[3 * n + 2]
        dx, dv = w[3 * n + 3 : 4 * n + 3], w[4 * n + 3 : 5 * n + 3]
        x0, v0 = s[lay.slices["x"]], s[lay.slices["v"]]  # as after a reset (x kept, v is ±0)
        s1, tau, fl1 = f_guard(s, wrench, sid, x0 + rel_x, v0 + rel_v, stop, reset, p)
        x1, v1 = s1[lay.slices["x"]], s1[lay.slices["v"]]
        m, b = np.asarray(mass, float), np.asarray(damping, float)
        dt = cfg.cycle_time
        decay = np.exp(-b / m * dt)
        phi = (1.0 - decay) * m / b
        th_p = x1 + phi * v1 + (dt - phi) * tau / b + dx
        dth_p = decay * v1 + (1.0 - decay) * tau / b + dv
        s2, x2, v2, fl2 = f_limit(s1, th_p, dth_p, p)
        ok = proposal_ok(th_p, dth_p)
        k = N_KERNEL_KINDS  # merged flags: active if either stage was, values added
        flags = ca.vertcat(_max(fl1[:k], fl2[:k]), fl1[k:] + fl2[k:])
        y = ca.vertcat(
            x2, v2, tau, tau, ca.if_else(ok, th_p, x2), ca.if_else(ok, dth_p, v2), flags, s2
        )
        spec = KernelSpec(
            "harness",
            ca.Function("harness", [s, w, p], [s2, y]),
            (Port("state", lay.size), Port("w", 5 * n + 3, finite=False)),
            (Port("state", lay.size), Port("y", int(y.shape[0]))),
            play.size,
            doc="standalone safety filter around a mass-damper, for fuzzing",
            rollout=True,
        )
        self._lib = build([spec], filt.params, filt._lib.backend)
        self.kernel = self._lib["harness"]

    def run(self, state0: NDArray, sc: Scenario) -> dict[str, NDArray]:
        """One scenario through the filter's compiled rollout.

        Args:
            state0: The filter's state before the first cycle.
            sc: The scenario.

        Returns:
            The per-cycle outputs by name.
        """
        w = np.hstack(
            [
                sc.wrench,
                sc.sample_id[:, None],
                sc.theta_m,
                sc.dtheta_m,
                sc.stop[:, None],
                sc.reset[:, None],
                sc.disturbance,
            ]
        )
        y, status, _ = self.kernel.rollout(state0, w)
        # the controller's column layout, with the rollout status in front
        return {"status": np.array(status), **split_outputs(y, self.filter.n)}


def controller_inputs(sc: Scenario, command0: tuple[NDArray, NDArray]) -> NDArray:
    """Rollout inputs for a :class:`SafeController`.

    Readings are absolute there, so an offset scenario becomes 'reading = a point in the
    workspace' (valid under the default tolerance) unless the offset is adversarial
    (NaN/±inf/1e9, kept as is).

    Args:
        sc: The scenario.
        command0: The command (θ, θ̇) at the start.

    Returns:
        The rows of :func:`~rehabctl.safety.controller.pack_inputs`.
    """
    th = np.where(_bad_offset(sc.theta_m), sc.theta_m, command0[0])
    dth = np.where(_bad_offset(sc.dtheta_m), sc.dtheta_m, 0.0)
    n = sc.wrench.shape[1]
    return pack_inputs(n, sc.wrench, sc.sample_id, th, dth, sc.gamma, sc.stop, sc.reset)


# ----------------------------------------------------------------------------- targets & soak
class Target:
    """Something to fuzz: a configured filter or controller, a way to run a scenario, and the
    initial positions worth trying (random, at the braking margin, singular points)."""

    def __init__(self, name: str, cfg: SafetyConfig, runner, special: Sequence[NDArray] = ()):
        self.name = name
        self.config = cfg
        self._runner = runner
        self.special = [np.asarray(s, float) for s in special]

    def sample_x0(self, rng: np.random.Generator) -> NDArray:
        """A start position: a special one (singular points, a quarter of the time), one at
        the braking margin, or uniform within the margin bounds.

        Args:
            rng: The random generator.

        Returns:
            θ₀.
        """
        cfg = self.config
        lo, hi = cfg.margin_bounds
        r = rng.uniform()
        if self.special and r < 0.25:
            return self.special[int(rng.integers(len(self.special)))]
        if r < 0.4:  # right at the braking margin
            return np.where(rng.uniform(size=cfg.n) < 0.5, lo, hi)
        return rng.uniform(lo, hi)

    def run(self, sc: Scenario, x0: NDArray) -> tuple[dict[str, NDArray], NDArray]:
        """One scenario from θ₀.

        Args:
            sc: The scenario.
            x0: The start position.

        Returns:
            (the per-cycle outputs, the state before the first cycle).
        """
        return self._runner(sc, x0)

    @property
    def stop_cycles(self) -> int:
        return self.config.stop_cycles

    def trial(self, rng: np.random.Generator, length: int) -> tuple[Report, NDArray]:
        """One fuzzed run of ``length`` cycles from a sampled start.

        Args:
            rng: The random generator (segments, seed and start).
            length: Cycles.

        Returns:
            (the report of :func:`check`, the start).
        """
        sc = build_scenario(self.config, random_segments(rng, length), int(rng.integers(2**31)))
        x0 = self.sample_x0(rng)
        out, s0 = self.run(sc, x0)
        return check(self.config, out, s0, sc, readings_bad(sc)), x0


def _controller_target(name, ctrl, cfg, special=()) -> Target:
    safe = SafeController(ctrl, cfg, backend="auto")

    def runner(sc: Scenario, x0: NDArray):
        safe.reset(x0)
        s0 = safe.state
        out = safe.rollout(controller_inputs(sc, safe.command))
        out["status"] = np.array(0)
        return out, s0

    t = Target(name, cfg, runner, special)
    t.controller = safe
    return t


def _filter_target(name, cfg, mass, damping) -> Target:
    harness = FilterHarness(SafetyFilter(cfg), mass, damping)

    def runner(sc: Scenario, x0: NDArray):
        s0 = initial_state(cfg, x0)
        return harness.run(s0, sc), s0

    return Target(name, cfg, runner)


#: The targets this layer builds from the controller cases of :mod:`rehabctl.control.presets`
#: and the torque layer; the benchmarks add the ones that need the simulator or an experiment
#: (:mod:`rehabctl.bench.soak`).
TARGETS = ("filter", "ellipse", "ellipse-mp", "box-exp", "sine14", "cobot-filter")


def make_target(name: str) -> Target:
    """A fuzz target of this layer.

    The standalone filter around a misbehaving controller, the paper's ellipse (started at its
    singular centre among others; no max_correction on the controller), the same with the
    Moore–Penrose inverse, a flat region whose gradient vanishes far away (exp profile), the
    14-DoF Table I case, and the torque safety layer around a misbehaving torque controller
    (``cobot-filter``).

    Args:
        name: One of :data:`TARGETS`.

    Returns:
        The target, ready for :func:`soak`.

    Raises:
        ValueError: For a name not in :data:`TARGETS`.
    """
    from .. import constraints
    from ..control import VirtualConstraintController
    from ..control.presets import ellipse, sine14
    from ..dynamics import MassDamper
    from . import presets

    if name == "filter":
        return _filter_target(name, presets.ellipse(), np.full(3, 10.0), np.full(3, 15.0))
    if name in ("ellipse", "ellipse-mp"):
        # the controllers' own kernels are not needed: SafeController compiles its own graph
        case = ellipse("interpreted", "dynamic" if name == "ellipse" else "moore-penrose")
        centre = np.array([0.0, -0.45, 0.0])  # ∇h₁ = 0 with h₁ = −1 (docs/math.md, “Masked rows”)
        return _controller_target(name, case.controller, presets.ellipse(), [centre])
    if name == "box-exp":
        box = constraints.Box([-0.1, -0.55, -0.05], [0.1, -0.35, 0.05], profile="exp", scale=0.05)
        ctrl = VirtualConstraintController(
            MassDamper([10.0] * 3, [15.0] * 3), box, (25.0, 10.0), 1.0, backend="interpreted"
        )
        far = np.array([0.35, -0.1, 0.15])  # far outside: the exp rows are masked (∇h → 0)
        return _controller_target(name, ctrl, presets.ellipse(), [far])
    if name == "sine14":
        case = sine14("interpreted")
        return _controller_target(name, case.controller, presets.sine14(), [case.theta])
    if name == "cobot-filter":
        from .torque_fuzz import filter_target

        return filter_target()
    raise ValueError(f"unknown fuzz target {name!r}; known: {TARGETS}")


@dataclass
class SoakResult:
    target: str
    steps: int = 0
    runs: int = 0
    stops: int = 0
    max_stop_cycles: int = 0
    stop_cycles_bound: int | None = 0  # None: the target states no fixed bound
    violations: list[str] = field(default_factory=list)
    flag_cycles: NDArray = field(default_factory=lambda: np.zeros(N_KERNEL_KINDS, np.int64))
    seconds: float = 0.0

    def as_dict(self) -> dict:
        """The result as JSON values (at most 20 violations listed, all counted).

        Returns:
            The figures by name, the event cycles by kind.
        """
        return {
            "target": self.target,
            "steps": self.steps,
            "runs": self.runs,
            "stops": self.stops,
            "max_stop_cycles": self.max_stop_cycles,
            "stop_cycles_bound": self.stop_cycles_bound,
            "violations": self.violations[:20],
            "n_violations": len(self.violations),
            "event_cycles": {
                EventKind(i).name: int(c) for i, c in enumerate(self.flag_cycles) if c
            },
            "seconds": self.seconds,
        }


def soak(
    target: Target, steps: int, seed: int = 0, run_length: int = 5000, progress=None
) -> SoakResult:
    """Run ``steps`` fuzzed cycles through ``target`` and check every invariant of :func:`check`.

    Each run of ``run_length`` cycles starts with a fresh reset and random segments.

    Args:
        target: What to fuzz.
        steps: Cycles in total.
        seed: Seed of the runs.
        run_length: Cycles per run.
        progress: Called with the cycles of each finished run (optional).

    Returns:
        The totals and every violation.
    """
    import time

    rng = np.random.default_rng(seed)
    res = SoakResult(target.name, stop_cycles_bound=target.stop_cycles)
    t0 = time.perf_counter()
    while res.steps < steps:
        length = int(min(run_length, steps - res.steps))
        rep, x0 = target.trial(rng, length)
        res.steps += rep.steps
        res.runs += 1
        res.stops += rep.stops
        res.max_stop_cycles = max(res.max_stop_cycles, rep.max_stop_cycles)
        res.flag_cycles += rep.flag_cycles.astype(np.int64)
        res.violations += [f"run {res.runs} (x0 {x0.tolist()}): {v}" for v in rep.violations]
        if progress is not None:
            progress(length)
    res.seconds = time.perf_counter() - t0
    return res


def run_soak(
    steps: int,
    targets: Sequence[str],
    seed: int = 0,
    console=None,
    make: Callable[[str], Target] = make_target,
) -> list[SoakResult]:
    """:func:`soak` over several targets, ``steps`` cycles in total.

    Args:
        steps: Fuzzed cycles in total, shared evenly between the targets.
        targets: Names of the targets, run in this order with seeds ``seed``, ``seed + 1``, ….
        seed: Seed of the first target.
        console: A rich console for a progress bar (None: no output).
        make: Builds a target from its name (this layer's :func:`make_target` by default;
            :func:`rehabctl.bench.soak.make_target` knows the simulator's targets too).

    Returns:
        One result per target, in order.
    """
    per = max(1, steps // max(1, len(targets)))
    results = []
    if console is None:
        for i, name in enumerate(targets):
            results.append(soak(make(name), per, seed + i))
        return results
    from ..cli_checks import progress_bar

    with progress_bar(console, thousands=True) as bar:
        for i, name in enumerate(targets):
            task = bar.add_task(f"{name}: compiling", total=per)
            tgt = make(name)
            bar.update(task, description=name)
            results.append(
                soak(tgt, per, seed + i, progress=lambda k, task=task: bar.update(task, advance=k))
            )
    return results


def soak_table(results: Sequence[SoakResult]):
    """A rich table of soak results.

    Args:
        results: The results, one per target.

    Returns:
        The table.
    """
    from rich.table import Table

    table = Table(title="rehabctl soak — fuzzed cycles through the safety layer")
    for col in (
        "target",
        "steps",
        "runs",
        "stops",
        "max stop cycles",
        "bound",
        "violations",
        "µs/step",
    ):
        table.add_column(col, justify="left" if col == "target" else "right")
    for r in results:
        table.add_row(
            r.target,
            f"{r.steps:,}",
            str(r.runs),
            str(r.stops),
            str(r.max_stop_cycles),
            "—" if r.stop_cycles_bound is None else str(r.stop_cycles_bound),
            ("[red]" if r.violations else "[green]") + str(len(r.violations)),
            f"{1e6 * r.seconds / max(r.steps, 1):.2f}",
        )
    return table
