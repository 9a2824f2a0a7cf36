"""Action selection: where PUCT and Gumbel search differ (as mctx's ``action_selection.py``),
compiled. ``select_child`` is the rule the loop's walk follows at each node and
``choose_action`` the move a search plays; both dispatch on the rule id (``PUCT``,
``GUMBEL``), a plain integer, so the one loop stays one cached kernel for both rules.

PUCT (AlphaZero's): at every node the child maximising
``Q + c_puct * P * sqrt(N_parent) / (1 + N)``, Q by ``qtransforms.fpu_q``; proven losses are
skipped while another move exists, and a proven root follows its best proven child. The move
played is the most visited (ties at random), or sampled by ``visits ** (1 / T)``. With
``forced_playouts`` (KataGo's), a noised root's moves get a minimum share of visits first, and
``pruned_visits`` takes the unneeded ones back out of the policy target.

Gumbel (Danihelka et al., "Policy improvement by planning with Gumbel", ICLR 2022; mctx's
``gumbel_muzero_policy``): at the root, ``m = min(max_considered_actions, legal moves)``
moves are sampled without replacement by Gumbel-top-k on ``g + logits`` (logits = log
priors, ``g`` ~ Gumbel(0, 1) from the tree's own random stream, times ``gumbel_scale``: 0
makes the search deterministic, the top ``m`` moves by prior). Sequential halving spends the
simulation budget ``n`` on them: ``ceil(log2 m)`` phases, each giving every remaining
candidate ``max(1, floor(n / (ceil(log2 m) * remaining)))`` visits and then keeping the
better half by ``g + logits + sigma(q)``; once two remain, any leftover simulations keep
alternating between those two (mctx's ``get_sequence_of_considered_visits``), so exactly
``n`` simulations are spent. The schedule is a table: simulation ``k`` goes to the
best-scoring candidate whose visits this search equal ``schedule[k]``, which is halving
without explicit phase state. Below the root the paper's deterministic rule picks
``argmax_a pi'(a) - N(a) / (1 + sum_b N(b))`` with ``pi' = softmax(logits + sigma(completed
Q))`` (``qtransforms.sigma_completed_q``); ``pi'`` at the root, the improved policy, is the
search's policy output. The move played is the last halving survivor.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from zeroplay.games import compiled_cache
from zeroplay.search import rng as rng_mod
from zeroplay.search.qtransforms import LOG_FLOOR, fpu_q, fpu_value, sigma_completed_q
from zeroplay.search.tree import NOISED

compiled_cache.follow_sources()  # before the kernels: inlined into the loop, they are stamped

PUCT, GUMBEL = 0, 1  # rule ids (``SearchConfig.search``'s "puct" and "gumbel")


# ---- PUCT ------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def puct_score(q, prior, sqrt_parent_visits, visits, c_puct) -> float:
    """``Q + c_puct * P * sqrt(N_parent) / (1 + N)``."""
    return q + c_puct * prior * sqrt_parent_visits / (1 + visits)


@njit(cache=True, inline="always")
def puct_child(tree, b, node, params) -> int:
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
    sqrt_visits = math.sqrt(max(tree.visits[b, node], 1))
    fpu = fpu_value(tree.visits[b, node], tree.value_sum[b, node], params)
    # Forced playouts: at a noised root, a move below sqrt(k * prior * visits) goes first.
    forced = params.forced_playouts * (tree.root_noise[b] == NOISED) * (node == 0)
    best, best_score = -1, -1e30
    for child in range(start, end):
        if tree.solved[b, child] and tree.solved_value[b, child] < 0:
            continue  # a proven loss for the side to move here
        visits = tree.visits[b, child]
        prior = tree.prior[b, child]
        q = fpu_q(tree.solved[b, child], tree.solved_value[b, child], tree.value_sum[b, child],
                  visits, fpu)
        score = puct_score(q, prior, sqrt_visits, visits, params.c_puct)
        if forced > 0.0 and visits < math.sqrt(forced * prior) * sqrt_visits:
            score = FORCED_SCORE + prior  # the most probable forced move first
        if score > best_score:
            best, best_score = child, score
    return best


FORCED_SCORE = 1e9  # above any PUCT score


@njit(cache=True)
def pruned_visits(tree, b, params, out) -> None:
    """The root's visits with KataGo's policy-target pruning, into ``out`` (by action):
    every move but the most visited loses up to its ``sqrt(k * prior * visits)`` forced
    playouts as long as its PUCT score stays below the most visited move's, and a move cut
    to one visit or none gets 0. The moves forcing and noise alone made the search try
    then do not teach the network to try them."""
    out[:] = 0.0
    start = tree.first_child[b, 0]
    if start < 0:
        return
    end = start + tree.num_children[b, 0]
    top = start
    for child in range(start, end):
        if tree.visits[b, child] > tree.visits[b, top]:
            top = child
    parent_visits = tree.visits[b, 0]
    sqrt_visits = math.sqrt(max(parent_visits, 1))
    fpu = fpu_value(parent_visits, tree.value_sum[b, 0], params)
    top_q = fpu_q(tree.solved[b, top], tree.solved_value[b, top], tree.value_sum[b, top],
                  tree.visits[b, top], fpu)
    top_score = puct_score(top_q, tree.prior[b, top], sqrt_visits, tree.visits[b, top],
                           params.c_puct)
    for child in range(start, end):
        visits = tree.visits[b, child]
        if child == top or visits == 0:
            out[tree.action[b, child]] = visits
            continue
        q = fpu_q(tree.solved[b, child], tree.solved_value[b, child], tree.value_sum[b, child],
                  visits, fpu)
        margin = top_score - q
        keep = visits
        if margin > 0.0:
            # the fewest visits n with q + c * P * sqrt(N) / (1 + n) < top_score
            needed = params.c_puct * tree.prior[b, child] * sqrt_visits / margin
            fewest = max(0, math.floor(needed - 1.0) + 1)
            forced = math.sqrt(params.forced_playouts * tree.prior[b, child] * parent_visits)
            keep = min(visits, max(fewest, math.ceil(visits - forced)))
        out[tree.action[b, child]] = 0 if keep < visits and keep <= 1 else keep


@njit(cache=True)
def choose_by_visits(tree, b, temperature) -> int:
    """PUCT's move from tree ``b``'s root, by visit counts.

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


