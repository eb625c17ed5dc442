from __future__ import annotations

import numpy as np
import pytest

from agrosim.model import ArmParameters, load_mujoco, load_parameters


@pytest.fixture(scope="session")
def arm() -> ArmParameters:
    return load_parameters()


@pytest.fixture(scope="session")
def mj_model():
    return load_mujoco()


def random_joint_angles(rng: np.random.Generator, n: int) -> np.ndarray:
    """Configurations away from singularities: |θ3| in [0.2, π − 0.2], θ2 anywhere."""
    q = np.empty((n, 3))
    q[:, 0] = rng.uniform(-np.pi, np.pi, n)
    q[:, 1] = rng.uniform(-np.pi, np.pi, n)
    q[:, 2] = rng.choice([-1, 1], n) * rng.uniform(0.2, np.pi - 0.2, n)
    return q
