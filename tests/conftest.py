import numpy as np
import primitives as pm
import pytest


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
