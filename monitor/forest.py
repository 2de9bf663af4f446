"""A LightGBM booster's trees as flat arrays, evaluated in one compiled call (serving latency, issue 6).

Serving predicts one row right after a window's analysis has swept the caches. LightGBM keeps every tree in
heap objects of its own, and its single-row path (``Booster.predict``, one thread) then took 280–450 µs (best
of 300) for the 300 trees of the regime model, its sklearn wrapper's ``predict_proba`` 1.1–1.7 ms; the same
trees as a few contiguous arrays take 46–48 µs (``python3 bench/bench_forest.py``, three runs at load 10–20).
lleaves, the compiler made for this, needs llvmlite's removed PassManagerBuilder, and treelite's GTIL was
slower than LightGBM (measured).

The trees are LightGBM's own, read from ``Booster.model_to_string`` (its model text: every double to 17
significant digits, so exact), evaluated with its decision rule (``Tree::NumericalDecision``: a NaN under a
missing type other than NaN reads as 0; the Zero and NaN missing types take the default branch) and its output
transform (``Common::Softmax``; ``1 / (1 + exp(−σ x))``): the same bits as ``Booster.predict`` (tests).
Models this does not cover (categorical splits, linear trees, other objectives) are refused with
:class:`UnsupportedModel` (:func:`flat_forest` then says None), for the caller to use LightGBM itself.
"""

from __future__ import annotations

import math
import threading
import weakref
from dataclasses import dataclass

import numpy as np
from lightgbm import Booster

from sim.jit import jit

#: LightGBM's kZeroThreshold (a float literal in C++, 1e-35f): |x| within it is zero for the Zero missing type.
ZERO_THRESHOLD = float(np.float32(1e-35))
_SOFTMAX, _SIGMOID = 0, 1
_FORESTS: weakref.WeakKeyDictionary[Booster, FlatForest | None] = weakref.WeakKeyDictionary()
_LOCK = threading.Lock()


class UnsupportedModel(ValueError):
    """A booster whose trees or objective :class:`FlatForest` does not evaluate."""


