"""LightGBM's trees as flat arrays against the booster's own predict: the same bits, whatever the branch."""

import numpy as np
import pytest
from lightgbm import LGBMClassifier

from monitor.forest import UnsupportedModel, flat_forest, parse_model

RNG = np.random.default_rng(3)


def fitted(n_classes, X, **params):
    y = np.digitize(X[:, 0] + 0.5 * X[:, 1], np.quantile(X[:, 0], np.linspace(0, 1, n_classes + 1)[1:-1]))
    options = {"n_estimators": 20, "num_leaves": 7, "verbose": -1, "n_jobs": 1, "random_state": 0, **params}
    return LGBMClassifier(**options).fit(X, y)


def rows_with_missing_and_zeros(n=200, k=6):
    rows = RNG.normal(size=(n, k))
    rows[RNG.random(rows.shape) < 0.1] = np.nan  # missing: each split's default branch or 0, as trained
    rows[RNG.random(rows.shape) < 0.1] = 0.0
    rows[::7, 1] = 1e-36  # inside LightGBM's zero threshold
    return rows


@pytest.mark.parametrize("n_classes", [2, 3, 5])
@pytest.mark.parametrize("missing", ["none", "nan", "zero"])
def test_flat_forest_is_the_boosters_predict_to_the_bit(n_classes, missing):
    X = RNG.normal(size=(400, 6))
    params = {}
    if missing == "nan":
        X[RNG.random(X.shape) < 0.15] = np.nan  # NaN seen in training: NaN missing type, learnt default branch
    elif missing == "zero":
        X[RNG.random(X.shape) < 0.15] = 0.0
        params["zero_as_missing"] = True  # the Zero missing type
    model = fitted(n_classes, X, **params)
    rows = rows_with_missing_and_zeros()
    want = model.booster_.predict(rows, num_threads=1).reshape(len(rows), -1)
    forest = flat_forest(model.booster_)
    np.testing.assert_array_equal(forest.predict(rows), want)
    np.testing.assert_array_equal(forest.predict(rows[3:4]), want[3:4])  # one row, serving's case
    assert flat_forest(model.booster_) is forest  # made once per booster
    with pytest.raises(ValueError, match="rows of 6 features"):
        forest.predict(rows[:, :5])


def test_a_tree_of_one_leaf_adds_its_value():
    X = RNG.normal(size=(60, 3))
    model = fitted(2, X, n_estimators=5, min_child_samples=100)  # too few rows to split: every tree one leaf
    forest = flat_forest(model.booster_)
    assert forest.nodes.shape == (0, 4)
    rows = RNG.normal(size=(5, 3))
    np.testing.assert_array_equal(forest.predict(rows), model.booster_.predict(rows).reshape(-1, 1))


def test_models_it_does_not_cover_are_left_to_lightgbm():
    X = RNG.normal(size=(300, 4))
    y = X[:, 0] + RNG.normal(size=300) * 0.1
    from lightgbm import LGBMRegressor

    regressor = LGBMRegressor(n_estimators=5, verbose=-1).fit(X, y)
    with pytest.raises(UnsupportedModel, match="objective"):
        parse_model(regressor.booster_.model_to_string())
    assert flat_forest(regressor.booster_) is None
    forest_mode = fitted(2, X, boosting_type="rf", bagging_freq=1, bagging_fraction=0.5)
    assert flat_forest(forest_mode.booster_) is None
