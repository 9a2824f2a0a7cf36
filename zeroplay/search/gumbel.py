"""Gumbel root search (Danihelka et al., "Policy improvement by planning with Gumbel", ICLR
2022; DeepMind mctx's ``gumbel_muzero_policy``), compiled and batched over trees like PUCT.

At the root, ``m = min(max_considered_actions, legal moves)`` moves are sampled without
replacement by Gumbel-top-k on ``g + logits`` (logits = log priors, ``g`` ~ Gumbel(0, 1) from
the tree's own random stream, times ``gumbel_scale``: 0 makes the search deterministic, the
top ``m`` moves by prior). Sequential halving spends the simulation budget ``n`` on them:
``ceil(log2 m)`` phases, each giving every remaining candidate
``max(1, floor(n / (ceil(log2 m) * remaining)))`` visits and then keeping the better half by
``g + logits + sigma(q)``; once two remain, any leftover simulations keep alternating between
those two (mctx's ``get_sequence_of_considered_visits``), so exactly ``n`` simulations are
spent. The schedule is a table: simulation ``k`` goes to the best-scoring candidate whose
visits this search equal ``schedule[k]``, which is halving without explicit phase state.

Below the root the paper's deterministic rule picks
``argmax_a pi'(a) - N(a) / (1 + sum_b N(b))`` with ``pi' = softmax(logits + sigma(completed
Q))``. ``sigma(q) = (c_visit + max_b N(b)) * c_scale * q`` on raw values in [-1, 1] by
default, or min-max rescaled to [0, 1] per node with ``rescale_values`` (mctx's default, where
its ``value_scale`` 0.1 comes from); completed Q gives unvisited moves the mixed value
``v_mix`` (the paper's eq. 33). The improved policy ``softmax(logits + sigma(completed Q))``
at the root is the search's policy output.

Leaves go through ``zeroplay.search.puct``'s expansion, backup and MCTS-solver code. One leaf per
tree per batch: the halving schedule is sequential, so ``leaves_per_tree`` and
``min_batch_leaves`` are ignored (batches are as large as the number of trees searched). The
walk adds virtual loss only once the leaf is chosen, so selection sees exact counts and the
backup code (which removes it) is shared unchanged.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from zeroplay.search import puct as search
from zeroplay.search import rng as rng_mod

_LOG_FLOOR = 1e-30  # a zero prior's logit stays finite (the move can still be considered)


class GumbelState(NamedTuple):
    """Per-tree state of the current Gumbel search; root children are indexed by their
    offset from the root's ``first_child``."""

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


# ---- the halving schedule ------------------------------------------------------------------


