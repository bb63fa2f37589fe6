"""ModelDynamics (rehabctl.sim.model_dynamics): M and b of the actuated joints, in their order."""

import numpy as np

from rehabctl.robots import human_arms, panda
from rehabctl.sim.model_dynamics import ModelDynamics


def test_m_and_b_are_the_actuated_rows_and_columns_of_the_full_model(rng):
    """The human arms' dofs are not 0..nv-1 in order (the gathered branch); the panda's are."""
    for robot, full in ((human_arms(visual=False), False), (panda(), True)):
        md = ModelDynamics(robot)
        assert md._full is full
        v = np.asarray(robot.dof_ids)
        for _ in range(50):
            q, dq = rng.uniform(-1.0, 1.0, robot.n), rng.normal(0.0, 1.0, robot.n)
            M, b = md.update(q, dq)
            assert M is md.M and b is md.bias  # the same buffers every call
            np.testing.assert_array_equal(M, md._M[np.ix_(v, v)])
            np.testing.assert_array_equal(b, md._b[v])
            assert np.all(np.diag(M) > 0.0)
