"""Q transforms: the value each selection rule reads for a node's children (as mctx's
``qtransforms.py``), compiled. Values are for the node's side to move; a child's
``value_sum`` is already from that view (``tree``'s convention).

PUCT reads ``fpu_q``: the exact result of a proven child, the mean of a visited one, and the
first-play-urgency value for an unvisited one. Gumbel reads ``sigma_completed_q``: the
completed Q (unvisited children get the mixed value ``v_mix``, the paper's eq. 33),
optionally min-max rescaled to [0, 1] per node (mctx's default, where its ``value_scale`` 0.1
comes from), times ``sigma``'s scale ``(c_visit + max visits) * c_scale``.
"""

from __future__ import annotations

from numba import njit

from zeroplay.games import compiled_cache

compiled_cache.follow_sources()  # before the kernels: inlined into the loop, they are stamped

LOG_FLOOR = 1e-30  # a zero prior's logit stays finite (the move can still be considered)


# ---- PUCT: first-play urgency ----------------------------------------------------------------


# The walk calls these at every node and child: they take the node's numbers, not the tree,
# because an inlined kernel handed the tree (a tuple of 17 arrays) and branching inside
# leaves numba's reference counting of every array in the walk's loop (a third of PUCT's
# tree-only speed).


@njit(cache=True, inline="always")
def fpu_value(parent_visits, parent_value_sum, params) -> float:
    """The Q of a node's unvisited children, from the node's visits and value sum:
    ``fpu_value``, plus the node's own value for its side to move when ``fpu_relative`` (a
    reduction from the parent's Q)."""
    fpu = params.fpu_value
    if params.fpu_relative and parent_visits > 0:
        fpu += -parent_value_sum / parent_visits
    return fpu


@njit(cache=True, inline="always")
def fpu_q(solved, solved_value, value_sum, visits, fpu) -> float:
    """A child's Q from its proof, value sum and visits: exact when proven, its mean when
    visited, else ``fpu``."""
    if solved:
        return float(solved_value)
    if visits > 0:
        return value_sum / visits
    return fpu


# ---- Gumbel: completed Q and sigma -----------------------------------------------------------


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
            p = max(float(tree.prior[b, child]), LOG_FLOOR)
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
def sigma_scale(tree, b, node, params) -> float:
    """``(c_visit + max_b N(b)) * c_scale``: sigma(q) is this times q."""
    start = tree.first_child[b, node]
    most = 0
    for child in range(start, start + tree.num_children[b, node]):
        most = max(most, tree.visits[b, child])
    return (params.c_visit + most) * params.c_scale


@njit(cache=True)
def sigma_completed_q(tree, b, node, params, out) -> None:
    """``sigma(completed Q)`` of ``node``'s children into ``out[:children]``."""
    completed_q(tree, b, node, out)
    scale = sigma_scale(tree, b, node, params)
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
        out[i] = scale * out[i]
