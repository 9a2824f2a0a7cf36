"""Gumbel root search: the halving budget, choices under a perfect value function, the
improved policy, batching, and proven results at the root."""

from __future__ import annotations

import numpy as np
import pytest
from evaluators import PerfectTicTacToe

from zeroplay.games import CONNECT4, TICTACTOE
from zeroplay.play.perfect import solve_all
from zeroplay.search import action_selection
from zeroplay.search.base import SearchOutput
from zeroplay.search.config import SearchConfig
from zeroplay.search.evaluators import RolloutEvaluator, UniformEvaluator
from zeroplay.search.searcher import Searcher


class PythonUniform:
    compiled_kind = None
    needs_planes = False

    def evaluate(self, game, planes, legal, states):
        return UniformEvaluator().evaluate(game, planes, legal, states)


def gumbel_config(simulations: int, m: int, **changes) -> SearchConfig:
    """Self-play's Gumbel search: the draw at full scale unless ``changes`` say otherwise."""
    changes.setdefault("gumbel_scale", 1.0)
    return SearchConfig(simulations=simulations, search="gumbel", max_considered_actions=m,
                        **changes)


def considered_actions(searcher: Searcher, slot: int = 0) -> list[int]:
    tree = searcher.tree
    start = tree.first_child[slot, 0]
    count = tree.num_children[slot, 0]
    return [int(tree.action[slot, start + i]) for i in range(count)
            if searcher.gumbel.considered[slot, i]]


def root_child_solved(searcher: Searcher, action: int) -> int | None:
    """The proven value of a root move for the side to move at the root, or None."""
    tree = searcher.tree
    start = tree.first_child[0, 0]
    for child in range(start, start + tree.num_children[0, 0]):
        if tree.action[0, child] == action:
            return int(tree.solved_value[0, child]) if tree.solved[0, child] else None
    raise AssertionError(f"no root child for action {action}")


def search_once(game, state, evaluator, config, seed=0) -> tuple[Searcher, SearchOutput]:
    searcher = Searcher(game, evaluator, config, 1, seed=seed)
    searcher.set_root(0, state)
    return searcher, searcher.search(np.array([0]))


# Positions whose moves do not all have the same value: the choice matters. No immediate
# win: a proven root would decide the move without the halving.
def _contested():
    positions = []
    for p in solve_all(TICTACTOE):
        values = p.action_values[p.legal]
        if len(set(values.tolist())) > 1 and p.legal.sum() >= 3:
            immediate = any(TICTACTOE.is_terminal(TICTACTOE.apply(p.state, int(a)))
                            for a in np.flatnonzero(p.legal))
            if not immediate:
                positions.append(p)
    return positions[::40]


CONTESTED = _contested()


def test_schedule_is_mctx_sequential_halving():
    out = np.zeros(8, dtype=np.int32)
    # m=4, n=8: 2 phases; 8 // (2 * 4) = 1 visit each to 4, then 8 // (2 * 2) = 2 to 2.
    action_selection.considered_visits(4, 8, out)
    assert out.tolist() == [0, 0, 0, 0, 1, 1, 2, 2]
    out = np.zeros(2, dtype=np.int32)
    action_selection.considered_visits(2, 2, out)
    assert out.tolist() == [0, 0]
    out = np.zeros(20, dtype=np.int32)
    # m=3, n=20: 20 // (2 * 3) = 3 rounds of 3, then 20 // 4 = 5 rounds of 2 (11 left: 5.5).
    action_selection.considered_visits(3, 20, out)
    assert out.tolist() == [0] * 3 + [1] * 3 + [2] * 3 + [3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8]


