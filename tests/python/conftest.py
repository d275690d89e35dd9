import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_states(rng, n):
    return np.ascontiguousarray(
        np.stack(
            [rng.uniform(-1.5, 1.5, n), rng.uniform(-5, 5, n), rng.uniform(-1, 1, n), rng.uniform(-5, 5, n)],
            axis=1,
        )
    )
