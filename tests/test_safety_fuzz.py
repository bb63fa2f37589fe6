"""Fuzzing the safety layer: every controller driven with random, adversarial and malformed
inputs through the compiled rollouts (C), checked by :func:`rehabctl.safety.fuzz.check`:

no non-finite output; lower ≤ θ ≤ upper; |θ̇| ≤ V; |θ̈| ≤ A; |Δθ̈| ≤ J per cycle (to rounding,
see the tolerances in ``check``); |u|, |τ| within their bounds; no change of the proposal
without an event; a stop begins in the very cycle its cause is complete (an independent
re-count of the counters) and reaches rest within ``config.stop_cycles`` cycles.

Targets: the standalone filter around a controller that itself misbehaves (NaN, ±inf, 1e9
proposals), the paper's ellipse (dynamic and Moore–Penrose; started at its singular centre
among others; no max_correction on the controller), a flat region whose gradient vanishes far
away, and the 14-DoF Table I case. Segments: NaN, ±inf, 1e9 N, spikes, sign flips every
cycle, frozen samples, out-of-range and denormal values, bad readings, γ flipping every cycle
or invalid, stop requests and resets. ``rehabctl soak`` runs the same at 10⁷ steps.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rehabctl.bench.soak import TARGETS, make_target
from rehabctl.safety import fuzz

STEPS_PER_EXAMPLE = 2500
STEPS = {"total": 0}  # fuzzed cycles run by this module (printed at the end with -s)
_TARGETS: dict[str, fuzz.Target] = {}


def target(name: str) -> fuzz.Target:
    if name not in _TARGETS:
        _TARGETS[name] = make_target(name)
    return _TARGETS[name]


@pytest.fixture(scope="module", autouse=True)
def _report_steps():
    yield
    print(f"\n[test_safety_fuzz] fuzzed cycles: {STEPS['total']:,}")


segment = st.builds(
    fuzz.Segment,
    st.sampled_from(fuzz.KINDS),
    st.integers(1, 700),
    st.floats(0.0, 1.0, allow_nan=False),
)


@st.composite
def scenarios(draw):
    """Segments filling exactly STEPS_PER_EXAMPLE cycles (the tail is smooth operation)."""
    segs = draw(st.lists(segment, min_size=1, max_size=12))
    out, total = [], 0
    for s in segs:
        if total >= STEPS_PER_EXAMPLE:
            break
        length = min(s.length, STEPS_PER_EXAMPLE - total)
        out.append(fuzz.Segment(s.kind, length, s.level))
        total += length
    if total < STEPS_PER_EXAMPLE:
        out.append(fuzz.Segment("smooth", STEPS_PER_EXAMPLE - total))
    return out


def run_and_check(name: str, segs, seed: int, x0_seed: int) -> None:
    tgt = target(name)
    sc = fuzz.build_scenario(tgt.config, segs, seed)
    x0 = tgt.sample_x0(np.random.default_rng(x0_seed))
    out, s0 = tgt.run(sc, x0)
    rep = fuzz.check(tgt.config, out, s0, sc, fuzz.readings_bad(sc))
    STEPS["total"] += rep.steps
    assert rep.ok, f"{name}, x0 = {x0.tolist()}, segments = {segs}: {rep.violations}"


@pytest.mark.parametrize("name", ["filter", "ellipse", "ellipse-mp", "box-exp"])
@settings(max_examples=12, deadline=None)
@given(segs=scenarios(), seed=st.integers(0, 2**31 - 1), x0_seed=st.integers(0, 2**31 - 1))
def test_fuzzed_streams_keep_every_invariant(name, segs, seed, x0_seed):
    run_and_check(name, segs, seed, x0_seed)


@settings(max_examples=6, deadline=None)
@given(segs=scenarios(), seed=st.integers(0, 2**31 - 1), x0_seed=st.integers(0, 2**31 - 1))
def test_fuzzed_streams_keep_every_invariant_14dof(segs, seed, x0_seed):
    run_and_check("sine14", segs, seed, x0_seed)


@pytest.mark.parametrize("name", [t for t in TARGETS if not t.startswith("cobot")])
def test_seeded_soak(name):
    """The soak's own generator (random segments, fresh reset every 5000 cycles); the torque
    layer's targets (cobot-*) are tested in tests/test_torque_safety.py."""
    steps = 10_000 if name in ("sine14", "relpose14") else 40_000
    res = fuzz.soak(target(name), steps, seed=2024)
    STEPS["total"] += res.steps
    assert not res.violations, res.violations[:5]
    assert res.stops > 0 and res.max_stop_cycles <= res.stop_cycles_bound


def test_total_fuzzed_cycles():
    """At least 10⁵ fuzzed cycles in this module (when it runs as a whole)."""
    if STEPS["total"] == 0:
        pytest.skip("run the whole module to count")
    assert STEPS["total"] >= 100_000