@pytest.mark.parametrize("game", [TICTACTOE, CONNECT4], ids=lambda g: g.name)
@pytest.mark.parametrize("m", [2, 3, 7])
@pytest.mark.parametrize("n", [2, 8, 32, 100])
def test_halving_spends_exactly_the_budget(game, m, n):
    evaluator = UniformEvaluator() if n > 8 else PythonUniform()
    searcher = Searcher(game, evaluator, gumbel_config(n, m), 1, seed=n + m)
    state = game.initial_state()
    searcher.set_root(0, state)
    out = searcher.search(np.array([0]))
    visits = out.visits[0]
    assert visits.sum() == n
    # Only the considered moves were visited, each at least once (the first phase) when the
    # budget allows.
    considered = considered_actions(searcher)
    assert len(considered) == m
    visited = set(np.flatnonzero(visits).tolist())
    assert visited <= set(considered)
    assert len(visited) == min(m, n)
    # Tree reuse: the next search adds exactly n root visits again.
    action = int(out.action[0])
    child = game.apply(state, action)
    searcher.advance(0, action, child)
    before = searcher.tree.visits[0, 0]
    out = searcher.search(np.array([0]))
    if not searcher.tree.solved[0, 0]:
        assert searcher.tree.visits[0, 0] - before == n
    assert out.visits[0].sum() - (before - 1) == n


@pytest.mark.parametrize("m,n", [(2, 2), (3, 3), (4, 4), (7, 7)])
def test_perfect_values_pick_the_best_considered_move(m, n):
    # n = m: one visit per candidate, so each q is the exact value (deeper visits would mix
    # in replies the search has not yet judged). c_scale 1: a value step outweighs any
    # plausible Gumbel gap (e^-50 odds).
    config = gumbel_config(n, m, c_scale=1.0)
    checked = 0
    for p in CONTESTED:
        for seed in range(3):
            searcher, out = search_once(TICTACTOE, p.state, PerfectTicTacToe(), config, seed)
            considered = considered_actions(searcher)
            best_value = max(p.action_values[a] for a in considered)
            chosen = int(out.action[0])
            if chosen in considered:
                assert p.action_values[chosen] == best_value, (p.moves, considered, chosen)
            else:
                # Every candidate was proven lost (its expansion showed a reply that wins at
                # once): another move is played, never worse.
                assert all(root_child_solved(searcher, a) == -1 for a in considered)
                assert p.action_values[chosen] >= best_value
            checked += len({p.action_values[a] for a in considered}) > 1
    assert checked >= 20  # enough cases where the two candidates differed


def test_improved_policy_moves_mass_to_the_better_move():
    config = gumbel_config(2, 2)
    checked = 0
    for p in CONTESTED:
        for seed in range(3):
            searcher, out = search_once(TICTACTOE, p.state, PerfectTicTacToe(), config, seed)
            a, b = considered_actions(searcher)
            if p.action_values[a] == p.action_values[b]:
                continue
            hi, lo = (a, b) if p.action_values[a] > p.action_values[b] else (b, a)
            policy = out.policy[0]  # Gumbel's policy output: the improved policy
            prior = 1.0 / p.legal.sum()
            assert policy[hi] > prior > policy[lo]
            assert policy.sum() == pytest.approx(1.0)
            assert np.all(policy[~p.legal] == 0)
            checked += 1
    assert checked >= 10


def reference_improved_policy(searcher: Searcher, slot: int) -> np.ndarray:
    """The paper's eq. 33 and softmax(logits + sigma(completed Q)) in numpy, from the tree."""
    tree, config = searcher.tree, searcher.config
    start, count = tree.first_child[slot, 0], tree.num_children[slot, 0]
    kids = slice(start, start + count)
    visits = tree.visits[slot, kids].astype(np.float64)
    sums = tree.value_sum[slot, kids]
    prior = tree.prior[slot, kids].astype(np.float64)
    own = tree.visits[slot, 0] - visits.sum()
    v_hat = (-tree.value_sum[slot, 0] - sums.sum()) / own
    seen = visits > 0
    q = np.where(seen, sums / np.maximum(visits, 1), 0.0)
    v_mix = (v_hat + visits.sum() * (prior[seen] * q[seen]).sum() / prior[seen].sum()) / (
        1 + visits.sum())
    completed = np.where(seen, q, v_mix)
    solved = tree.solved[slot, kids]
    completed = np.where(solved, tree.solved_value[slot, kids], completed)
    if config.rescale_values:
        completed = (completed - completed.min()) / max(completed.max() - completed.min(), 1e-8)
    z = np.log(prior) + (config.c_visit + visits.max()) * config.c_scale * completed
    policy = np.exp(z - z.max())
    out = np.zeros(searcher.game.num_actions)
    out[tree.action[slot, kids]] = policy / policy.sum()
    return out


