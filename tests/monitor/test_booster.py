"""LightGBM's single-row fast path against the booster's own predict: the same numbers, row by row."""

import numpy as np
import pytest
from lightgbm import LGBMClassifier

from monitor.booster import single_row

RNG = np.random.default_rng(3)


@pytest.mark.parametrize("n_classes", [2, 3])
def test_single_row_is_the_boosters_predict(n_classes):
    X = RNG.normal(size=(300, 6))
    y = np.digitize(X[:, 0] + 0.5 * X[:, 1], np.quantile(X[:, 0], np.linspace(0, 1, n_classes + 1)[1:-1]))
    model = LGBMClassifier(n_estimators=20, num_leaves=7, verbose=-1, n_jobs=1, random_state=0).fit(X, y)
    rows = RNG.normal(size=(40, 6))
    rows[::5, 2] = np.nan  # missing values take the trained default branch, as in Booster.predict
    want = model.booster_.predict(rows, num_threads=1).reshape(len(rows), -1)
    predictor = single_row(model.booster_)
    got = np.array([predictor.predict(r) for r in rows])
    np.testing.assert_array_equal(got, want)
    assert single_row(model.booster_) is predictor  # made once per booster
    with pytest.raises(ValueError, match="one row of 6 features"):
        predictor.predict(rows[:2])
