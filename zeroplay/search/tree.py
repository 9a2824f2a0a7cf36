"""Storage for a batch of search trees in preallocated arrays (no Python object per node).

Node 0 of every tree is its root. A node's children are one contiguous block
``first_child .. first_child + num_children - 1`` allocated when the node is expanded, each
child with the state reached by its action. ``value_sum`` and ``solved_value`` are from the
view of the player who moved *into* the node (the parent's side to move), so a parent picks
the child with the best ``value_sum / visits`` directly and values flip sign on the way up.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from zeroplay.games import dispatch
from zeroplay.games.base import ONGOING, STATE_SIZE, STATUS, last_mover_result

# ``Tree.root_noise``: one array, not two, since an 18th tree array made rollout MCTS about a
# tenth slower (docs/RESULTS.md, "Forced playouts")
NO_NOISE, NOISE_PENDING, NOISED = 0, 1, 2


class Tree(NamedTuple):
    """Arrays of B trees of up to ``capacity`` nodes: ``[tree]`` or ``[tree, node]``."""

    state: np.ndarray  # (B, M, STATE_SIZE) int64
    parent: np.ndarray  # (B, M) int32
    action: np.ndarray  # (B, M) int16: the move that leads here
    first_child: np.ndarray  # (B, M) int32, -1 until expanded
    num_children: np.ndarray  # (B, M) int16
    visits: np.ndarray  # (B, M) int32 (virtual visits included while a leaf is pending)
    value_sum: np.ndarray  # (B, M) float64
    prior: np.ndarray  # (B, M) float32
    solved: np.ndarray  # (B, M) bool: exact result known (terminal or MCTS-solver)
    solved_value: np.ndarray  # (B, M) int8: that result, -1 / 0 / 1
    pending: np.ndarray  # (B, M) bool: a leaf waiting for its evaluation
    node_count: np.ndarray  # (B,) int32
    rng: np.ndarray  # (B,) uint64: each tree's random stream
    # (B,) int8: NO_NOISE, NOISE_PENDING (Dirichlet noise is mixed into the root's priors
    # when it is expanded) or NOISED (this search's root priors are noised)
    root_noise: np.ndarray
    simulations: np.ndarray  # (B,) int32: simulations finished in the current search
    in_flight: np.ndarray  # (B,) int32: leaves handed out and not yet backed up
    # (B,) int64: leaves that could not be expanded for want of room; 0 unless a tree was
    # built smaller than ``capacity_for`` says (it is reported, never silent)
    failed_expansions: np.ndarray


def capacity_for(simulations: int, num_actions: int, reuse: bool) -> int:
    """Nodes a tree needs so that no expansion can fail.

    A search expands at most its root and one leaf per simulation, each adding at most
    ``num_actions`` children. With reuse the kept subtree is trimmed at the start of each
    search to leave that much room (``make_room``), so twice the need always suffices.
    """
    per_search = (simulations + 1) * num_actions + 1
    return 2 * per_search if reuse else per_search


def node_bytes() -> int:
    """Memory per node over all the per-node arrays of ``Tree``."""
    probe = make_tree(1, 1, np.zeros(1, dtype=np.uint64))
    return sum(array.nbytes for array in probe if array.ndim >= 2)


def make_tree(num_trees: int, capacity: int, seeds: np.ndarray) -> Tree:
    B, M = num_trees, capacity
    return Tree(
        state=np.zeros((B, M, STATE_SIZE), dtype=np.int64),
        parent=np.full((B, M), -1, dtype=np.int32),
        action=np.full((B, M), -1, dtype=np.int16),
        first_child=np.full((B, M), -1, dtype=np.int32),
        num_children=np.zeros((B, M), dtype=np.int16),
        visits=np.zeros((B, M), dtype=np.int32),
        value_sum=np.zeros((B, M), dtype=np.float64),
        prior=np.zeros((B, M), dtype=np.float32),
        solved=np.zeros((B, M), dtype=np.bool_),
        solved_value=np.zeros((B, M), dtype=np.int8),
        pending=np.zeros((B, M), dtype=np.bool_),
        node_count=np.ones(B, dtype=np.int32),
        rng=np.asarray(seeds, dtype=np.uint64).copy(),
        root_noise=np.zeros(B, dtype=np.int8),
        simulations=np.zeros(B, dtype=np.int32),
        in_flight=np.zeros(B, dtype=np.int32),
        failed_expansions=np.zeros(B, dtype=np.int64),
    )


@njit(cache=True, inline="always")
def init_node(tree, b, node, parent, action, prior) -> None:
    tree.parent[b, node] = parent
    tree.action[b, node] = action
    tree.first_child[b, node] = -1
    tree.num_children[b, node] = 0
    tree.visits[b, node] = 0
    tree.value_sum[b, node] = 0.0
    tree.prior[b, node] = prior
    tree.pending[b, node] = False
    status = tree.state[b, node, STATUS]
    tree.solved[b, node] = status != ONGOING
    # A finished game's value for the player who moved into it.
    tree.solved_value[b, node] = last_mover_result(status)


@njit(cache=True)
def reset_root(tree, b, state) -> None:
    """Make tree ``b`` a lone root at ``state``."""
    tree.state[b, 0, :] = state
    clear_root(tree, b)


@njit(cache=True)
def clear_root(tree, b) -> None:
    """Make tree ``b`` a lone root at the position its root holds (the subtree goes)."""
    init_node(tree, b, 0, -1, -1, 1.0)
    tree.node_count[b] = 1


@njit(cache=True, inline="always")
def try_prove(tree, b, node) -> bool:
    """Mark ``node`` solved if its children decide it (MCTS-solver): some child is a proven
    win for the side to move here, or every child is proven. True if it became solved."""
    start = tree.first_child[b, node]
    if tree.solved[b, node] or start < 0:
        return False
    best = -2
    all_solved = True
    for child in range(start, start + tree.num_children[b, node]):
        if tree.solved[b, child]:
            value = tree.solved_value[b, child]
            if value > best:
                best = value
        else:
            all_solved = False
    if best == 1 or all_solved:
        tree.solved[b, node] = True
        tree.solved_value[b, node] = -best  # for the player who moved into this node
        return True
    return False


@njit(cache=True)
def find_child(tree, b, node, action) -> int:
    start = tree.first_child[b, node]
    if start < 0:
        return -1
    for child in range(start, start + tree.num_children[b, node]):
        if tree.action[b, child] == action:
            return child
    return -1


@njit(cache=True)
def compact(tree, b, new_root, limit) -> None:
    """Keep the subtree below ``new_root``, at most ``limit`` nodes of it, compacted so that
    ``new_root`` becomes node 0.

    A breadth-first copy keeps each child block contiguous. A block that would pass
    ``limit`` is dropped whole, and its parent becomes an unexpanded leaf that keeps its
    visits and value (not a proof, which needs the children): the shallow, most visited
    part of the tree survives. Proofs are then derived again from the kept children, so a
    node stays solved only while its proof is still in the tree.
    """
    order = np.empty(tree.node_count[b], dtype=np.int32)  # old index, in new order
    new_index = np.full(tree.node_count[b], -1, dtype=np.int32)
    kept_children = np.zeros(tree.node_count[b], dtype=np.bool_)  # by new index
    order[0] = new_root
    new_index[new_root] = 0
    count = 1
    head = 0
    while head < count:
        old = order[head]
        start = tree.first_child[b, old]
        if start >= 0 and count + tree.num_children[b, old] <= limit:
            kept_children[head] = True
            for child in range(start, start + tree.num_children[b, old]):
                order[count] = child
                new_index[child] = count
                count += 1
        head += 1
    fields_i32 = (tree.parent, tree.first_child, tree.visits)
    for arr in fields_i32:
        scratch = arr[b, order[:count]].copy()
        arr[b, :count] = scratch
    tree.action[b, :count] = tree.action[b, order[:count]].copy()
    tree.num_children[b, :count] = tree.num_children[b, order[:count]].copy()
    tree.value_sum[b, :count] = tree.value_sum[b, order[:count]].copy()
    tree.prior[b, :count] = tree.prior[b, order[:count]].copy()
    tree.solved[b, :count] = tree.solved[b, order[:count]].copy()
    tree.solved_value[b, :count] = tree.solved_value[b, order[:count]].copy()
    tree.pending[b, :count] = False
    states = tree.state[b, order[:count]].copy()
    tree.state[b, :count] = states
    for node in range(count):
        if tree.parent[b, node] >= 0:
            tree.parent[b, node] = new_index[tree.parent[b, node]]
        if kept_children[node]:
            tree.first_child[b, node] = new_index[tree.first_child[b, node]]
        else:
            tree.first_child[b, node] = -1
            tree.num_children[b, node] = 0
    # A proof rests on children: a node that lost them must be searched (and proved) again,
    # or a search rooted there could never expand it, and so must every ancestor whose proof
    # went through it, or selection and the root's move and targets would follow a proof
    # that is gone. Children come after their parent, so one backward pass re-derives all.
    for node in range(count - 1, -1, -1):
        if tree.state[b, node, STATUS] == ONGOING:
            tree.solved[b, node] = False
            try_prove(tree, b, node)
    tree.parent[b, 0] = -1
    tree.action[b, 0] = -1
    tree.node_count[b] = count


@njit(cache=True)
def reroot(tree, b, new_root) -> None:
    """Keep only the subtree below ``new_root``, compacted so that it becomes node 0."""
    compact(tree, b, new_root, tree.visits.shape[1])


@njit(cache=True)
def make_room(tree, b, needed) -> None:
    """Trim tree ``b`` (keeping its root) so that ``needed`` more nodes fit."""
    capacity = tree.visits.shape[1]
    if tree.node_count[b] + needed > capacity:
        compact(tree, b, 0, max(1, capacity - needed))


@njit(cache=True)
def advance(tree, b, action, next_state) -> None:
    """Move tree ``b``'s root along ``action`` (tree reuse), or start afresh at ``next_state``."""
    child = find_child(tree, b, 0, action)
    if child < 0:
        reset_root(tree, b, next_state)
    else:
        reroot(tree, b, child)


@njit(cache=True)
def advance_many(game_id, tree, slots, actions, reuse, next_states, finished) -> None:
    """Play ``actions[i]`` in the game of tree ``slots[i]``: write the position reached into
    ``next_states[i]`` and whether it ends the game into ``finished[i]``; trees of games that
    go on move their root there (keeping the subtree when ``reuse``)."""
    for i in range(slots.shape[0]):
        b = slots[i]
        next_states[i, :] = tree.state[b, 0]
        dispatch.apply_action(game_id, next_states[i], actions[i])
        finished[i] = next_states[i, STATUS] != ONGOING
        if finished[i]:
            continue
        if reuse:
            advance(tree, b, actions[i], next_states[i])
        else:
            reset_root(tree, b, next_states[i])
