"""Timing of the paper 002 controller (guiding fixture + Cartesian impedance) from Python.

* :func:`step_timing` — µs per 1 kHz controller tick, best of ``repeat`` runs of ``number``
  calls, at a state taken from a running trial: the whole tick
  (:meth:`~rehabctl.control.impedance.FixtureImpedanceController.step`: sense → fixture →
  impedance, M and b given) and its parts, the controller's own model (M, b from MuJoCo), and
  one simulated tick of the loop (simulator, controller, patient, logging).
* :func:`trial` — wall time of one Panda-in-the-loop trial, in the format of
  :data:`rehabctl.bench.trials.TRIALS`.

Numbers depend on the machine and its load; compare ratios, not absolute times.
"""

from __future__ import annotations

import time


def _best(fn, number: int, repeat: int) -> float:
    """µs per call (best of ``repeat``)."""
    from .runner import best_ns

    return best_ns(fn, number, repeat) / 1e3


def _setup(duration: float, seed: int = 0):
    """The default trial runner at χ = 500 N/m, δ = 0.02 m and a patient plan of ``duration``."""
    from ..experiments import cobot_fixture as cf

    cfg = cf.default_config()
    runner = cf.TrialRunner(cfg)
    fx = runner.controller.fixture
    fx.chi, fx.delta = 500.0, 0.02
    plan = cfg.patient.plan(runner.path, cfg.s0, duration, cfg.dt, seed=seed)
    return cfg, runner, plan


def _runner(duration: float = 1.0):
    cfg, runner, plan = _setup(duration)
    runner.loop.run(runner.q0, plan, s0=cfg.s0)
    return cfg, runner


def step_timing(number: int = 5000, repeat: int = 7) -> dict:
    """µs per call of the controller tick and its parts (see the module doc).

    Timed at the state reached at the end of a 1 s trial (moving, interacting).

    Args:
        number: Calls per timing run.
        repeat: Runs; the fastest counts.

    Returns:
        µs per call by part (``controller_step_us``, ``sense_us``, ``fixture_step_us``,
        ``impedance_torque_us``, ``kernels_only_us``, ``controller_model_us``,
        ``simulated_tick_us``, ``controller_tick_with_model_us``) and the ``backend``.
    """
    from ..sim.panda import ControllerModel

    cfg, runner = _runner()
    ctl = runner.controller
    imp, fx = ctl.impedance, ctl.fixture
    dyn = ControllerModel(runner.robot)
    r = runner.loop.device.read()  # the state at the end of the 1 s trial (moving, interacting)
    q, dq, w = r.q.copy(), r.dq.copy(), r.wrench.copy()
    M, b = (a.copy() for a in dyn.update(q, dq))
    dt = cfg.dt
    out = ctl.fixture_output
    s_state = fx.state
    sensed = imp.sense(q, dq, w)
    x, f = sensed.x.copy(), sensed.force.copy()
    res = {
        "controller_step_us": _best(lambda: ctl.step(q, dq, w, M, b, dt), number, repeat),
        "sense_us": _best(lambda: imp.sense(q, dq, w), number, repeat),
        "fixture_step_us": _best(lambda: fx.step(x, f, dt, out), number, repeat),
        "impedance_torque_us": _best(
            lambda: imp.torque(q, dq, M, b, out.xd_dot, out.xd_ddot, out.elastic_force, dt),
            number,
            repeat,
        ),
        "kernels_only_us": _best(
            lambda: (imp.kernel("sense")(), fx.kernel("step")(), imp.kernel("control")()),
            number,
            repeat,
        ),
        "controller_model_us": _best(lambda: dyn.update(q, dq), number, repeat),
        "backend": imp.backend,
    }
    fx.reset(*s_state)
    plan = cfg.patient.plan(runner.path, cfg.s0, 2.0, dt, seed=1)
    whole = _best(lambda: runner.loop.run(runner.q0, plan, s0=cfg.s0), 1, 3)
    res["simulated_tick_us"] = whole / plan.steps
    res["controller_tick_with_model_us"] = res["controller_step_us"] + res["controller_model_us"]
    return res


def trial(duration: float = 10.0) -> dict:
    """Wall time of one Panda-in-the-loop trial (χ = 500 N/m, δ = 0.02 m, m = 5, b = 15).

    Args:
        duration: The simulated duration [s].

    Returns:
        The trial table's row (:func:`rehabctl.bench.runner.trial_result`), target 10× real
        time.
    """
    from .runner import trial_result

    cfg, runner, plan = _setup(duration)
    t0 = time.perf_counter()
    runner.loop.run(runner.q0, plan, s0=cfg.s0)
    wall = time.perf_counter() - t0
    return trial_result("cobot-fixture Panda in the loop", duration, wall, {"x_real_time": 10.0})


def main() -> None:  # pragma: no cover - manual use: python -m rehabctl.bench.cobot
    r = step_timing()
    for k, v in r.items():
        print(f"{k:32s} {v:.2f}" if isinstance(v, float) else f"{k:32s} {v}")
    print(trial())


if __name__ == "__main__":  # pragma: no cover
    main()