@dataclass(frozen=True)
class FlatForest:
    """All trees of a booster: ``nodes`` (n_nodes, 4) int32 — split feature, LightGBM's decision type, left and
    right child (a leaf as ~leaf) —, ``thresholds`` per node, ``leaves`` the leaf values, ``starts``
    (n_trees + 1, 2) each tree's first node and first leaf; ``n_outputs`` trees per iteration (classes, or 1
    for binary); ``sigmoid`` the binary objective's σ (NaN: softmax)."""

    nodes: np.ndarray
    thresholds: np.ndarray
    leaves: np.ndarray
    starts: np.ndarray
    n_features: int
    n_outputs: int
    sigmoid: float

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Probabilities (n_rows, n_outputs) of rows (n_rows, n_features); NaN is missing, as in training."""
        X = np.ascontiguousarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise ValueError(f"rows of {self.n_features} features expected, got shape {X.shape}")
        transform = _SOFTMAX if math.isnan(self.sigmoid) else _SIGMOID
        return _predict(X, self.nodes, self.thresholds, self.leaves, self.starts, self.n_outputs, transform,
                        self.sigmoid)


def flat_forest(booster: Booster) -> FlatForest | None:
    """The booster's :class:`FlatForest` (None for a model it does not cover: use LightGBM's own predict), made
    on first use and kept while the booster lives."""
    with _LOCK:
        if booster not in _FORESTS:
            try:
                _FORESTS[booster] = parse_model(booster.model_to_string())
            except UnsupportedModel:
                _FORESTS[booster] = None
        return _FORESTS[booster]


def parse_model(text: str) -> FlatForest:
    """:class:`FlatForest` of a LightGBM model text (``Booster.model_to_string``)."""
    header, trees = _sections(text)
    objective = header.get("objective", "").split()
    if objective[:1] == ["multiclass"]:
        sigmoid = math.nan
    elif objective[:1] == ["binary"]:
        sigmoid = float(dict(p.split(":") for p in objective[1:]).get("sigmoid", 1.0))
    else:
        raise UnsupportedModel(f"objective {header.get('objective')!r}: only multiclass (softmax) and binary")
    if header.get("average_output") is not None:
        raise UnsupportedModel("averaged output (random-forest mode)")
    nodes, thresholds, leaves, starts = [], [], [], [(0, 0)]
    for t in trees:
        if int(t.get("num_cat", 0)) or int(t.get("is_linear", 0)):
            raise UnsupportedModel("categorical splits or linear trees")
        leaves += [float(v) for v in t["leaf_value"].split()]
        if int(t["num_leaves"]) > 1:
            columns = [[int(v) for v in t[key].split()]
                       for key in ("split_feature", "decision_type", "left_child", "right_child")]
            nodes += zip(*columns, strict=True)
            thresholds += [float(v) for v in t["threshold"].split()]
        starts.append((len(nodes), len(leaves)))
    return FlatForest(np.array(nodes, dtype=np.int32).reshape(-1, 4), np.array(thresholds, dtype=float),
                      np.array(leaves, dtype=float), np.array(starts, dtype=np.int64),
                      int(header["max_feature_idx"]) + 1, int(header["num_tree_per_iteration"]), sigmoid)


def _sections(text: str) -> tuple[dict[str, str], list[dict[str, str]]]:
    """The model text's header and its trees, each as key → value text."""
    header: dict[str, str] = {}
    trees: list[dict[str, str]] = []
    current = header
    for line in text.splitlines():
        if line.startswith("end of trees"):
            break
        if line.startswith("Tree="):
            current = {}
            trees.append(current)
        elif "=" in line:
            key, value = line.split("=", 1)
            current[key] = value
        elif line.strip() and current is header and line.strip() != "tree":
            current[line.strip()] = ""  # a bare flag (average_output)
    return header, trees


def _compiled(f):
    """:func:`sim.jit.jit` keyed on this module's source too (the kernel reads its constants)."""
    return jit(f, captured=(f,))


@_compiled
def _predict(X: np.ndarray, nodes: np.ndarray, thresholds: np.ndarray, leaves: np.ndarray, starts: np.ndarray,
             n_outputs: int, transform: int, sigmoid: float) -> np.ndarray:
    """Raw scores summed per output in tree order (as LightGBM's PredictRaw), then its transform."""
    n_trees = starts.shape[0] - 1
    out = np.zeros((X.shape[0], n_outputs))
    for r in range(X.shape[0]):
        x = X[r]
        for t in range(n_trees):
            first = starts[t, 0]
            node = 0 if starts[t + 1, 0] > first else -1  # a tree of one leaf has no node
            while node >= 0:
                i = first + node
                value = x[nodes[i, 0]]
                decision = nodes[i, 1]
                missing = (decision >> 2) & 3  # 0 None, 1 Zero, 2 NaN
                if math.isnan(value) and missing != 2:
                    value = 0.0
                is_zero = -ZERO_THRESHOLD <= value <= ZERO_THRESHOLD
                if (missing == 1 and is_zero) or (missing == 2 and math.isnan(value)):
                    node = nodes[i, 2] if decision & 2 else nodes[i, 3]  # the default branch
                else:
                    node = nodes[i, 2] if value <= thresholds[i] else nodes[i, 3]
            out[r, t % n_outputs] += leaves[starts[t, 1] + ~node]
        row = out[r]
        if transform == _SIGMOID:
            for k in range(n_outputs):
                row[k] = 1.0 / (1.0 + math.exp(-sigmoid * row[k]))
        else:
            top = row[0]
            for k in range(1, n_outputs):
                top = max(row[k], top)
            total = 0.0
            for k in range(n_outputs):
                row[k] = math.exp(row[k] - top)
                total += row[k]
            for k in range(n_outputs):
                row[k] /= total
    return out
