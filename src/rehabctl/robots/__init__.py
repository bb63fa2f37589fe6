"""Robot models for MuJoCo and symbolic forward kinematics built from them.

* :func:`panda`, :func:`ur10`, :func:`human_arms` — models from example-robot-data's URDFs
  (located without its Pinocchio-based loader, see :mod:`rehabctl.robots.assets`), returned as
  :class:`Robot`: the ``mujoco.MjModel`` plus joint names/indices, URDF torque limits, ranges,
  home pose, end-effector sites and the force/torque sensor.
* :func:`forward_kinematics`, :func:`geometric_jacobian` — CasADi functions of a chosen joint
  vector, generated from the model's kinematic tree and equal to MuJoCo's ``mj_kinematics``.
"""

from .assets import (
    AssetNotFoundError,
    UrdfJointLimit,
    asset_path,
    resolve_package_uris,
    robots_dir,
    urdf_joint_limits,
    urdf_spec,
)
from .kinematics import KinematicChain, forward_kinematics, frame_motion, geometric_jacobian
from .models import Robot, human_arms, panda, ur10

__all__ = [
    "AssetNotFoundError",
    "KinematicChain",
    "Robot",
    "UrdfJointLimit",
    "asset_path",
    "forward_kinematics",
    "frame_motion",
    "geometric_jacobian",
    "human_arms",
    "panda",
    "resolve_package_uris",
    "robots_dir",
    "ur10",
    "urdf_joint_limits",
    "urdf_spec",
]
