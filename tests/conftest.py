import os

import numpy as np
import primitives as pm
import pytest
from hypothesis import settings

# CI draws the same examples on every run (a failure there can be rerun and debugged);
# local runs keep drawing new ones, which is how the property tests find new cases.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture(scope="session")
def two_curves():
    return pm.datasets.two_curves()


@pytest.fixture(scope="session")
def chess():
    return pm.datasets.chess_moves()


@pytest.fixture(scope="session")
def chess_model(chess):
    X, y = chess
    return pm.PrimitiveLearner(grouping="equal").fit(X, y)


@pytest.fixture(scope="session")
def junction():
    return pm.datasets.junction_paths()


@pytest.fixture(scope="session")
def curves_model(two_curves):
    X, y = two_curves
    return pm.PrimitiveLearner().fit(X, y)


@pytest.fixture
def rng():
    return np.random.default_rng(0)
