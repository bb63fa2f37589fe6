"""Reproductions of the papers' experiments: data (parameters, seeds) plus one function each.

Each entry module exposes ``NAME``, ``default_config(seed, robot)``, ``n_trials(config)`` and
``run(config, progress, executor, checkpoint) -> ExperimentResult`` (its sweeps — grids and the
seed studies — run on the :mod:`rehabctl.engine` executor, finished tasks checkpointed in the
folder ``checkpoint``); the registry below is what ``rehabctl reproduce`` runs. For the two
experiments with a robot-in-the-loop variant the entry is the robot module, which imports the
virtual one (the virtual modules never import the robot ones).
"""

from . import (
    cobot_fixture,
    cobot_placement,
    comparison,
    vcac_bimanual_exo,
    vcac_ellipse_robot,
)
from .results import (
    Claim,
    ClaimOverSeeds,
    ExperimentResult,
    Source,
    run_experiment,
    write,
    write_index,
)

REGISTRY = {
    vcac_ellipse_robot.NAME: vcac_ellipse_robot,
    vcac_bimanual_exo.NAME: vcac_bimanual_exo,
    cobot_fixture.NAME: cobot_fixture,
    cobot_placement.NAME: cobot_placement,
    comparison.NAME: comparison,
}

__all__ = [
    "REGISTRY",
    "Claim",
    "ClaimOverSeeds",
    "ExperimentResult",
    "Source",
    "run_experiment",
    "write",
    "write_index",
]
