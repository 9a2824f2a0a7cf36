"""The search's boundary types (as mctx's ``base.py``): what crosses between the Python driver
(``searcher``), the compiled loop (``loop``) and the evaluators. Types and their
constructors only; no search logic.

Row ``i`` of a ``SearchOutput`` is the ``i``-th tree of the slots searched. Values are for
the side to move at the root; per-move arrays are indexed by action (0, or NaN for
``move_values``, where a move is illegal or the root was never expanded).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from zeroplay.games.base import STATE_SIZE


class SearchOutput(NamedTuple):
    """Everything one search call says about each searched root, in one batch."""

    action: np.ndarray  # (n,) int64: the move to play (see action_selection.choose_action)
    # (n, actions) float64: the search's policy target: the root's visit shares (PUCT) or
    # the improved policy softmax(logits + sigma(completed Q)) (Gumbel)
    policy: np.ndarray
    # (n, actions) float64: where the root is proven won or drawn, the visit shares of the
    # moves proven to keep that result (uniform over them where none was visited); else 0
    exact_policy: np.ndarray
    has_exact_policy: np.ndarray  # (n,) bool: the row of exact_policy is set
    value: np.ndarray  # (n,) float64: the root's value, exact where proven
    proven: np.ndarray  # (n,) bool: the root's result is proven (MCTS-solver)
    proven_value: np.ndarray  # (n,) int8: that result, 1 / 0 / -1 (0 where unproven)
    visits: np.ndarray  # (n, actions) int32: root visit counts (reused visits included)
    # (n, actions) float64: each root move's value, exact where proven, else its search
    # average; NaN for moves not visited
    move_values: np.ndarray


def make_search_output(num_trees: int, num_actions: int) -> SearchOutput:
    n, a = num_trees, num_actions
    return SearchOutput(
        action=np.zeros(n, dtype=np.int64),
        policy=np.zeros((n, a), dtype=np.float64),
        exact_policy=np.zeros((n, a), dtype=np.float64),
        has_exact_policy=np.zeros(n, dtype=np.bool_),
        value=np.zeros(n, dtype=np.float64),
        proven=np.zeros(n, dtype=np.bool_),
        proven_value=np.zeros(n, dtype=np.int8),
        visits=np.zeros((n, a), dtype=np.int32),
        move_values=np.full((n, a), np.nan, dtype=np.float64),
    )


class LeafBuffer(NamedTuple):
    """Leaves handed to the evaluator; row ``i < count`` is leaf ``i`` of the batch."""

    tree: np.ndarray  # (L,) int32: which tree
    node: np.ndarray  # (L,) int32: which node
    state: np.ndarray  # (L, STATE_SIZE) int64
    planes: np.ndarray  # (L, planes, rows, cols) float32
    legal: np.ndarray  # (L, actions) bool
    priors: np.ndarray  # (L, actions) float32: scratch for compiled evaluators
    values: np.ndarray  # (L,) float32: scratch for compiled evaluators


def make_leaf_buffer(size: int, num_actions: int, plane_shape: tuple[int, ...]) -> LeafBuffer:
    return LeafBuffer(
        tree=np.zeros(size, dtype=np.int32),
        node=np.zeros(size, dtype=np.int32),
        state=np.zeros((size, STATE_SIZE), dtype=np.int64),
        planes=np.zeros((size, *plane_shape), dtype=np.float32),
        legal=np.zeros((size, num_actions), dtype=np.bool_),
        priors=np.zeros((size, num_actions), dtype=np.float32),
        values=np.zeros(size, dtype=np.float32),
    )


class GumbelState(NamedTuple):
    """Per-tree state of the Gumbel root rule for the current search; root children are
    indexed by their offset from the root's ``first_child``. A PUCT searcher passes a
    one-column placeholder: the loop is the same compiled code for both rules."""

    gumbel: np.ndarray  # (B, A) float64: each root child's Gumbel draw
    considered: np.ndarray  # (B, A) bool: sampled by Gumbel-top-k
    base_visits: np.ndarray  # (B, A) int32: the child's visits before this search (reuse)
    schedule: np.ndarray  # (B, S) int32: visits this search a candidate has at simulation k
    drawn: np.ndarray  # (B,) bool: the draw was made for this search


def make_gumbel_state(num_trees: int, num_actions: int, max_simulations: int) -> GumbelState:
    return GumbelState(
        gumbel=np.zeros((num_trees, num_actions), dtype=np.float64),
        considered=np.zeros((num_trees, num_actions), dtype=np.bool_),
        base_visits=np.zeros((num_trees, num_actions), dtype=np.int32),
        schedule=np.zeros((num_trees, max(1, max_simulations)), dtype=np.int32),
        drawn=np.zeros(num_trees, dtype=np.bool_),
    )
