"""The objective measures a study reports per condition: those of
:func:`rehabctl.sessions.measures.compute` plus the force peaks of paper 002's Fig. 10–11,
computed from the same recorded series.

* ``mean_hand_force_N`` — mean ‖f_h‖, the participant's force on the handle [N];
* ``peak_hand_force_N`` — max ‖f_h‖ [N];
* ``peak_guidance_force_N`` — max ‖f_robot‖, the peak of the force the fixture renders to
  keep the hand on the path (paper 002 Fig. 11) [N]; its mean is the sessions measure
  ``assist_force_mean_N`` (Fig. 10).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

#: (key, label, scale to the unit shown) of the objective measures a study report shows
OBJECTIVE = (
    ("rms_deviation_m", "RMS deviation from the path [mm]", 1e3),
    ("max_deviation_m", "max deviation from the path [mm]", 1e3),
    ("assist_force_mean_N", "mean guidance force [N]", 1.0),
    ("peak_guidance_force_N", "peak guidance force [N]", 1.0),
    ("mean_hand_force_N", "mean hand force [N]", 1.0),
    ("completion_time_s", "completion time [s]", 1.0),
    ("sparc", "SPARC [-] (higher is smoother)", 1.0),
    ("ldlj", "LDLJ [-] (higher is smoother)", 1.0),
)
FORCE_MEASURES = ("mean_hand_force_N", "peak_hand_force_N", "peak_guidance_force_N")


def _norm(series: Mapping[str, np.ndarray], name: str) -> np.ndarray | None:
    cols = [f"{name}_{i}" for i in (1, 2, 3)]
    if not all(c in series for c in cols):
        return None
    return np.linalg.norm(np.column_stack([np.asarray(series[c], float) for c in cols]), axis=1)


def force_measures(series: Mapping[str, np.ndarray]) -> dict[str, float]:
    """The force measures of the module doc from a repetition's series (NaN when a column
    is absent).

    Args:
        series: the repetition's columns (``f_h_1..3``, ``f_robot_1..3`` [N] used).

    Returns:
        ``mean_hand_force_N``, ``peak_hand_force_N`` (of ‖f_h‖) and
        ``peak_guidance_force_N`` (of ‖f_robot‖) [N].
    """
    fh, fr = _norm(series, "f_h"), _norm(series, "f_robot")
    nan = math.nan
    return {
        "mean_hand_force_N": float(np.mean(fh)) if fh is not None else nan,
        "peak_hand_force_N": float(np.max(fh)) if fh is not None else nan,
        "peak_guidance_force_N": float(np.max(fr)) if fr is not None else nan,
    }