@njit(cache=True)
def considered_visits(m, n, out) -> None:
    """``out[k]``: the visits (this search) of the candidate simulation ``k`` goes to, for
    ``m`` candidates and ``n`` simulations (mctx's ``get_sequence_of_considered_visits``)."""
    if m <= 1:
        for k in range(n):
            out[k] = k
        return
    log2m = 0  # ceil(log2 m), in integers (no float rounding at powers of two)
    while (1 << log2m) < m:
        log2m += 1
    remaining = m
    visits = 0  # every remaining candidate has this many visits at the start of a round
    k = 0
    while k < n:
        extra = max(1, n // (log2m * remaining))
        for _ in range(extra):
            for _ in range(remaining):
                if k < n:
                    out[k] = visits
                    k += 1
            visits += 1
        remaining = max(2, remaining // 2)


# ---- completed Q-values and the improved policy --------------------------------------------


@njit(cache=True, inline="always")
def _logit(prior) -> float:
    return math.log(max(float(prior), _LOG_FLOOR))


@njit(cache=True)
def completed_q(tree, b, node, out) -> None:
    """Each child's value for ``node``'s side to move into ``out[:children]``: exact when
    proven, the mean when visited, else the mixed value ``v_mix`` (eq. 33)."""
    start = tree.first_child[b, node]
    count = tree.num_children[b, node]
    child_visits = 0
    child_sum = 0.0  # children's value sums, node's side to move's view
    visited_prior = 0.0
    visited_prior_q = 0.0
    for i in range(count):
        child = start + i
        n = tree.visits[b, child]
        if n > 0:
            q = tree.value_sum[b, child] / n
            child_visits += n
            child_sum += tree.value_sum[b, child]
            p = max(float(tree.prior[b, child]), _LOG_FLOOR)
            visited_prior += p
            visited_prior_q += p * q
    # The node's own evaluation(s): whatever its value sum holds beyond its children's
    # backups (value_sum is from the view of the player who moved into the node).
    own_visits = tree.visits[b, node] - child_visits
    if own_visits > 0:
        v_hat = (-tree.value_sum[b, node] - child_sum) / own_visits
        v_hat = min(1.0, max(-1.0, v_hat))
    else:
        v_hat = 0.0
    if child_visits > 0:
        v_mix = (v_hat + child_visits * visited_prior_q / visited_prior) / (1 + child_visits)
    else:
        v_mix = v_hat
    for i in range(count):
        child = start + i
        n = tree.visits[b, child]
        if tree.solved[b, child]:
            out[i] = float(tree.solved_value[b, child])
        elif n > 0:
            out[i] = tree.value_sum[b, child] / n
        else:
            out[i] = v_mix


@njit(cache=True, inline="always")
def _sigma_scale(tree, b, node, params) -> float:
    """``(c_visit + max_b N(b)) * c_scale``: sigma(q) is this times q."""
    start = tree.first_child[b, node]
    most = 0
    for child in range(start, start + tree.num_children[b, node]):
        most = max(most, tree.visits[b, child])
    return (params.c_visit + most) * params.c_scale


@njit(cache=True)
def improved_logits(tree, b, node, params, out) -> None:
    """``logits + sigma(completed Q)`` of ``node``'s children into ``out[:children]``."""
    completed_q(tree, b, node, out)
    scale = _sigma_scale(tree, b, node, params)
    start = tree.first_child[b, node]
    count = tree.num_children[b, node]
    if params.rescale_values and count > 0:
        # mctx's min-max over the node's completed Q: small value gaps still move sigma.
        lo, hi = out[0], out[0]
        for i in range(count):
            lo, hi = min(lo, out[i]), max(hi, out[i])
        span = max(hi - lo, 1e-8)
        for i in range(count):
            out[i] = (out[i] - lo) / span
    for i in range(count):
        out[i] = _logit(tree.prior[b, start + i]) + scale * out[i]


@njit(cache=True)
def improved_policy(tree, b, params, out) -> None:
    """The root's improved policy ``softmax(logits + sigma(completed Q))`` into ``out``
    (indexed by action; 0 for illegal moves and before the root is expanded)."""
    out[:] = 0.0
    start = tree.first_child[b, 0]
    count = tree.num_children[b, 0]
    if start < 0 or count == 0:
        return
    scores = np.empty(count, dtype=np.float64)
    improved_logits(tree, b, 0, params, scores)
    top = scores.max()
    total = 0.0
    for i in range(count):
        scores[i] = math.exp(scores[i] - top)
        total += scores[i]
    for i in range(count):
        out[tree.action[b, start + i]] = scores[i] / total


# ---- selection -----------------------------------------------------------------------------


@njit(cache=True)
def draw(tree, gs, b, simulations, params) -> None:
    """Sample the root's candidates (Gumbel-top-k) and lay out the halving schedule."""
    start = tree.first_child[b, 0]
    count = tree.num_children[b, 0]
    keys = np.empty(count, dtype=np.float64)
    for i in range(count):
        u = max(rng_mod.uniform(tree.rng, b), 1e-300)  # in (0, 1): g stays finite
        gs.gumbel[b, i] = -params.gumbel_scale * math.log(-math.log(u))
        gs.considered[b, i] = False
        gs.base_visits[b, i] = tree.visits[b, start + i]
        keys[i] = gs.gumbel[b, i] + _logit(tree.prior[b, start + i])
    m = min(params.max_considered_actions, count)
    for _ in range(m):
        best = -1
        for i in range(count):
            if not gs.considered[b, i] and (best < 0 or keys[i] > keys[best]):
                best = i
        gs.considered[b, best] = True
    considered_visits(m, simulations, gs.schedule[b])
    gs.drawn[b] = True


@njit(cache=True, inline="always")
def _root_child(tree, gs, b, k, params, scores) -> int:
    """The root child simulation ``k`` visits: the best-scoring candidate (by ``g + logits +
    sigma(q)``) among those with ``schedule[k]`` visits this search."""
    start = tree.first_child[b, 0]
    count = tree.num_children[b, 0]
    improved_logits(tree, b, 0, params, scores)
    target = gs.schedule[b, k]
    best, best_score = -1, -1e300
    fewest, fewest_visits = -1, 1 << 30  # fallback, should the counts ever leave the table
    for i in range(count):
        if not gs.considered[b, i]:
            continue
        done = tree.visits[b, start + i] - gs.base_visits[b, i]
        if done < fewest_visits:
            fewest, fewest_visits = i, done
        score = gs.gumbel[b, i] + scores[i]
        if done == target and score > best_score:
            best, best_score = i, score
    return start + (best if best >= 0 else fewest)


@njit(cache=True, inline="always")
def _interior_child(tree, b, node, params, scores) -> int:
    """The deterministic rule below the root, never a proven loss while another move
    exists (a node whose moves are all proven is itself proven: the walk stops there)."""
    start = tree.first_child[b, node]
    count = tree.num_children[b, node]
    improved_logits(tree, b, node, params, scores)
    top = -1e300
    for i in range(count):
        top = max(top, scores[i])
    total = 0.0
    child_visits = 0
    for i in range(count):
        scores[i] = math.exp(scores[i] - top)
        total += scores[i]
        child_visits += tree.visits[b, start + i]
    best, best_score = start, -1e300
    for i in range(count):
        child = start + i
        if tree.solved[b, child] and tree.solved_value[b, child] < 0:
            continue
        score = scores[i] / total - tree.visits[b, child] / (1.0 + child_visits)
        if score > best_score:
            best, best_score = child, score
    return best


@njit(cache=True, inline="always")
def _walk(tree, gs, b, params, scores) -> int:
    """Descend to a leaf with the root move the schedule forces, then put virtual loss on
    the path (after choosing, so selection saw exact counts; the shared backup removes it)."""
    node = _root_child(tree, gs, b, tree.simulations[b], params, scores)
    while tree.first_child[b, node] >= 0 and not tree.solved[b, node]:
        node = _interior_child(tree, b, node, params, scores)
    leaf = node
    while node >= 0:
        tree.visits[b, node] += 1
        tree.value_sum[b, node] -= params.virtual_loss
        node = tree.parent[b, node]
    return leaf


@njit(cache=True)
def select_leaves(game_id, tree, gs, slots, targets, params, leaves, encode_planes) -> int:
    """Gather at most one leaf from each tree ``b`` in ``slots`` that has not finished
    ``targets[b]`` simulations; walks ending on a terminal or proven node are backed up at
    once. Returns how many leaves were written to ``leaves``."""
    count = 0
    scores = np.empty(leaves.legal.shape[1], dtype=np.float64)
    for b in slots:
        while tree.simulations[b] + tree.in_flight[b] < targets[b] and tree.in_flight[b] == 0:
            if tree.first_child[b, 0] < 0:
                if tree.pending[b, 0] or tree.solved[b, 0]:
                    break
                # The root is expanded first (not a simulation, as in PUCT).
                tree.visits[b, 0] += 1
                tree.value_sum[b, 0] -= params.virtual_loss
                search.hand_out(game_id, tree, b, 0, leaves, count, encode_planes)
                count += 1
                break
            if not gs.drawn[b]:
                draw(tree, gs, b, targets[b], params)
            leaf = _walk(tree, gs, b, params, scores)
            if tree.solved[b, leaf]:
                search.backup(tree, b, leaf, -float(tree.solved_value[b, leaf]), False, params)
                tree.simulations[b] += 1
                continue
            search.hand_out(game_id, tree, b, leaf, leaves, count, encode_planes)
            count += 1
            tree.in_flight[b] += 1
            break
    return count


@njit(cache=True)
def run_compiled(game_id, kind, tree, gs, slots, targets, params, leaves) -> None:
    """Search every tree ``b`` in ``slots`` to ``targets[b]`` simulations with a compiled
    evaluator."""
    while True:
        count = select_leaves(game_id, tree, gs, slots, targets, params, leaves, False)
        if count == 0:
            return
        search.evaluate_compiled(game_id, kind, tree, count, leaves)
        search.expand_and_backup(game_id, tree, count, leaves, leaves.priors, leaves.values,
                                 params)


# ---- starting a search and reading its result ----------------------------------------------


@njit(cache=True)
def begin_search(tree, gs, slots, noisy, params, simulations, num_actions) -> None:
    """PUCT's ``begin_search`` (trim, counters, optional Dirichlet noise), and a fresh Gumbel
    draw for each root at its first simulation."""
    search.begin_search(tree, slots, noisy, params, simulations, num_actions)
    for b in slots:
        gs.drawn[b] = False


@njit(cache=True)
def choose_action(tree, gs, b, params) -> int:
    """The move to play: a proven win if there is one; else the candidate with the most
    visits this search (the last halving survivor) maximising ``g + logits + sigma(q)``,
    skipping proven losses while any move is not one. Gumbel noise is the randomness, so no
    temperature; before any simulation this is PUCT's choice."""
    start = tree.first_child[b, 0]
    count = tree.num_children[b, 0]
    if not gs.drawn[b]:
        return search.choose_action(tree, b, 0.0)
    best_win, win_visits = -1, -1
    for i in range(count):
        child = start + i
        won = tree.solved[b, child] and tree.solved_value[b, child] == 1
        if won and tree.visits[b, child] > win_visits:
            best_win, win_visits = child, tree.visits[b, child]
    if best_win >= 0:
        return tree.action[b, best_win]
    scores = np.empty(count, dtype=np.float64)
    improved_logits(tree, b, 0, params, scores)
    most = -1  # visits this search of the surviving candidates (proven losses left out)
    for i in range(count):
        child = start + i
        lost = tree.solved[b, child] and tree.solved_value[b, child] == -1
        if gs.considered[b, i] and not lost:
            most = max(most, tree.visits[b, child] - gs.base_visits[b, i])
    # Best by (tier, score): 2 a surviving candidate, 1 any move not proven lost, 0 any.
    best, best_tier, best_score = 0, -1, -1e300
    for i in range(count):
        child = start + i
        lost = tree.solved[b, child] and tree.solved_value[b, child] == -1
        done = tree.visits[b, child] - gs.base_visits[b, i]
        tier = 0 if lost else 1
        if tier == 1 and gs.considered[b, i] and done == most:
            tier = 2
        score = gs.gumbel[b, i] + scores[i]
        if tier > best_tier or (tier == best_tier and score > best_score):
            best, best_tier, best_score = i, tier, score
    return tree.action[b, start + best]
