"""Fuzz scenarios: random segments of malformed, adversarial and ordinary inputs (NaN, ±inf, 1e9,
spikes, sign flips, frozen samples, bad readings, γ flipping, stops and resets), built into
per-cycle arrays for a run."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from .config import SafetyConfig

WRENCH_KINDS = (
    "smooth",  # band-limited forces within the rated force
    "nan",  # NaN in some components
    "inf",  # ±inf in some components
    "huge",  # ±1e9
    "spike",  # single-sample spikes of 1e2..1e9 on smooth forces
    "sign_flip",  # ±(rated..range) alternating every cycle
    "frozen",  # the sample id does not change
    "out_of_range",  # just beyond the sensor range
    "step",  # steps within the sensor range
    "zero",
    "denormal",  # values of ~1e-310
)

EXTRA_KINDS = ("gamma_flip", "gamma_bad", "reading_bad", "stop", "reset")

KINDS = WRENCH_KINDS + EXTRA_KINDS


@dataclass(frozen=True)
class Segment:
    """``length`` cycles of trouble ``kind``; ``level`` in [0, 1] scales its magnitude."""

    kind: str
    length: int
    level: float = 0.5


@dataclass
class Scenario:
    """Per-cycle inputs of one run (numpy arrays, one row per cycle)."""

    wrench: NDArray
    sample_id: NDArray
    theta_m: NDArray  # reading as an offset from the command (NaN/inf allowed)
    dtheta_m: NDArray
    gamma: NDArray
    stop: NDArray
    reset: NDArray
    disturbance: NDArray  # added to the proposal of the standalone-filter harness (2n)
    segments: list[Segment] = field(default_factory=list)

    @property
    def steps(self) -> int:
        return int(self.wrench.shape[0])


def random_segments(rng: np.random.Generator, steps: int) -> list[Segment]:
    """Segments covering ``steps`` cycles, kinds drawn uniformly (for the soak).

    Args:
        rng: The random generator (kinds, lengths of 1–399 cycles and levels).
        steps: Cycles to cover.

    Returns:
        The segments, in order; their lengths sum to ``steps``.
    """
    out, total = [], 0
    while total < steps:
        length = int(min(steps - total, rng.integers(1, 400)))
        out.append(Segment(str(rng.choice(KINDS)), length, float(rng.uniform())))
        total += length
    return out


def build_scenario(cfg: SafetyConfig, segments: Sequence[Segment], seed: int) -> Scenario:
    """Fill the inputs of a run from its segments (seeded).

    Args:
        cfg: The filter's configuration (``n``, ``cycle_time``, rated force and sensor range).
        segments: The run's segments, in order; the run lasts their total length.
        seed: Seed of the smooth forces and of each segment's draws.

    Returns:
        The per-cycle inputs, with ``segments`` attached.
    """
    rng = np.random.default_rng(seed)
    n = cfg.n
    steps = sum(s.length for s in segments)
    F, rng_w = cfg.max_force, cfg.sensor_range
    t = np.arange(steps)[:, None]
    freq = rng.uniform(0.2, 3.0, n) * 2 * np.pi * cfg.cycle_time
    phase = rng.uniform(0, 2 * np.pi, n)
    smooth = 0.8 * F * np.sin(freq * t + phase) * rng.uniform(0.2, 1.0, n)
    wrench = smooth.copy()
    sid = np.arange(1, steps + 1, dtype=float)
    th_m = np.zeros((steps, n))
    dth_m = np.zeros((steps, n))
    gamma = np.full(steps, float(rng.choice([0.0, 0.3, 1.0])))
    stop = np.zeros(steps)
    reset = np.zeros(steps)
    dist = np.zeros((steps, 2 * n))
    k = 0
    for seg in segments:
        sl = slice(k, k + seg.length)
        L = seg.length
        mask = rng.uniform(size=(L, n)) < max(seg.level, 0.2)
        sign = rng.choice([-1.0, 1.0], size=(L, n))
        kind = seg.kind
        if kind == "nan":
            wrench[sl] = np.where(mask, np.nan, smooth[sl])
            dist[sl, :n] = np.where(mask, np.nan, 0.0)
        elif kind == "inf":
            wrench[sl] = np.where(mask, sign * np.inf, smooth[sl])
            dist[sl, n:] = np.where(mask, sign * np.inf, 0.0)
        elif kind == "huge":
            wrench[sl] = sign * 1e9
            dist[sl, n:] = sign * 1e9 * seg.level
        elif kind == "spike":
            spikes = rng.uniform(size=L) < 0.2
            mag = 10.0 ** rng.uniform(2, 9, size=(L, n))
            wrench[sl] = smooth[sl] + np.where(spikes[:, None], sign * mag, 0.0)
            dist[sl, n:] = np.where(spikes[:, None], sign * mag * 1e-3, 0.0)
        elif kind == "sign_flip":
            alt = np.where(np.arange(L) % 2 == 0, 1.0, -1.0)[:, None]
            wrench[sl] = alt * (F + seg.level * (rng_w - F))
            dist[sl, n:] = alt * seg.level * 10.0
        elif kind == "frozen":
            sid[sl] = sid[k - 1] if k > 0 else 0.0
            wrench[sl] = rng.uniform(-rng_w, rng_w, size=(L, n))
        elif kind == "out_of_range":
            wrench[sl] = sign * rng_w * (1.0 + 1e-9 + seg.level)
        elif kind == "step":
            wrench[sl] = rng.uniform(-rng_w, rng_w, size=n)
        elif kind == "zero":
            wrench[sl] = 0.0
        elif kind == "denormal":
            wrench[sl] = sign * 1e-310
            dist[sl] = 1e-310
        elif kind == "gamma_flip":
            gamma[sl] = np.where(np.arange(L) % 2 == 0, 0.0, 1.0)
        elif kind == "gamma_bad":
            gamma[sl] = rng.choice([np.nan, np.inf, -1.0, 1.5, -np.inf], size=L)
        elif kind == "reading_bad":
            bad = rng.choice([np.nan, np.inf, -np.inf, 1e9], size=(L, n))
            th_m[sl] = np.where(mask, bad, 0.0)
            dth_m[sl] = np.where(rng.uniform(size=(L, n)) < 0.3, bad, 0.0)
        elif kind == "stop":
            stop[k] = np.nan if seg.level > 0.8 else 1.0
        elif kind == "reset":
            reset[sl] = 1.0
        elif kind != "smooth":
            raise ValueError(f"unknown segment kind {kind!r}")
        k += L
    return Scenario(wrench, sid, th_m, dth_m, gamma, stop, reset, dist, list(segments))
