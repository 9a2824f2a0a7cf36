"""The search loop, compiled end to end and batched over trees: one loop for PUCT and Gumbel,
which differ only in the rule id handed to ``action_selection`` (as mctx's ``search.py``).

One search step over a batch of trees is three calls:

1. ``select_leaves`` walks each tree from the root to an unexpanded leaf by the rule's
   ``select_child`` (virtual loss keeps several walks in one tree apart) and writes the
   leaves' encodings and legal masks into a ``LeafBuffer``; walks that end on a terminal or
   proven node are backed up at once with their exact value;
2. the evaluator turns the leaves into priors and values (one network call for the batch);
3. ``expand_and_backup`` expands the leaves, backs their values up (negamax) and propagates
   proven results (MCTS-solver, ``tree.try_prove``).

``run_compiled`` runs the same three steps in one compiled loop for the evaluators that are
compiled themselves (uniform, random rollouts), so the interpreter never runs per simulation.
``begin_search`` starts a search and ``read_roots`` writes its ``SearchOutput``.

Where the rules differ inside the loop, it says so: Gumbel's halving schedule is sequential,
so a Gumbel tree has one leaf in flight at a time (``leaves_per_tree`` is 1), and its walk puts
virtual loss down only once the leaf is chosen, so selection sees exact counts (PUCT's puts it
down on the way, so parallel walks spread); the backup, which removes it, is the same.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from zeroplay.games import dispatch
from zeroplay.games.base import STATE_SIZE
from zeroplay.search import rng as rng_mod
from zeroplay.search.action_selection import (
    GUMBEL,
    PUCT,
    choose_action,
    draw,
    improved_policy,
    pruned_visits,
    select_child,
)
from zeroplay.search.rollout import playout_with
from zeroplay.search.tree import (
    NO_NOISE,
    NOISE_PENDING,
    NOISED,
    clear_root,
    init_node,
    make_room,
    try_prove,
)

UNIFORM, ROLLOUT = 0, 1  # compiled evaluator kinds


# ---- selection -----------------------------------------------------------------------------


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
def _walk(rule, tree, gs, b, params, scores) -> int:
    """Descend from the root by the rule's ``select_child`` to an unexpanded or proven node
    (the root itself when unexpanded) and return it, the path carrying virtual loss."""
    node = 0
    if rule == PUCT:
        _add_virtual_loss(tree, b, node, params)
    while tree.first_child[b, node] >= 0:
        if node != 0 and tree.solved[b, node]:
            break
        node = select_child(rule, tree, gs, b, node, params, scores)
        if rule == PUCT:
            _add_virtual_loss(tree, b, node, params)
    if rule != PUCT:
        step = node
        while step >= 0:
            _add_virtual_loss(tree, b, step, params)
            step = tree.parent[b, step]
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
def select_leaves(game_id, rule, tree, gs, slots, targets, leaves_per_tree, params, leaves,
                  encode_planes) -> int:
    """Gather up to ``leaves_per_tree`` leaves (Gumbel: 1) from each tree ``b`` in ``slots``
    that has not yet finished ``targets[b]`` simulations. Returns how many leaves were
    written to ``leaves``."""
    if rule == GUMBEL:
        leaves_per_tree = 1  # the halving schedule is sequential
    scores = np.empty(leaves.legal.shape[1], dtype=np.float64)  # the rules' scratch
    count = 0
    for b in slots:
        taken = 0
        while taken < leaves_per_tree and tree.simulations[b] + tree.in_flight[b] < targets[b]:
            if rule == GUMBEL and tree.first_child[b, 0] >= 0 and not gs.drawn[b]:
                draw(tree, gs, b, targets[b], params)
            leaf = _walk(rule, tree, gs, b, params, scores)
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
                break  # the root itself is being expanded (not a simulation): nothing below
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
    if node == 0 and tree.root_noise[b] == NOISE_PENDING:
        _mix_root_noise(tree, b, params)
        tree.root_noise[b] = NOISED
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
def run_compiled(game_id, kind, rule, tree, gs, slots, targets, leaves_per_tree, params,
                 leaves) -> None:
    """Search every tree ``b`` in ``slots`` to ``targets[b]`` simulations with a compiled
    evaluator."""
    while True:
        count = select_leaves(game_id, rule, tree, gs, slots, targets, leaves_per_tree, params,
                              leaves, False)
        if count == 0:
            return
        evaluate_compiled(game_id, kind, tree, count, leaves)
        expand_and_backup(game_id, tree, count, leaves, leaves.priors, leaves.values, params)


# ---- starting a search and reading its result ----------------------------------------------


@njit(cache=True)
def begin_search(tree, gs, slots, noisy, fresh, params, simulations, num_actions) -> None:
    """Start a search of each tree ``b`` in ``slots``: drop the kept subtree where
    ``fresh[b]``, trim one that would leave too little room for ``simulations`` more, reset
    the per-search counters and the Gumbel draw, and arrange Dirichlet noise at the root
    where ``noisy[b]``."""
    needed = (simulations + 1) * num_actions  # the root and one leaf a simulation
    for b in slots:
        if fresh[b]:
            clear_root(tree, b)
        make_room(tree, b, needed)
        tree.simulations[b] = 0
        tree.in_flight[b] = 0
        tree.root_noise[b] = NO_NOISE
        gs.drawn[b] = False
        if noisy[b] and params.dirichlet_epsilon > 0.0:
            if tree.first_child[b, 0] >= 0:
                _mix_root_noise(tree, b, params)  # a root kept from the last move (tree reuse)
                tree.root_noise[b] = NOISED
            else:
                tree.root_noise[b] = NOISE_PENDING  # mixed in when the root is expanded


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
def root_move_values(tree, b, out) -> None:
    """Each root move's value for the root's side to move into ``out`` (by action): exact
    where proven, else its search average; NaN where not visited."""
    out[:] = np.nan
    start = tree.first_child[b, 0]
    if start < 0:
        return
    for child in range(start, start + tree.num_children[b, 0]):
        if tree.solved[b, child]:  # stored for the side that moved into the child
            out[tree.action[b, child]] = float(tree.solved_value[b, child])
        elif tree.visits[b, child] > 0:
            out[tree.action[b, child]] = tree.value_sum[b, child] / tree.visits[b, child]


@njit(cache=True)
def exact_policy(tree, b, out) -> bool:
    """Where the root is proven won or drawn: the visit shares of the moves proven to keep
    that result (uniform over them where none was visited) into ``out``, and True; else
    ``out`` is 0 and False (a lost root's moves all lose alike)."""
    out[:] = 0.0
    if not tree.solved[b, 0] or -tree.solved_value[b, 0] < 0:
        return False
    result = -tree.solved_value[b, 0]  # for the side to move at the root
    start = tree.first_child[b, 0]
    if start < 0:
        return False
    keeping, total = 0, 0.0
    for child in range(start, start + tree.num_children[b, 0]):
        if tree.solved[b, child] and tree.solved_value[b, child] == result:
            out[tree.action[b, child]] = tree.visits[b, child]
            keeping += 1
            total += tree.visits[b, child]
    if keeping == 0:
        return False
    if total == 0.0:
        for child in range(start, start + tree.num_children[b, 0]):
            if tree.solved[b, child] and tree.solved_value[b, child] == result:
                out[tree.action[b, child]] = 1.0
        total = float(keeping)
    for a in range(out.shape[0]):
        out[a] /= total
    return True


@njit(cache=True)
def read_roots(rule, tree, gs, slots, temperatures, params, out) -> None:
    """Write row ``i`` of the ``SearchOutput`` ``out`` for tree ``slots[i]``, the move chosen
    at ``temperatures[i]`` (the choice draws on the tree's random stream, as a move does)."""
    for i in range(slots.shape[0]):
        b = slots[i]
        root_visits(tree, b, out.visits[i])
        out.value[i] = root_value(tree, b)
        out.proven[i] = tree.solved[b, 0]
        out.proven_value[i] = -tree.solved_value[b, 0] if tree.solved[b, 0] else 0
        out.action[i] = choose_action(rule, tree, gs, b, temperatures[i], params)
        if rule == GUMBEL:
            improved_policy(tree, b, params, out.policy[i])
        else:
            if params.forced_playouts > 0.0 and tree.root_noise[b] == NOISED:
                pruned_visits(tree, b, params, out.policy[i])
            else:
                for a in range(out.visits.shape[1]):
                    out.policy[i, a] = out.visits[i, a]
            total = 0.0
            for a in range(out.visits.shape[1]):
                total += out.policy[i, a]
            for a in range(out.visits.shape[1]):
                out.policy[i, a] = out.policy[i, a] / total if total > 0 else 0.0
        out.has_exact_policy[i] = exact_policy(tree, b, out.exact_policy[i])
        root_move_values(tree, b, out.move_values[i])
