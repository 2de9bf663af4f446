"""The estimator menu: every name builds a seeded estimator the regime classifier trains with sample weights;
another name is refused with the menu."""

import numpy as np
import pytest

from monitor.classifier import RegimeClassifier
from monitor.estimators import ESTIMATORS, default_estimator, make_estimator


@pytest.mark.parametrize("name", ESTIMATORS)
def test_each_estimator_is_seeded_and_trains_weighted(name):
    est = make_estimator(name, seed=7)
    assert est.get_params().get("random_state", 7) == 7
    rng = np.random.default_rng(0)
    X = rng.standard_normal((60, 3))
    y = np.where(X[:, 0] > 0, "chaotic", "periodic:1")
    clf = RegimeClassifier(est, min_probability=0.0).fit(X, y, sample_weight=np.linspace(0.5, 2.0, 60))
    assert np.mean(clf.predict(X) == np.where(X[:, 0] > 0, "chaotic", "periodic")) > 0.9


def test_the_default_is_the_menus_first():
    assert ESTIMATORS[0] == "lgbm"
    assert make_estimator("lgbm").get_params() == default_estimator().get_params()


def test_an_unknown_estimator_is_refused_with_the_menu():
    with pytest.raises(ValueError, match="choose one of lgbm, hgb, forest, logistic"):
        make_estimator("svm")