@pytest.mark.parametrize("rescale", [False, True])
@pytest.mark.parametrize("m,n", [(3, 12), (7, 60)])
def test_improved_policy_matches_the_papers_formula(m, n, rescale):
    # Rollout values: the root's own value is not 0, and with m < 7 some moves are unvisited
    # (they get v_mix).
    for moves in ["", "44", "4453"]:
        state, _ = CONNECT4.play_sequence(moves)
        config = gumbel_config(n, m, rescale_values=rescale)
        searcher, out = search_once(CONNECT4, state, RolloutEvaluator(), config, 3)
        assert (out.visits[0] == 0).sum() >= 7 - m
        expected = reference_improved_policy(searcher, 0)
        np.testing.assert_allclose(out.policy[0], expected, rtol=1e-9, atol=1e-12)


def test_without_gumbel_noise_the_top_priors_are_considered_whatever_the_seed():
    from zeroplay.play.agents import make_agent

    evaluator = make_agent(None, CONNECT4, seed=0, rollout_weight=0.0).evaluator
    state, _ = CONNECT4.play_sequence("12")  # no mirror image: no tied priors
    priors, _ = evaluator.policy_value(CONNECT4, state)
    order = np.argsort(-priors)
    assert priors[order[2]] > priors[order[3]] + 1e-3  # a clear top three
    chosen = set()
    for seed in range(4):
        searcher, out = search_once(CONNECT4, state, evaluator,
                                    gumbel_config(8, 3, gumbel_scale=0.0), seed)
        assert set(considered_actions(searcher)) == set(order[:3].tolist())
        chosen.add(int(out.action[0]))
    assert len(chosen) == 1  # deterministic: no draw decides the move
    noisy = {frozenset(considered_actions(search_once(
        CONNECT4, state, evaluator, gumbel_config(8, 3), seed)[0])) for seed in range(8)}
    assert len(noisy) > 1  # with the draw, the candidates vary with the seed


@pytest.mark.parametrize("evaluator", ["rollout", "perfect"])
def test_batched_equals_separate_searches(evaluator):
    if evaluator == "rollout":
        game, openings, make = CONNECT4, ["", "4", "4453", "1234567"], RolloutEvaluator
    else:
        game, openings, make = TICTACTOE, ["", "5", "51", "159"], PerfectTicTacToe
    config = gumbel_config(40, 4)
    batched = Searcher(game, make(), config, len(openings), seed=7)
    seeds = batched.tree.rng.copy()
    for slot, moves in enumerate(openings):
        batched.set_root(slot, game.play_sequence(moves)[0])
    together = batched.search(np.arange(len(openings)))
    for slot, moves in enumerate(openings):
        alone = Searcher(game, make(), config, 1)
        alone.tree.rng[0] = seeds[slot]
        alone.set_root(0, game.play_sequence(moves)[0])
        out = alone.search(np.array([0]))
        assert np.array_equal(out.visits[0], together.visits[slot]), moves
        assert np.array_equal(out.policy[0], together.policy[slot])
        assert out.action[0] == together.action[slot]


@pytest.mark.parametrize("moves,win", [("121212", 0), ("445566", None)])
def test_proven_win_at_the_root_is_played(moves, win):
    state, _ = CONNECT4.play_sequence(moves)
    wins = {a for a in np.flatnonzero(CONNECT4.legal_mask(state))
            if CONNECT4.is_terminal(CONNECT4.apply(state, int(a)))}
    assert win is None or wins == {win}
    for seed in range(12):
        # m=2 of 7 moves: the winning move is often not a candidate, and must still be played.
        _, out = search_once(CONNECT4, state, UniformEvaluator(), gumbel_config(8, 2), seed)
        assert out.action[0] in wins


