"""Batched PUCT Monte Carlo tree search, compiled end to end.

One search step over a batch of trees is three calls:

1. ``select_leaves`` walks each tree from the root to an unexpanded leaf (PUCT, virtual loss)
   and writes the leaves' encodings and legal masks into a ``LeafBuffer``; walks that end on a
   terminal or proven node are backed up at once with their exact value;
2. the evaluator turns the leaves into priors and values (one network call for the batch);
3. ``expand_and_backup`` expands the leaves, backs their values up (negamax) and propagates
   proven results (MCTS-solver).

``run_compiled`` runs the same three steps in one compiled loop for the evaluators that are
compiled themselves (uniform, random rollouts), so the interpreter never runs per simulation.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from zeroplay.games import dispatch
from zeroplay.games.base import STATE_SIZE
from zeroplay.search import rng as rng_mod
from zeroplay.search.rollout import playout_with
from zeroplay.search.tree import init_node, make_room, try_prove

UNIFORM, ROLLOUT = 0, 1  # compiled evaluator kinds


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


# ---- selection -----------------------------------------------------------------------------


@njit(cache=True, inline="always")
def select_child(tree, b, node, params) -> int:
    """The child of ``node`` with the highest PUCT score, never a proven loss if avoidable."""
    start = tree.first_child[b, node]
    end = start + tree.num_children[b, node]
    if tree.solved[b, node]:
        # Only the root is walked through when solved: follow its best proven child.
        best, best_key = start, -1e9
        for child in range(start, end):
            if tree.solved[b, child]:
                key = tree.solved_value[b, child] * 1e6 + tree.visits[b, child]
                if key > best_key:
                    best, best_key = child, key
        return best
    parent_visits = tree.visits[b, node]
    sqrt_visits = math.sqrt(max(parent_visits, 1))
    fpu = params.fpu_value
    if params.fpu_relative and parent_visits > 0:
        # The parent's value for its side to move, reduced.
        fpu += -tree.value_sum[b, node] / parent_visits
    best, best_score = -1, -1e30
    for child in range(start, end):
        visits = tree.visits[b, child]
        if tree.solved[b, child]:
            if tree.solved_value[b, child] < 0:
                continue  # a proven loss for the side to move here
            q = float(tree.solved_value[b, child])
        elif visits > 0:
            q = tree.value_sum[b, child] / visits
        else:
            q = fpu
        score = q + params.c_puct * tree.prior[b, child] * sqrt_visits / (1 + visits)
        if score > best_score:
            best, best_score = child, score
    return best


@njit(cache=True, inline="always")
def _add_virtual_loss(tree, b, node, params) -> None:
    tree.visits[b, node] += 1
    tree.value_sum[b, node] -= params.virtual_loss


@njit(cache=True, inline="always")
def _undo_virtual_loss(tree, b, leaf, params) -> None:
    node = leaf
    while node >= 0:
        tree.visits[b, node] -= 1
        tree.value_sum[b, node] += params.virtual_loss
        node = tree.parent[b, node]


@njit(cache=True, inline="always")
def backup(tree, b, leaf, value, newly_solved, params) -> None:
    """Back ``value`` (the leaf's side to move's view) up to the root, removing the virtual loss
    put down by the walk, and propagate a new proof as far as it decides ancestors."""
    node = leaf
    while node >= 0:
        tree.value_sum[b, node] += params.virtual_loss - value
        parent = tree.parent[b, node]
        if newly_solved and parent >= 0:
            newly_solved = try_prove(tree, b, parent)
        node = parent
        value = -value


@njit(cache=True, inline="always")
def _walk(tree, b, params) -> int:
    """Descend from the root with virtual loss; return the node where the walk stops."""
    node = 0
    _add_virtual_loss(tree, b, node, params)
    while tree.first_child[b, node] >= 0:
        if node != 0 and tree.solved[b, node]:
            break
        node = select_child(tree, b, node, params)
        _add_virtual_loss(tree, b, node, params)
    return node


@njit(cache=True, inline="always")
def hand_out(game_id, tree, b, leaf, leaves, row, encode_planes) -> None:
    """Mark ``leaf`` pending and write it to row ``row`` of ``leaves`` for the evaluator."""
    tree.pending[b, leaf] = True
    leaves.tree[row] = b
    leaves.node[row] = leaf
    leaves.state[row, :] = tree.state[b, leaf]
    dispatch.legal_mask(game_id, tree.state[b, leaf], leaves.legal[row])
    if encode_planes:
        dispatch.encode(game_id, tree.state[b, leaf], leaves.planes[row])


@njit(cache=True)
def select_leaves(game_id, tree, slots, targets, leaves_per_tree, params, leaves, encode_planes):
    """Gather up to ``leaves_per_tree`` leaves from each tree ``b`` in ``slots`` that has not
    yet finished ``targets[b]`` simulations. Returns how many leaves were written to
    ``leaves``."""
    count = 0
    for b in slots:
        taken = 0
        while taken < leaves_per_tree and tree.simulations[b] + tree.in_flight[b] < targets[b]:
            leaf = _walk(tree, b, params)
            if tree.solved[b, leaf]:
                # Terminal or proven: its exact value needs no evaluator.
                backup(tree, b, leaf, -float(tree.solved_value[b, leaf]), False, params)
                tree.simulations[b] += 1
                continue
            if tree.pending[b, leaf]:
                _undo_virtual_loss(tree, b, leaf, params)  # already waiting: batch is full
                break
            hand_out(game_id, tree, b, leaf, leaves, count, encode_planes)
            count += 1
            taken += 1
            if leaf == 0:
                break  # the root itself is being expanded: nothing below it yet
            tree.in_flight[b] += 1
    return count


# ---- expansion and backup ------------------------------------------------------------------


@njit(cache=True)
def _mix_root_noise(tree, b, params) -> None:
    start = tree.first_child[b, 0]
    count = tree.num_children[b, 0]
    if count == 0 or params.dirichlet_epsilon <= 0.0:
        return
    noise = np.empty(count, dtype=np.float64)
    rng_mod.dirichlet(tree.rng, b, params.dirichlet_alpha, noise)
    eps = params.dirichlet_epsilon
    for i in range(count):
        child = start + i
        tree.prior[b, child] = (1.0 - eps) * tree.prior[b, child] + eps * noise[i]


@njit(cache=True, inline="always")
def expand(game_id, tree, b, node, legal, priors, params) -> bool:
    """Create the children of ``node`` (priors renormalised over legal moves). Returns whether
    the node became solved because a child is terminal. A full tree leaves the node a leaf
    and counts the failure (``Tree.failed_expansions``); trees sized by ``capacity_for`` and
    trimmed by ``begin_search`` never fill."""
    num_actions = legal.shape[0]
    count = 0
    total = 0.0
    for a in range(num_actions):
        if legal[a]:
            count += 1
            total += max(priors[a], 0.0)
    start = tree.node_count[b]
    if start + count > tree.visits.shape[1]:
        tree.failed_expansions[b] += 1
        return False
    tree.first_child[b, node] = start
    tree.num_children[b, node] = count
    tree.node_count[b] = start + count
    child = start
    for a in range(num_actions):
        if legal[a]:
            prior = max(priors[a], 0.0) / total if total > 0.0 else 1.0 / count
            tree.state[b, child, :] = tree.state[b, node]
            dispatch.apply_action(game_id, tree.state[b, child], a)
            init_node(tree, b, child, node, a, prior)
            child += 1
    if node == 0 and tree.noise_pending[b]:
        _mix_root_noise(tree, b, params)
        tree.noise_pending[b] = False
    return try_prove(tree, b, node)


@njit(cache=True)
def expand_and_backup(game_id, tree, count, leaves, priors, values, params) -> None:
    """Expand leaf ``i`` with ``priors[i]`` and back up ``values[i]`` for every ``i < count``."""
    for i in range(count):
        b = leaves.tree[i]
        node = leaves.node[i]
        tree.pending[b, node] = False
        solved = expand(game_id, tree, b, node, leaves.legal[i], priors[i], params)
        value = float(values[i])
        if solved:
            value = -float(tree.solved_value[b, node])
        value = min(1.0, max(-1.0, value))
        backup(tree, b, node, value, solved, params)
        if node != 0:
            tree.simulations[b] += 1
            tree.in_flight[b] -= 1


# ---- compiled evaluators and the all-compiled loop -----------------------------------------


@njit(cache=True)
def evaluate_compiled(game_id, kind, tree, count, leaves) -> None:
    """Uniform priors; value 0 (``UNIFORM``) or one random playout's result (``ROLLOUT``)."""
    num_actions = leaves.legal.shape[1]
    work = np.empty(STATE_SIZE, dtype=np.int64)
    scratch_legal = np.empty(num_actions, dtype=np.bool_)
    for i in range(count):
        legal_count = 0
        for a in range(num_actions):
            legal_count += leaves.legal[i, a]
        for a in range(num_actions):
            leaves.priors[i, a] = leaves.legal[i, a] / legal_count
        if kind == ROLLOUT:
            leaves.values[i] = playout_with(game_id, leaves.state[i], tree.rng, leaves.tree[i],
                                            work, scratch_legal)
        else:
            leaves.values[i] = 0.0


