"""The estimators the regime classifier can put on the feature rows: the default (LightGBM) and the menu
``epg train --estimator`` offers, so that training from the command line, a notebook or a service builds the
same ones."""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the parser imports the menu: sklearn only where an estimator is made
    from sklearn.base import BaseEstimator

#: The menu, the default first.
ESTIMATORS = ("lgbm", "hgb", "forest", "logistic")


def default_estimator() -> BaseEstimator:
    """LightGBM gradient-boosted trees, deterministic on one thread: one compiled call for all trees (sklearn's
    HistGradientBoosting makes a Python call per tree and class: 4 ms for 60 rounds × 3 classes on one window,
    against 0.1 ms here)."""
    from lightgbm import LGBMClassifier  # imported only where a model uses it

    return LGBMClassifier(n_estimators=100, learning_rate=0.1, num_leaves=15, min_child_samples=10,
                          reg_lambda=1.0, deterministic=True, force_row_wise=True, n_jobs=1, random_state=0,
                          verbose=-1)


def make_estimator(name: str, seed: int = 0) -> BaseEstimator:
    """The estimator ``name`` of :data:`ESTIMATORS`, seeded where it draws random numbers; a ValueError names
    the menu for any other name."""
    if name == "lgbm":
        return default_estimator().set_params(random_state=seed)
    if name == "hgb":
        from sklearn.ensemble import HistGradientBoostingClassifier

        return HistGradientBoostingClassifier(max_iter=60, learning_rate=0.2, max_leaf_nodes=15, l2_regularization=1.0,
                                              early_stopping=False, random_state=seed)
    if name == "forest":
        from sklearn.ensemble import RandomForestClassifier

        return RandomForestClassifier(n_estimators=300, min_samples_leaf=2, random_state=seed, n_jobs=1)
    if name == "logistic":
        from sklearn.linear_model import LogisticRegression
        from sklearn.pipeline import make_pipeline
        from sklearn.preprocessing import StandardScaler

        return make_pipeline(StandardScaler(), LogisticRegression(C=1.0, max_iter=2000))
    raise ValueError(f"unknown estimator {name!r}: choose one of {', '.join(ESTIMATORS)}")