# ---- Gumbel: the draw and the halving schedule -----------------------------------------------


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


@njit(cache=True, inline="always")
def _logit(prior) -> float:
    return math.log(max(float(prior), LOG_FLOOR))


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


# ---- Gumbel: the improved policy and the selection rules -------------------------------------


@njit(cache=True)
def improved_logits(tree, b, node, params, out) -> None:
    """``logits + sigma(completed Q)`` of ``node``'s children into ``out[:children]``."""
    sigma_completed_q(tree, b, node, params, out)
    start = tree.first_child[b, node]
    for i in range(tree.num_children[b, node]):
        out[i] = _logit(tree.prior[b, start + i]) + out[i]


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


@njit(cache=True, inline="always")
def gumbel_root_child(tree, gs, b, k, params, scores) -> int:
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
def gumbel_interior_child(tree, b, node, params, scores) -> int:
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


@njit(cache=True)
def choose_gumbel(tree, gs, b, params) -> int:
    """Gumbel's move: a proven win if there is one; else the candidate with the most visits
    this search (the last halving survivor) maximising ``g + logits + sigma(q)``, skipping
    proven losses while any move is not one. Gumbel noise is the randomness, so no
    temperature; before any simulation this is PUCT's choice at temperature 0."""
    start = tree.first_child[b, 0]
    count = tree.num_children[b, 0]
    if not gs.drawn[b]:
        return choose_by_visits(tree, b, 0.0)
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


# ---- the rules by id -------------------------------------------------------------------------


@njit(cache=True, inline="always")
def select_child(rule, tree, gs, b, node, params, scores) -> int:
    """The child of expanded ``node`` a walk goes to (``scores``: scratch, one per action)."""
    if rule == GUMBEL:
        if node == 0:
            return gumbel_root_child(tree, gs, b, tree.simulations[b], params, scores)
        return gumbel_interior_child(tree, b, node, params, scores)
    return puct_child(tree, b, node, params)


@njit(cache=True)
def choose_action(rule, tree, gs, b, temperature, params) -> int:
    """The move a search of tree ``b`` plays. Gumbel ignores ``temperature``: its Gumbel draw
    already samples (the final choice is a sample from the improved policy, in the limit)."""
    if rule == GUMBEL:
        return choose_gumbel(tree, gs, b, params)
    return choose_by_visits(tree, b, temperature)
