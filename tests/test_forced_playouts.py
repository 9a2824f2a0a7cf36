"""KataGo's forced playouts and policy-target pruning (``SearchConfig.forced_playouts``)."""

from __future__ import annotations

import math

import numpy as np

from zeroplay.games import CONNECT4
from zeroplay.search import loop
from zeroplay.search.action_selection import PUCT
from zeroplay.search.base import make_gumbel_state, make_search_output
from zeroplay.search.config import SearchConfig
from zeroplay.search.searcher import Searcher
from zeroplay.search.tree import NO_NOISE, NOISED, make_tree


class FavouriteColumn:
    """Prior 0.94 on the centre column, 0.01 on each other, every position even (value 0):
    PUCT left alone gives the other columns few visits."""

    compiled_kind = None
    needs_planes = False

    def evaluate(self, game, planes, legal, states):
        priors = np.where(legal, 0.01, 0.0).astype(np.float32)
        priors[:, 3] = np.where(legal[:, 3], 0.94, 0.0)
        return priors, np.zeros(len(legal), dtype=np.float32)


def searched_roots(forced: float, noise: bool = True, trees: int = 8):
    config = SearchConfig(simulations=200, dirichlet_epsilon=0.25, forced_playouts=forced)
    searcher = Searcher(CONNECT4, FavouriteColumn(), config, num_trees=trees, seed=3)
    slots = np.arange(trees)
    for slot in slots:
        searcher.set_root(slot, CONNECT4.initial_state())
    out = searcher.search(slots, add_noise=noise)
    tree = searcher.tree
    starts = tree.first_child[slots, 0]
    priors = np.stack([tree.prior[b, s:s + 7] for b, s in zip(slots, starts, strict=True)])
    return out, priors, tree.visits[slots, 0]


def shortfalls(out, priors, root_visits, k: float = 2.0) -> np.ndarray:
    """For each root move: how far its visits fall below sqrt(k * prior * root visits) - 1
    (the bound is checked before each visit, against the visits the root had then)."""
    bound = np.sqrt(k * priors * root_visits[:, None]) - 1
    return bound - out.visits


def test_forced_playouts_give_every_root_move_its_share():
    out, priors, root_visits = searched_roots(forced=2.0)
    assert shortfalls(out, priors, root_visits).max() <= 0
    # Without forcing, the same searches leave some moves below their share.
    plain, plain_priors, plain_visits = searched_roots(forced=0.0)
    assert shortfalls(plain, plain_priors, plain_visits).max() > 0


def test_without_noise_forced_playouts_change_nothing():
    forced, _, _ = searched_roots(forced=2.0, noise=False)
    plain, _, _ = searched_roots(forced=0.0, noise=False)
    assert np.array_equal(forced.visits, plain.visits)
    assert np.array_equal(forced.policy, plain.policy)


def test_the_pruned_target_keeps_the_best_move_and_never_adds_visits():
    out, _, _ = searched_roots(forced=2.0)
    visits = out.visits.astype(np.float64)
    best = visits.argmax(axis=1)
    rows = np.arange(len(visits))
    # the most visited move keeps all its visits: its share can only grow
    assert np.all(out.policy[rows, best] >= visits[rows, best] / visits.sum(axis=1) - 1e-6)
    # every other move's target is at most its visits, in the best move's units
    scaled = out.policy * (visits[rows, best] / out.policy[rows, best])[:, None]
    assert np.all(scaled <= visits + 1e-6)
    assert np.any(scaled < visits - 0.5)  # and forcing's visits were taken back somewhere
    assert np.allclose(out.policy.sum(axis=1), 1.0)


def hand_built_root(noised: bool):
    """A root with 100 visits and three children, as numbers worked by hand below."""
    tree = make_tree(1, 8, np.zeros(1, dtype=np.uint64))
    tree.first_child[0, 0], tree.num_children[0, 0] = 1, 3
    tree.visits[0, 0], tree.value_sum[0, 0] = 100, -38.0
    for child, (visits, value_sum, prior) in enumerate(
            [(80, 40.0, 0.6), (15, 0.0, 0.3), (4, -2.0, 0.1)], start=1):
        tree.action[0, child] = child - 1
        tree.visits[0, child] = visits
        tree.value_sum[0, child] = value_sum
        tree.prior[0, child] = prior
        tree.parent[0, child] = 0
    tree.root_noise[0] = NOISED if noised else NO_NOISE
    return tree


def read(tree):
    params = SearchConfig(c_puct=1.5, forced_playouts=2.0).params(3)
    out = make_search_output(1, 3)
    loop.read_roots(PUCT, tree, make_gumbel_state(1, 1, 0), np.zeros(1, dtype=np.int64),
                    np.zeros(1), params, out)
    return out


def test_pruning_matches_the_rule_worked_by_hand():
    # The most visited move (Q 0.5) scores 0.5 + 1.5 * 0.6 * 10 / 81 = 0.611. The second
    # (Q 0) stays below that from 7 visits (4.5 / 8 = 0.5625) and has sqrt(2 * 0.3 * 100) =
    # 7.75 forced ones, so it keeps max(7, ceil(15 - 7.75)) = 8; the third (Q -0.5) stays
    # below from 1 visit, may lose all 4 (sqrt(20) = 4.47) and, cut to 1, is pruned.
    out = read(hand_built_root(noised=True))
    assert np.allclose(out.policy[0], np.array([80, 8, 0]) / 88)
    assert list(out.visits[0]) == [80, 15, 4]  # the visits themselves stay as searched
    assert math.isclose(out.policy[0].sum(), 1.0, rel_tol=1e-6)


def test_a_root_searched_without_noise_is_not_pruned():
    out = read(hand_built_root(noised=False))
    assert np.allclose(out.policy[0], np.array([80, 15, 4]) / 99)
