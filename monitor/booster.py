"""One feature row through a LightGBM booster by its C API's single-row fast path (serving latency, issue 6).

``Booster.predict`` builds a predictor, parses its parameters and checks its input on every call: ≈ 0.2 ms for
one window's row, while the trees themselves take microseconds. LightGBM's C API has a path made for this —
``LGBM_BoosterPredictForMatSingleRowFastInit`` once, ``LGBM_BoosterPredictForMatSingleRowFast`` per row — which
the Python package does not wrap; :func:`single_row` does, through the library the ``lightgbm`` package loaded.
The numbers are LightGBM's own (its trees, its transform): the same as ``booster.predict``.
"""

from __future__ import annotations

import ctypes
import threading
import weakref

import numpy as np
from lightgbm import Booster
from lightgbm.basic import _LIB, _safe_call

_PREDICT_NORMAL = 0  # C_API_PREDICT_NORMAL: probabilities (the objective's transform applied)
_FLOAT64 = 1  # C_API_DTYPE_FLOAT64
_PREDICTORS: weakref.WeakKeyDictionary[Booster, SingleRowPredictor] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


class SingleRowPredictor:
    """Predictions of one row at a time for ``booster`` (all its iterations, one thread). A call holds a lock:
    LightGBM's fast configuration is one buffer, not to be used by two threads at once."""

    def __init__(self, booster: Booster):
        self.n_features = booster.num_feature()
        self._out = np.empty(booster.num_model_per_iteration())
        self._out_ptr = self._out.ctypes.data_as(ctypes.POINTER(ctypes.c_double))  # made once: ctypes' casts cost µs
        self._out_len = ctypes.c_int64()
        self._out_len_ref = ctypes.byref(self._out_len)
        self._config = ctypes.c_void_p()
        self._lock = threading.Lock()
        _safe_call(_LIB.LGBM_BoosterPredictForMatSingleRowFastInit(
            booster._handle, ctypes.c_int(_PREDICT_NORMAL), ctypes.c_int(0), ctypes.c_int(-1),
            ctypes.c_int(_FLOAT64), ctypes.c_int32(self.n_features), ctypes.c_char_p(b"num_threads=1"),
            ctypes.byref(self._config)))
        weakref.finalize(self, _LIB.LGBM_FastConfigFree, self._config)

    def predict(self, row: np.ndarray) -> np.ndarray:
        """The booster's output for one row of ``n_features`` values (NaN: missing, as in training)."""
        row = np.ascontiguousarray(row, dtype=np.float64)
        if row.shape != (self.n_features,):
            raise ValueError(f"one row of {self.n_features} features expected, got shape {row.shape}")
        with self._lock:
            _safe_call(_LIB.LGBM_BoosterPredictForMatSingleRowFast(self._config, ctypes.c_void_p(row.ctypes.data),
                                                                   self._out_len_ref, self._out_ptr))
            return self._out[: self._out_len.value].copy()


def single_row(booster: Booster) -> SingleRowPredictor:
    """The booster's single-row predictor, made on first use and kept while the booster lives."""
    with _LOCK:
        predictor = _PREDICTORS.get(booster)
        if predictor is None:
            predictor = _PREDICTORS[booster] = SingleRowPredictor(booster)
        return predictor