def test_proven_loss_is_avoided_when_another_move_exists():
    # "12131": the opponent threatens column 1; every other move loses at once.
    state, _ = CONNECT4.play_sequence("12131")
    for seed in range(12):
        # Every move considered and visited: the six losses get proven, the block is played.
        _, out = search_once(CONNECT4, state, UniformEvaluator(), gumbel_config(64, 7), seed)
        assert out.action[0] == 0
        # Two candidates: whatever is played is not a move the search proved lost.
        searcher, out = search_once(CONNECT4, state, UniformEvaluator(), gumbel_config(64, 2),
                                    seed)
        assert root_child_solved(searcher, int(out.action[0])) != -1


def test_search_mode_is_checked():
    with pytest.raises(ValueError, match="search"):
        SearchConfig(search="alphabeta")


def test_agents_and_cli_take_the_search_mode():
    from zeroplay.cli import main as cli
    from zeroplay.play.agents import AgentSpecError, make_agent

    agent = make_agent("mcts:40", TICTACTOE, seed=1, search="gumbel")
    assert agent.config.search == "gumbel" and "gumbel" in agent.name
    state, _ = TICTACTOE.play_sequence("1425")  # X to move: 3 wins at once
    seen = []
    analysis = agent.analyze(state, progress=seen.append)
    assert analysis.best == 2 and analysis.proven
    assert seen == [1.0]  # one search: the halving plans the whole budget
    assert analysis.policy.sum() == pytest.approx(1.0)
    assert make_agent("mcts:40", TICTACTOE).config.search == "puct"
    with pytest.raises(AgentSpecError, match="--search"):
        make_agent("mcts:40", TICTACTOE, search="alphabeta")
    for command in (["analyze", "--game", "tictactoe"], ["eval", "random", "--game", "tictactoe"],
                    ["arena", "random", "--game", "tictactoe"],
                    ["play", "--game", "tictactoe"]):
        args = cli.build_parser().parse_args([*command, "--search", "gumbel"])
        assert args.search == ("gumbel", "gumbel") if command[0] == "arena" else "gumbel"


def test_arena_takes_each_agents_search_and_simulations():
    from zeroplay.cli import main as cli
    from zeroplay.cli.options import agent_from_args

    args = cli.build_parser().parse_args(
        ["arena", "mcts", "mcts", "--game", "tictactoe", "--sims", "8,24",
         "--search", "gumbel,puct"])
    a = agent_from_args(args.agent_a, TICTACTOE, args, 0, side=0)
    b = agent_from_args(args.agent_b, TICTACTOE, args, 1, side=1)
    assert (a.config.search, a.config.simulations) == ("gumbel", 8)
    assert (b.config.search, b.config.simulations) == ("puct", 24)


def test_gumbel_self_play_records_the_improved_policy():
    from zeroplay.learn.config import SelfPlayConfig
    from zeroplay.learn.selfplay import play_games

    cfg = SelfPlayConfig(games_per_iteration=3, simulations=12, search="gumbel",
                         max_considered_actions=4)
    samples, stats = play_games(TICTACTOE, UniformEvaluator(), cfg, seed=2)
    assert stats.games == 3 and stats.failed_expansions == 0
    np.testing.assert_allclose(samples.policy.sum(axis=1), 1.0, rtol=1e-5)
    assert np.all(samples.policy[~samples.legal] == 0)
    # Not visit fractions: unvisited moves keep some mass (12 simulations, 4 candidates).
    first = samples.policy[0]
    assert np.all(first[samples.legal[0]] > 0)


def test_run_config_checks_the_search_mode():
    from zeroplay.learn.config import ConfigError, from_toml, to_toml, validate

    config = from_toml('[selfplay]\nsearch = "gumbel"\n', "tictactoe")
    assert validate(config).selfplay.search == "gumbel"
    assert from_toml(to_toml(config), "tictactoe") == config  # the run folder's copy
    with pytest.raises(ConfigError, match="search"):
        validate(from_toml('[selfplay]\nsearch = "alphabeta"\n', "tictactoe"))
