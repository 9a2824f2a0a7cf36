"""Self-play: many games at once through the batched search, recording training targets."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from zeroplay.games import STATE_SIZE, Game
from zeroplay.games.base import PLY
from zeroplay.learn.config import SelfPlayConfig
from zeroplay.learn.samples import Samples
from zeroplay.search.cache import CachedEvaluator
from zeroplay.search.config import SearchConfig
from zeroplay.search.searcher import Searcher


@dataclass
class SelfPlayStats:
    games: int
    positions: int  # recorded as training samples (with playout caps, the full searches)
    seconds: float
    inference_seconds: float
    search_seconds: float  # inside the search, evaluator calls excluded
    wins_first: int
    draws: int
    wins_second: int
    resignations: int
    false_resignations: int  # in no-resign games: the side that would have resigned did not lose
    would_resign: int
    failed_expansions: int = 0  # leaves the trees had no room for (must stay 0)
    cache_lookups: int = 0  # leaves asked of the evaluation cache
    cache_hits: int = 0  # of which answered from it, without a network call
    evaluator_calls: int = 0  # batches of leaves handed to the evaluator
    leaves_evaluated: int = 0  # leaves in them (their mean size: the batch the network sees)
    moves: int = 0  # moves played, recorded or not
    restarts: int = 0  # games begun from a given state (zeroplay.learn.restarts)

    @property
    def mean_batch(self) -> float:
        return self.leaves_evaluated / max(1, self.evaluator_calls)

    @property
    def games_per_second(self) -> float:
        return self.games / self.seconds

    @property
    def positions_per_second(self) -> float:
        return self.positions / self.seconds


def search_config(cfg: SelfPlayConfig) -> SearchConfig:
    return SearchConfig(simulations=cfg.simulations, c_puct=cfg.c_puct,
                        fpu_value=-cfg.fpu_reduction, fpu_relative=True,
                        dirichlet_epsilon=cfg.dirichlet_epsilon, search=cfg.search,
                        max_considered_actions=cfg.max_considered_actions,
                        gumbel_scale=cfg.gumbel_scale, forced_playouts=cfg.forced_playouts)


def noisy_full_searches(cfg: SelfPlayConfig) -> bool:
    """Whether full searches mix Dirichlet noise into the root (Gumbel explores by its draw)."""
    return cfg.dirichlet_epsilon > 0 and cfg.search != "gumbel"


def policy_targets(out, proven_targets: bool) -> np.ndarray:
    """Each searched root's policy target (float32): the search's, or with
    ``proven_targets`` the exact one where the root is proven won or drawn."""
    exact = proven_targets & out.has_exact_policy
    return np.where(exact[:, None], out.exact_policy, out.policy).astype(np.float32)


def game_samples(game: Game, index: int, history: list, winner: int,
                 before_random: int, end_ply: int) -> Samples:
    """One game's training samples. The value target is the final outcome, except for the
    first ``before_random`` positions (those before the game's last random move), which
    take their own search value: a random move's result is not theirs to learn. The game
    ended at ply ``end_ply`` (-1: by resignation)."""
    planes, legal, policy, players, plies, values, states = zip(*history, strict=True)
    outcome = np.array([0.0 if winner == 0 else (1.0 if p == winner else -1.0)
                        for p in players], dtype=np.float32)
    search_value = np.array(values, dtype=np.float32)
    outcome[:before_random] = search_value[:before_random]
    return Samples(planes=np.stack(planes), legal=np.stack(legal),
                   ply=np.array(plies, dtype=np.int16), policy=np.stack(policy),
                   value=outcome, search_value=search_value,
                   game=np.full(len(outcome), index, dtype=np.int32), state=np.stack(states),
                   end_ply=np.full(len(outcome), end_ply, dtype=np.int16))


def random_opening(game: Game, plies: int, rng: np.random.Generator) -> np.ndarray:
    """The position after ``plies`` uniformly random moves from the start, none of which
    ends the game (fewer moves where every move would)."""
    state = game.initial_state()
    for _ in range(plies):
        moves = [a for a in game.legal_actions(state)
                 if not game.is_terminal(game.apply(state, int(a)))]
        if not moves:
            break
        state = game.apply(state, int(rng.choice(moves)))
    return state


def play_games(
    game: Game,
    evaluator,
    cfg: SelfPlayConfig,
    seed: int,
    on_game_end: Callable[[], None] | None = None,
    starts: np.ndarray | None = None,
) -> tuple[Samples, SelfPlayStats]:
    """Play ``cfg.games_per_iteration`` games of self-play on ``cfg.parallel_games`` game
    slots searched together (0: every game at once, in lock-step); a slot whose game ends
    starts the next game at once, so the batch stays full until the last game has begun.
    Game ``i`` begins from ``starts[i]`` where given (a state array a row; the games
    beyond them from the opening)."""
    start = time.perf_counter()
    if cfg.cache_entries > 0:  # valid for this call: the network does not change within it
        evaluator = CachedEvaluator(evaluator, game, cfg.cache_entries)
    inference_before = getattr(evaluator, "seconds", 0.0)
    num_games = cfg.games_per_iteration
    pool = min(cfg.parallel_games or num_games, num_games)
    searcher = Searcher(game, evaluator, search_config(cfg), pool, seed=seed)
    rng = np.random.default_rng(seed)
    may_resign = rng.random(num_games) >= cfg.no_resign_fraction
    would_resign_player = [0] * num_games
    history: list[list[tuple[np.ndarray, np.ndarray, np.ndarray, int, int, float,
                             np.ndarray]]] = [[] for _ in range(num_games)]
    restarts = 0 if starts is None else min(len(starts), num_games)
    winners: list[int | None] = [None] * num_games
    end_plies = [-1] * num_games
    resigned = [False] * num_games
    before_random = [0] * num_games
    moves_played = 0  # positions recorded before the game's last random move
    states = np.zeros((pool, STATE_SIZE), dtype=np.int64)
    game_of = np.zeros(pool, dtype=np.int64)  # the game each slot is playing
    started = 0

    def begin(slot: int) -> None:
        nonlocal started
        game_of[slot], started = started, started + 1
        if game_of[slot] < restarts:
            states[slot] = starts[game_of[slot]]
        else:
            plies = (int(rng.integers(0, cfg.random_opening_moves + 1))
                     if cfg.random_opening_moves else 0)
            states[slot] = random_opening(game, plies, rng)
        searcher.set_root(slot, states[slot])

    def end(slot: int, winner: int | None, end_ply: int = -1) -> bool:
        """Record the result (and the ply the game ended at, -1 by resignation); True when
        the slot goes on with a new game."""
        winners[game_of[slot]] = winner
        end_plies[game_of[slot]] = end_ply
        if on_game_end:
            on_game_end()
        if started < num_games:
            begin(slot)
            return True
        return False

    for slot in range(pool):
        begin(slot)
    live = np.arange(pool)
    noisy_search = noisy_full_searches(cfg)
    while len(live):
        full = rng.random(len(live)) < cfg.full_search_fraction  # playout-cap randomisation
        # Noise mixed into a kept root would only steer the few simulations still to come,
        # and the target would be the unnoised search's: noisy full searches start afresh
        # (the evaluation cache still answers for the positions seen before).
        noisy = full & noisy_search
        temperatures = np.where(states[live, PLY] < cfg.temperature_moves, 1.0, 0.0)
        # One search call a move for every live slot, then one advance (below).
        out = searcher.search(live, simulations=np.where(full, cfg.simulations,
                                                         cfg.cheap_simulations),
                              add_noise=noisy, fresh=noisy, temperatures=temperatures)
        # PUCT's policy target is the visit distribution, Gumbel's its improved policy (the
        # paper's, and mctx's action_weights); the exact one where the root is proven won or
        # drawn.
        targets = policy_targets(out, cfg.proven_targets)
        moving, actions, still = [], [], []
        for row, slot in enumerate(live):
            state, index = states[slot], game_of[slot]
            player, value = game.to_move(state), float(out.value[row])
            if full[row]:
                history[index].append((game.encode(state), game.legal_mask(state),
                                       targets[row],
                                       player, int(state[PLY]), value, state.copy()))
            if cfg.resign_threshold > -1 and value < cfg.resign_threshold:
                if may_resign[index]:
                    resigned[index] = True
                    if end(slot, 3 - player):
                        still.append(slot)
                    continue
                if not would_resign_player[index]:
                    would_resign_player[index] = player
            action = int(out.action[row])
            if cfg.random_move_fraction > 0 and rng.random() < cfg.random_move_fraction:
                action = int(rng.choice(np.flatnonzero(game.legal_mask(state))))
                if action != int(out.action[row]):
                    # The outcome now tells of the random move, not of the positions before.
                    before_random[index] = len(history[index])
            moving.append(slot)
            actions.append(action)
        moves_played += len(moving)
        if moving:
            next_states, finished = searcher.advance_many(np.array(moving), np.array(actions))
            for slot, next_state, done in zip(moving, next_states, finished, strict=True):
                states[slot] = next_state
                if not done or end(slot, game.winner(next_state), int(next_state[PLY])):
                    still.append(slot)
        live = np.array(sorted(still), dtype=np.int64)
    parts = [game_samples(game, index, history[index], winners[index], before_random[index],
                          end_plies[index])
             for index in range(num_games) if history[index]]
    samples = Samples.concat(parts) if parts else Samples.empty(game)
    false_resignations = sum(
        1 for index in range(num_games)
        if would_resign_player[index] and winners[index] != 3 - would_resign_player[index]
    )
    inference = getattr(evaluator, "seconds", 0.0) - inference_before
    stats = SelfPlayStats(
        games=num_games, positions=len(samples), seconds=time.perf_counter() - start,
        inference_seconds=inference, search_seconds=searcher.seconds - inference,
        wins_first=sum(w == 1 for w in winners), draws=sum(w == 0 for w in winners),
        wins_second=sum(w == 2 for w in winners), resignations=sum(resigned),
        false_resignations=false_resignations,
        would_resign=sum(1 for p in would_resign_player if p),
        failed_expansions=searcher.failed_expansions,
        cache_lookups=getattr(evaluator, "lookups", 0),
        cache_hits=getattr(evaluator, "hits", 0),
        evaluator_calls=searcher.evaluator_calls,
        leaves_evaluated=searcher.leaves_evaluated, moves=moves_played, restarts=restarts,
    )  # fmt: skip
    return samples, stats
