"""scikit-learn on lists of variable-length sequences: cross-validation, grid search, clone,
the classifier type and scikit-learn's NotFittedError."""

import numpy as np
import primitives as pm
import pytest
from sklearn.base import clone, is_classifier
from sklearn.exceptions import NotFittedError as SkNotFitted
from sklearn.model_selection import GridSearchCV, StratifiedKFold, cross_val_score


def _data():
    rng = np.random.default_rng(0)
    X, y = [], []
    for i in range(12):
        t = np.linspace(0, 1, 60 + 5 * (i % 4))[:, None]
        for name, d in (("right", (1.0, 0.0)), ("up", (0.0, 1.0)), ("diag", (0.7, 0.7))):
            X.append(t * 10 * np.asarray(d) + 0.1 * rng.normal(size=(len(t), 2)))
            y.append(name)
    return X, np.asarray(y, dtype=object)


def test_cross_validation_and_grid_search_on_lists_of_sequences():
    X, y = _data()
    assert is_classifier(pm.PrimitiveLearner()) and is_classifier(pm.ObjectContextLearner())
    scores = cross_val_score(pm.PrimitiveLearner(), X, y, cv=StratifiedKFold(3))
    assert scores.shape == (3,) and scores.min() >= 0.9
    grid = GridSearchCV(
        pm.PrimitiveLearner(), {"granularity": ["auto", "derived"], "alpha": [None, 3.0]}, cv=3
    )
    grid.fit(X, y)
    assert set(grid.best_params_) == {"granularity", "alpha"}
    assert grid.score(X, y) >= 0.9
    assert list(grid.predict(X[:3])) == list(y[:3])
    c = clone(pm.PrimitiveLearner(alpha=2.0, primitives="lcs"))
    assert c.get_params()["alpha"] == 2.0 and c.get_params()["primitives"] == "lcs"


def test_not_fitted_is_also_scikit_learns():
    with pytest.raises(SkNotFitted):
        pm.PrimitiveLearner().predict([np.zeros((5, 2))])
    with pytest.raises(pm.NotFittedError):
        pm.ObjectContextLearner().predict([(np.zeros((5, 3)), np.zeros((5, 3)))])
    assert issubclass(pm.NotFittedError, ValueError) and issubclass(pm.NotFittedError, pm.PrimitivesError)


# scikit-learn's API checks (sklearn.utils.estimator_checks) that apply to estimators whose
# input is a list of variable-length sequences. parametrize_with_checks itself yields none
# for them (our tags say two_d_array=False, which makes it skip every check), so they are
# listed here by name. Skipped, because they fit an (n_samples, n_features) array with one
# label per row, which for us is one sequence with many labels: check_fit_score_takes_y,
# check_estimators_overwrite_params, check_dont_overwrite_parameters,
# check_estimators_fit_returns_self, check_readonly_memmap_input,
# check_n_features_in_after_fitting, check_positive_only_tag_during_fit (the fitting side of
# these is tested on sequences above and in test_api.py).
API_CHECKS = [
    "check_estimator_cloneable",
    "check_estimator_tags_renamed",
    "check_valid_tag_types",
    "check_estimator_repr",
    "check_no_attributes_set_in_init",
    "check_estimators_unfitted",
    "check_do_not_raise_errors_in_init_or_set_params",
    "check_mixin_order",
    "check_get_params_invariance",
    "check_set_params",
    "check_parameters_default_constructible",
]


@pytest.mark.parametrize("name", API_CHECKS)
@pytest.mark.parametrize("make", [pm.PrimitiveLearner, pm.ObjectContextLearner])
def test_scikit_learn_api_checks_that_apply(make, name):
    from sklearn.utils import estimator_checks

    est = make()
    getattr(estimator_checks, name)(type(est).__name__, est)


def test_tags_say_the_input_is_sequences():
    from sklearn.utils import get_tags

    for est in (pm.PrimitiveLearner(), pm.ObjectContextLearner()):
        tags = get_tags(est)
        assert tags.input_tags.two_d_array is False
        assert tags.estimator_type == "classifier" and tags.requires_fit
