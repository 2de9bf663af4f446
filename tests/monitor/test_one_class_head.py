"""A classifier head fitted on windows of one class (a small dataset's cross-validation fold) answers that class
with probability 1 rather than failing (it returned two columns for its one class)."""

import numpy as np
from lightgbm import LGBMClassifier

from monitor.classifier import UNKNOWN, RegimeClassifier


def test_a_head_fitted_on_one_class_answers_it():
    X = np.random.default_rng(0).normal(size=(20, 4))
    clf = RegimeClassifier(estimator=LGBMClassifier(n_estimators=5, min_child_samples=2, verbose=-1))
    clf.fit(X, ["chaotic"] * 20)
    assert list(clf.classes_) == ["chaotic", UNKNOWN]
    proba = clf.predict_proba(X)
    assert proba.shape == (20, 2) and np.all(proba[:, 0] == 1.0)
    assert set(clf.predict(X)) == {"chaotic"}