@njit(cache=True)
def run_compiled(game_id, kind, tree, slots, targets, leaves_per_tree, params, leaves) -> None:
    """Search every tree ``b`` in ``slots`` to ``targets[b]`` simulations with a compiled
    evaluator."""
    while True:
        count = select_leaves(game_id, tree, slots, targets, leaves_per_tree, params, leaves,
                              False)
        if count == 0:
            return
        evaluate_compiled(game_id, kind, tree, count, leaves)
        expand_and_backup(game_id, tree, count, leaves, leaves.priors, leaves.values, params)


# ---- starting a search and reading its result ----------------------------------------------


@njit(cache=True)
def begin_search(tree, slots, noisy, params, simulations, num_actions) -> None:
    """Reset the per-search counters, trim a kept subtree that would leave too little room
    for ``simulations`` more, and arrange Dirichlet noise at the root of each tree ``b``
    with ``noisy[b]``."""
    needed = (simulations + 1) * num_actions  # the root and one leaf a simulation
    for b in slots:
        make_room(tree, b, needed)
        tree.simulations[b] = 0
        tree.in_flight[b] = 0
        tree.noise_pending[b] = False
        if noisy[b]:
            if tree.first_child[b, 0] >= 0:
                _mix_root_noise(tree, b, params)  # a root kept from the last move (tree reuse)
            else:
                tree.noise_pending[b] = True  # mixed in when the root is expanded


