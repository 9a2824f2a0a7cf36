"""The evaluation cache: exact keys, mirrored entries mapped back, search results unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from zeroplay.games import CONNECT4, TICTACTOE
from zeroplay.play.perfect import solve_all
from zeroplay.search.cache import CachedEvaluator, position_keys
from zeroplay.search.config import SearchConfig
from zeroplay.search.searcher import Searcher


class HashedEvaluator:
    """Priors and a value that depend on the position alone (not on the batch): a stand-in
    network whose outputs a cache must reproduce exactly. ``equivariant`` makes mirror
    images get mirrored outputs, as an exactly symmetric network would."""

    compiled_kind = None
    needs_planes = True

    def __init__(self, game, equivariant=False):
        self.game = game
        self.equivariant = equivariant
        self.positions = 0

    def _raw(self, planes):
        if not len(planes):
            return np.zeros((0, self.game.num_actions)), np.zeros(0, dtype=np.float32)
        keys = position_keys(planes)
        rng = [np.random.default_rng(int(k % np.uint64(2**63))) for k in keys]
        logits = np.stack([r.normal(size=self.game.num_actions) for r in rng])
        return logits, np.array([r.uniform(-0.9, 0.9) for r in rng], dtype=np.float32)

    def evaluate(self, game, planes, legal, states):
        self.positions += len(planes)
        logits, values = self._raw(planes)
        if self.equivariant:  # the output of the canonical image, mapped back
            mirror = game.symmetries[1]
            image = game.transform_planes(planes, mirror)
            flip = position_keys(image) < position_keys(planes)
            image_logits, image_values = self._raw(image[flip])
            logits[flip] = image_logits[:, np.argsort(mirror.action_source)]
            values[flip] = image_values
        priors = np.where(legal, np.exp(logits), 0.0)
        return (priors / priors.sum(axis=1, keepdims=True)).astype(np.float32), values


def test_keys_tell_every_tic_tac_toe_position_apart():
    planes = np.stack([TICTACTOE.encode(p.state) for p in solve_all(TICTACTOE)])
    keys = position_keys(planes)
    assert len(set(keys.tolist())) == len(planes) == 4520 and (keys != 0).all()


def play_some_moves(game, evaluator, games=4, moves=6, simulations=200, seed=3):
    """Visit counts after each move of a few games searched together, with tree reuse."""
    searcher = Searcher(game, evaluator, SearchConfig(simulations=simulations), games, seed)
    states = [game.initial_state() for _ in range(games)]
    for slot, state in enumerate(states):
        searcher.set_root(slot, state)
    history = []
    for _ in range(moves):
        out = searcher.search(np.arange(games))
        history.append(out.visits.copy())
        for slot in range(games):
            action = int(out.action[slot])
            states[slot] = game.apply(states[slot], action)
            searcher.advance(slot, action, states[slot])
    return np.stack(history)


@pytest.mark.parametrize("entries", [1 << 16, 8])  # 8: constant eviction
def test_search_is_unchanged_by_the_cache(entries):
    plain = play_some_moves(CONNECT4, HashedEvaluator(CONNECT4))
    inner = HashedEvaluator(CONNECT4)
    cached = CachedEvaluator(inner, CONNECT4, entries, symmetric=False)
    assert np.array_equal(play_some_moves(CONNECT4, cached), plain)
    assert cached.lookups > 0 and inner.positions == cached.lookups - cached.hits
    if entries > 8:
        assert cached.hits > 0  # the games share their openings


def test_mirrored_positions_share_an_entry_mapped_back():
    inner = HashedEvaluator(CONNECT4, equivariant=True)
    plain = play_some_moves(CONNECT4, HashedEvaluator(CONNECT4, equivariant=True))
    symmetric = CachedEvaluator(inner, CONNECT4, 1 << 16, symmetric=True)
    assert np.array_equal(play_some_moves(CONNECT4, symmetric), plain)
    alone = CachedEvaluator(HashedEvaluator(CONNECT4, equivariant=True), CONNECT4, 1 << 16,
                            symmetric=False)
    play_some_moves(CONNECT4, alone)
    assert symmetric.hits > alone.hits  # mirror images found each other's entries
    # A position and its mirror: the second is answered from the first's entry, mirrored.
    cache = CachedEvaluator(HashedEvaluator(CONNECT4), CONNECT4, 64, symmetric=True)
    states = [CONNECT4.play_sequence(m)[0] for m in ("1123", "7765")]
    batch = [(CONNECT4.encode(s)[None], CONNECT4.legal_mask(s)[None], s[None]) for s in states]
    first, value = cache.evaluate(CONNECT4, *batch[0])
    mirrored, mirrored_value = cache.evaluate(CONNECT4, *batch[1])
    assert cache.hits == 1 and mirrored_value == value
    assert np.allclose(mirrored[0], first[0][::-1])