@njit(cache=True)
def choose_action(tree, b, temperature) -> int:
    """The move to play from tree ``b``'s root, by visit counts.

    A proven win is always taken; a proven loss never while another move exists. Temperature
    0 plays the most visited move (ties at random), otherwise samples visits ** (1 / T).
    """
    start = tree.first_child[b, 0]
    end = start + tree.num_children[b, 0]
    has_win = False
    has_non_loss = False
    for child in range(start, end):
        if tree.solved[b, child] and tree.solved_value[b, child] == 1:
            has_win = True
        if not (tree.solved[b, child] and tree.solved_value[b, child] == -1):
            has_non_loss = True
    candidates = np.zeros(end - start, dtype=np.bool_)
    for child in range(start, end):
        solved = tree.solved[b, child]
        value = tree.solved_value[b, child]
        if has_win:
            candidates[child - start] = solved and value == 1
        elif has_non_loss:
            candidates[child - start] = not (solved and value == -1)
        else:
            candidates[child - start] = True
    if temperature <= 0.0:
        best_visits = -1
        ties = 0
        choice = start
        for child in range(start, end):
            if not candidates[child - start]:
                continue
            visits = tree.visits[b, child]
            if visits > best_visits:
                best_visits, ties, choice = visits, 1, child
            elif visits == best_visits:
                ties += 1
                if rng_mod.below(tree.rng, b, ties) == 0:  # reservoir: uniform among ties
                    choice = child
        return tree.action[b, choice]
    weights = np.zeros(end - start, dtype=np.float64)
    total = 0.0
    for child in range(start, end):
        if candidates[child - start]:
            weights[child - start] = float(tree.visits[b, child]) ** (1.0 / temperature)
            total += weights[child - start]
    if total <= 0.0:
        for child in range(start, end):
            weights[child - start] = 1.0 if candidates[child - start] else 0.0
            total += weights[child - start]
    pick = rng_mod.uniform(tree.rng, b) * total
    for child in range(start, end):
        pick -= weights[child - start]
        if pick < 0.0 and candidates[child - start]:
            return tree.action[b, child]
    for child in range(end - 1, start - 1, -1):
        if candidates[child - start]:
            return tree.action[b, child]
    return tree.action[b, start]


@njit(cache=True)
def root_visits(tree, b, out) -> None:
    """Visit count of each root move into ``out`` (indexed by action)."""
    out[:] = 0
    start = tree.first_child[b, 0]
    if start < 0:
        return
    for child in range(start, start + tree.num_children[b, 0]):
        out[tree.action[b, child]] = tree.visits[b, child]


@njit(cache=True)
def root_value(tree, b) -> float:
    """The root's value for its side to move: exact when proven, else the search average."""
    if tree.solved[b, 0]:
        return -float(tree.solved_value[b, 0])
    if tree.visits[b, 0] == 0:
        return 0.0
    return -tree.value_sum[b, 0] / tree.visits[b, 0]


@njit(cache=True)
def root_outputs(tree, slots, temperatures, visits, values, proven, actions) -> None:
    """The outcome of a search step for every tree in ``slots`` at once: root visit counts
    by action, the root value (exact where proven), whether it is proven, and the move
    chosen at ``temperatures[i]``."""
    for i in range(slots.shape[0]):
        b = slots[i]
        root_visits(tree, b, visits[i])
        values[i] = root_value(tree, b)
        proven[i] = tree.solved[b, 0]
        actions[i] = choose_action(tree, b, temperatures[i])
