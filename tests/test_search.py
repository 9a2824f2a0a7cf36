"""The batched PUCT search: invariants, reproducibility, batching, solver, tactics, tree reuse."""

from __future__ import annotations

import io
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from zeroplay.games import CONNECT4, TICTACTOE
from zeroplay.play.agents import make_agent, rollout_mcts
from zeroplay.play.arena import play_match
from zeroplay.search import loop
from zeroplay.search import rng as rng_mod
from zeroplay.search.action_selection import choose_by_visits
from zeroplay.search.base import SearchOutput
from zeroplay.search.config import ROLLOUT_SEARCH, SearchConfig
from zeroplay.search.evaluators import RolloutEvaluator, UniformEvaluator
from zeroplay.search.searcher import Searcher


class PythonUniform:
    """The uniform evaluator, but called from Python once per batch (the network's path)."""

    compiled_kind = None
    needs_planes = True

    def __init__(self):
        self.batches = 0

    def evaluate(self, game, planes, legal, states):
        self.batches += 1
        assert planes.shape[1:] == (game.num_planes, *game.board_shape)
        return UniformEvaluator().evaluate(game, planes, legal, states)


def searched(game, moves, evaluator, config, seed=0) -> tuple[Searcher, SearchOutput]:
    searcher = Searcher(game, evaluator, config, 1, seed=seed)
    state, _ = game.play_sequence(moves)
    searcher.set_root(0, state)
    return searcher, searcher.search(np.array([0]))


@pytest.mark.parametrize("game", [TICTACTOE, CONNECT4], ids=lambda g: g.name)
@pytest.mark.parametrize("leaves_per_tree", [1, 4])
@pytest.mark.parametrize("evaluator", [UniformEvaluator(), RolloutEvaluator()],
                         ids=["uniform", "rollout"])
def test_visit_counts_sum_to_simulations(game, leaves_per_tree, evaluator):
    config = ROLLOUT_SEARCH.with_(simulations=300, leaves_per_tree=leaves_per_tree)
    searcher, out = searched(game, "", evaluator, config)
    assert out.visits[0].sum() == 300
    tree = searcher.tree
    used = tree.node_count[0]
    # Every expanded node's visits are 1 (its own evaluation) + its children's visits,
    # except solved nodes, whose later visits stop at them.
    for node in range(used):
        start, count = tree.first_child[0, node], tree.num_children[0, node]
        if start >= 0 and not tree.solved[0, node]:
            assert tree.visits[0, node] == 1 + tree.visits[0, start:start + count].sum()
    assert not tree.pending[0, :used].any()


@pytest.mark.parametrize("game", [TICTACTOE, CONNECT4], ids=lambda g: g.name)
def test_values_stay_in_range(game):
    searcher, out = searched(game, "", RolloutEvaluator(), ROLLOUT_SEARCH.with_(simulations=2000))
    tree = searcher.tree
    visited = tree.visits[0, : tree.node_count[0]] > 0
    q = tree.value_sum[0, : tree.node_count[0]][visited] / tree.visits[0, : tree.node_count[0]][
        visited
    ]
    assert q.size > 100
    assert np.all(q >= -1.0) and np.all(q <= 1.0)
    assert -1.0 <= out.value[0] <= 1.0
    priors = tree.prior[0, 1 : tree.node_count[0]]
    assert np.all(priors >= 0) and np.all(priors <= 1)


def test_same_seed_same_search_and_other_seed_differs():
    config = ROLLOUT_SEARCH.with_(simulations=500, dirichlet_epsilon=0.25)
    runs = []
    for seed in (3, 3, 4):
        s = Searcher(CONNECT4, RolloutEvaluator(), config, 1, seed=seed)
        s.set_root(0, CONNECT4.initial_state())
        out = s.search(np.array([0]), add_noise=True)
        runs.append((out.visits[0], s.tree.prior[0, 1:8].copy()))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert np.array_equal(runs[0][1], runs[1][1])
    assert not np.array_equal(runs[0][1], runs[2][1])


def test_batched_trees_equal_separate_searches():
    openings = ["", "4", "44", "4453", "1234567", "7654321"]
    config = ROLLOUT_SEARCH.with_(simulations=400, leaves_per_tree=2, dirichlet_epsilon=0.25)
    batched = Searcher(CONNECT4, RolloutEvaluator(), config, len(openings), seed=11)
    seeds = batched.tree.rng.copy()
    for slot, moves in enumerate(openings):
        batched.set_root(slot, CONNECT4.play_sequence(moves)[0])
    together = batched.search(np.arange(len(openings)), add_noise=True)
    for slot, moves in enumerate(openings):
        alone = Searcher(CONNECT4, RolloutEvaluator(), config, 1)
        alone.tree.rng[0] = seeds[slot]
        alone.set_root(0, CONNECT4.play_sequence(moves)[0])
        out = alone.search(np.array([0]), add_noise=True)
        assert np.array_equal(out.visits[0], together.visits[slot]), moves
        assert out.value[0] == together.value[slot]


@pytest.mark.parametrize("leaves_per_tree", [1, 3])
def test_python_evaluator_path_equals_compiled_path(leaves_per_tree):
    config = SearchConfig(simulations=300, leaves_per_tree=leaves_per_tree)
    python_eval = PythonUniform()
    via_python = Searcher(CONNECT4, python_eval, config, 4, seed=5)
    compiled = Searcher(CONNECT4, UniformEvaluator(), config, 4, seed=5)
    outs = []
    for s in (via_python, compiled):
        for slot, moves in enumerate(["", "4", "4444", "123"]):
            s.set_root(slot, CONNECT4.play_sequence(moves)[0])
        outs.append(s.search(np.arange(4)))
    assert np.array_equal(outs[0].visits, outs[1].visits)
    # One evaluator call per batch of leaves, not per simulation.
    assert python_eval.batches <= 300 // leaves_per_tree + 2
    assert python_eval.batches >= 300 // leaves_per_tree


# Hand-made Connect Four tactics, side to move must win at once or block the only threat.
# Blocks: every other move lets the opponent win at once (checked when the list was made).
WIN_NOW = [("445566", {2, 6}), ("121212", {0}), ("1213146", {4})]
BLOCK = [("17273", {3}), ("12131", {0}), ("646744675423112", {5})]


@pytest.mark.parametrize("moves,expected", WIN_NOW)
def test_mcts_takes_an_immediate_win(moves, expected):
    agent = rollout_mcts(CONNECT4, 200, seed=1)
    state, _ = CONNECT4.play_sequence(moves)
    for _ in range(5):
        agent.reset(1)
        analysis = agent.analyze(state)
        assert analysis.best in expected
        assert analysis.value == 1.0  # proven by the solver


@pytest.mark.parametrize("moves,expected", BLOCK)
def test_mcts_blocks_the_opponents_immediate_win(moves, expected):
    agent = rollout_mcts(CONNECT4, 200, seed=1)
    state, _ = CONNECT4.play_sequence(moves)
    for _ in range(5):
        agent.reset(1)
        assert agent.analyze(state).best in expected


# Positions from Pascal Pons' Connect Four test set Test_L3_R1 with their solver scores
# (sign: side to move wins / draw / loses with perfect play).
ENDGAMES = [
    ("736735536662233125221645231174161747474", 1),
    ("725172145435745137634624647321363226765", 1),
    ("11617255152412223243461443755", 3),
    ("75334656563423645523244164617532721772", -1),
    ("57257376776735643232134132244416512466", -1),
    ("12156756715535615116237724723", -2),
    ("76642741435573447574271232313253652656111", 0),
    ("74664616452547232271726175675453511341323", 0),
]


@pytest.mark.parametrize("moves,score", ENDGAMES)
def test_solver_proves_endgames(moves, score):
    agent = rollout_mcts(CONNECT4, 20000, seed=2)
    state, _ = CONNECT4.play_sequence(moves)
    analysis = agent.analyze(state)
    assert analysis.proven
    assert analysis.value == float(np.sign(score))
    child_values = agent.searcher.tree.solved_value[0, 1:1 + np.count_nonzero(
        CONNECT4.legal_mask(state))]
    if score > 0:  # the move chosen must be one of the proven wins
        tree = agent.searcher.tree
        chosen = next(c for c in range(1, 1 + len(child_values))
                  if tree.action[0, c] == analysis.best)
        assert tree.solved[0, chosen] and tree.solved_value[0, chosen] == 1


def test_never_plays_a_proven_loss_when_another_move_exists():
    # Side to move (O) must block column 4; every other move loses at once.
    agent = rollout_mcts(CONNECT4, 2000, seed=4)
    state, _ = CONNECT4.play_sequence("17273")
    agent.analyze(state)
    tree = agent.searcher.tree
    for temperature in (0.0, 1.0, 5.0):
        for _ in range(20):
            action = int(choose_by_visits(tree, 0, temperature))
            child = next(c for c in range(1, 8) if tree.action[0, c] == action)
            assert not (tree.solved[0, child] and tree.solved_value[0, child] == -1)


def test_a_tree_built_too_small_counts_its_failed_expansions():
    config = ROLLOUT_SEARCH.with_(simulations=2000, reuse_tree=False)
    searcher = Searcher(CONNECT4, RolloutEvaluator(), config, 1, seed=0)
    assert searcher.failed_expansions == 0
    from zeroplay.search.tree import make_tree

    searcher.tree = make_tree(1, 50, searcher.tree.rng)  # far below capacity_for's 14,008
    searcher.set_root(0, CONNECT4.initial_state())
    out = searcher.search(np.array([0]))
    assert out.visits[0].sum() == 2000  # it still searches, on what it has
    assert searcher.tree.node_count[0] <= 50
    assert searcher.failed_expansions > 0  # and says so


def check_links(tree, b=0):
    """Parent links point at earlier nodes and agree with the child blocks."""
    count = tree.node_count[b]
    for node in range(1, count):
        parent = tree.parent[b, node]
        first = tree.first_child[b, parent]
        assert 0 <= parent < node and first <= node < first + tree.num_children[b, parent]
    expanded = tree.first_child[b, :count] >= 0
    ends = tree.first_child[b, :count][expanded] + tree.num_children[b, :count][expanded]
    assert (ends <= count).all()


def test_tree_reuse_never_overflows_over_a_whole_game():
    # 1,600 simulations a move with the kept subtree growing along a game: the tree is
    # trimmed at the start of a search whenever the next one might not fit.
    config = ROLLOUT_SEARCH.with_(simulations=1600)
    searcher = Searcher(CONNECT4, RolloutEvaluator(), config, 1, seed=2)
    state = CONNECT4.initial_state()
    searcher.set_root(0, state)
    capacity = searcher.tree.visits.shape[1]
    kept = []
    while not CONNECT4.is_terminal(state):
        kept.append(int(searcher.tree.node_count[0]))
        action = int(searcher.search(np.array([0])).action[0])
        assert searcher.failed_expansions == 0
        assert searcher.tree.node_count[0] <= capacity
        check_links(searcher.tree)
        state = CONNECT4.apply(state, action)
        if not CONNECT4.is_terminal(state):
            searcher.advance(0, action, state)
    assert max(kept) > capacity / 2  # the reused subtree was large enough to need trimming


def assert_proofs_have_children(tree, b=0):
    """A node marked solved is terminal or has the children that prove it."""
    count = tree.node_count[b]
    childless_proofs = tree.solved[b, :count] & (tree.first_child[b, :count] < 0)
    terminal = tree.state[b, :count, 3] != 0
    assert not (childless_proofs & ~terminal).any()


@pytest.mark.parametrize("moves", ["", "4453"])
def test_trimming_keeps_the_shallow_tree_and_its_statistics(moves):
    from zeroplay.search.tree import make_room

    config = ROLLOUT_SEARCH.with_(simulations=3000)
    searcher, out = searched(CONNECT4, moves, RolloutEvaluator(), config)
    tree = searcher.tree
    before = out.visits[0]
    root_children = tree.visits[0, 1:8].copy()
    used = int(tree.node_count[0])
    make_room(tree, 0, tree.visits.shape[1] - used // 3)  # leave room for a third only
    assert tree.node_count[0] <= used // 3
    check_links(tree)
    assert_proofs_have_children(tree)  # else a search rooted there could never expand it
    assert np.array_equal(searcher.read(np.array([0])).visits[0], before)  # children stay
    assert np.array_equal(tree.visits[0, 1:8], root_children)
    out = searcher.search(np.array([0]), simulations=500)
    assert out.visits[0].sum() == before.sum() + 500
    assert searcher.failed_expansions == 0


def test_tree_reuse_keeps_the_subtree():
    config = ROLLOUT_SEARCH.with_(simulations=1000)
    searcher = Searcher(CONNECT4, RolloutEvaluator(), config, 1, seed=0)
    root = CONNECT4.initial_state()
    searcher.set_root(0, root)
    searcher.search(np.array([0]))
    tree = searcher.tree
    child = next(c for c in range(1, 8) if tree.action[0, c] == 3)
    before_visits = tree.visits[0, child]
    start, count = tree.first_child[0, child], tree.num_children[0, child]
    grandchildren = {int(tree.action[0, g]): int(tree.visits[0, g])
                     for g in range(start, start + count)}
    searcher.advance(0, 3, CONNECT4.apply(root, 3))
    assert tree.visits[0, 0] == before_visits
    kept = searcher.read(np.array([0])).visits[0]
    assert {int(a): int(v) for a, v in enumerate(kept) if v} == {
        a: v for a, v in grandchildren.items() if v}
    assert np.array_equal(tree.state[0, 0], CONNECT4.apply(root, 3))
    check_links(tree)  # the compacted tree's links
    out = searcher.search(np.array([0]))
    assert out.visits[0].sum() == before_visits - 1 + 1000


def test_temperature_zero_breaks_ties_at_random():
    config = SearchConfig(simulations=7)
    searcher = Searcher(CONNECT4, UniformEvaluator(), config, 1, seed=0)
    searcher.set_root(0, CONNECT4.initial_state())
    out = searcher.search(np.array([0]))
    assert np.array_equal(out.visits[0], np.ones(7))
    # Each read chooses again (the choice draws on the tree's random stream).
    choices = {int(searcher.read(np.array([0]), 0.0).action[0]) for _ in range(200)}
    assert choices == set(range(7))


def test_dirichlet_noise_has_the_right_mean_and_sums_to_one():
    rng = rng_mod.make_seeds(0, 1)
    out = np.zeros(7)
    samples = []
    for _ in range(4000):
        rng_mod.dirichlet(rng, 0, 0.3, out)
        samples.append(out.copy())
    samples = np.array(samples)
    assert np.allclose(samples.sum(axis=1), 1.0)
    assert np.allclose(samples.mean(axis=0), 1 / 7, atol=0.015)
    # Var of a Dirichlet component: a(A - a) / (A^2 (A + 1)), a = 0.3, A = 2.1.
    expected_var = 0.3 * 1.8 / (2.1**2 * 3.1)
    assert np.allclose(samples.var(axis=0), expected_var, rtol=0.15)


def test_mcts_never_loses_to_perfect_tictactoe():
    result = play_match(TICTACTOE, make_agent("mcts:2000", TICTACTOE, seed=0),
                        make_agent("perfect", TICTACTOE, seed=1), 100)
    assert result.games == 100
    assert result.losses == 0


def test_mcts_beats_random_connect4():
    result = play_match(CONNECT4, make_agent("mcts:200", CONNECT4, seed=0),
                        make_agent("random", CONNECT4, seed=1), 100, opening_plies=2)
    assert result.wins >= 95


class BatchRecorder(PythonUniform):
    def __init__(self):
        super().__init__()
        self.sizes: list[int] = []

    def evaluate(self, game, planes, legal, states):
        self.sizes.append(len(planes))
        return super().evaluate(game, planes, legal, states)


def test_single_tree_gathers_a_minimum_batch_with_virtual_loss():
    evaluator = BatchRecorder()
    config = SearchConfig(simulations=400, min_batch_leaves=8)
    searcher, out = searched(CONNECT4, "", evaluator, config)
    assert out.visits[0].sum() == 400
    tree = searcher.tree
    expanded = int((tree.first_child[0, :tree.node_count[0]] >= 0).sum())
    # Every leaf handed out was expanded exactly once (no terminal is reached this early):
    # the root alone first, then batches of at most 8.
    assert sum(evaluator.sizes) == expanded == 401
    assert evaluator.sizes[0] == 1 and max(evaluator.sizes) == 8
    # Exact, not a band: with uniform priors and no root noise the walks are deterministic
    # (the same for every seed). 52 = the root, 49 full batches and two cut short (7 and 1
    # leaves) by a walk reaching a leaf already waiting in the batch.
    assert evaluator.batches == 52
    assert sorted(evaluator.sizes) == [1, 1, 7] + [8] * 49


def test_sims_option_leaves_an_explicit_mcts_count_alone():
    assert make_agent("mcts:50", CONNECT4, simulations=7).config.simulations == 50
    assert make_agent("mcts", CONNECT4, simulations=7).config.simulations == 7
    assert make_agent("mcts", CONNECT4).config.simulations == 1000


@pytest.mark.parametrize(("wins", "draws", "losses"),
                         [(10, 0, 0), (0, 0, 10), (0, 20, 0), (3, 1, 0), (1, 0, 0), (0, 1, 0),
                          (457, 15, 28), (5, 0, 5)])
def test_elo_interval_is_never_zero_width_and_holds_the_estimate(wins, draws, losses):
    from zeroplay.play.arena import match_result

    result = match_result(wins, draws, losses)
    low = -math.inf if result.elo_low is None else result.elo_low
    high = math.inf if result.elo_high is None else result.elo_high
    assert low < high  # never zero width
    if result.score == 1.0:  # no finite estimate and no upper bound; a finite lower one
        assert result.elo is None and result.elo_high is None and math.isfinite(low)
    elif result.score == 0.0:
        assert result.elo is None and result.elo_low is None and math.isfinite(high)
    else:
        assert math.isfinite(low) and math.isfinite(high)
        assert low <= result.elo <= high
    if draws == 20:  # all draws: centred on 0, and 20 games do not pin it down
        assert result.elo == 0 and low < -50 and high > 50


def test_elo_interval_narrows_with_more_games():
    from zeroplay.play.arena import match_result

    few, many = match_result(7, 0, 3), match_result(70, 0, 30)
    assert few.elo == pytest.approx(many.elo)
    assert many.elo_high - many.elo_low < (few.elo_high - few.elo_low) / 2


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("cached", [True, False])
def test_the_first_compile_is_announced_once_on_a_terminal(monkeypatch, cached):
    from zeroplay.search import searcher as searcher_module

    kernel_cache = loop.select_leaves._cache._cache_file
    monkeypatch.setattr(searcher_module, "_announced", False)
    if not cached:  # as on a fresh install: no index file for the kernel yet
        monkeypatch.setattr(kernel_cache, "_index_path", "/nonexistent/select_leaves.nbi")
    else:  # one search compiles (or loads) and caches the kernels this search calls
        searcher = Searcher(CONNECT4, UniformEvaluator(), SearchConfig(simulations=8), 1)
        searcher.set_root(0, CONNECT4.initial_state())
        searcher.search(np.arange(1))
        assert Path(kernel_cache._index_path).exists()
    stderr = Terminal()
    monkeypatch.setattr(sys, "stderr", stderr)
    for _ in range(2):
        Searcher(CONNECT4, UniformEvaluator(), SearchConfig(simulations=8), 1)
    said = stderr.getvalue()
    assert said.count("compiling the search engine") == (0 if cached else 1)


def test_one_batched_output_equals_the_per_slot_reads():
    config = SearchConfig(simulations=60)
    openings = ["", "4", "44", "4453", "1234567"]
    twins = [Searcher(CONNECT4, PythonUniform(), config, len(openings), seed=9) for _ in "ab"]
    for searcher in twins:
        for slot, moves in enumerate(openings):
            searcher.set_root(slot, CONNECT4.play_sequence(moves)[0])
        searcher.simulate(np.arange(len(openings)))
    batched, single = twins
    temperatures = np.array([1.0, 0.0, 1.0, 0.0, 1.0])
    out = batched.read(np.arange(len(openings)), temperatures)
    for slot in range(len(openings)):
        alone = single.read(np.array([slot]), temperatures[slot])
        for field, together in zip(SearchOutput._fields, out, strict=True):
            np.testing.assert_array_equal(together[slot], getattr(alone, field)[0],
                                          err_msg=f"{field}, slot {slot}")
    # Advancing every tree at once keeps the same subtrees as advancing them one by one.
    next_states, finished = batched.advance_many(np.arange(len(openings)), out.action)
    for slot in range(len(openings)):
        state = CONNECT4.play_sequence(openings[slot])[0]
        child = CONNECT4.apply(state, int(out.action[slot]))
        assert np.array_equal(next_states[slot], child)
        assert finished[slot] == CONNECT4.is_terminal(child)
        if not finished[slot]:
            single.advance(slot, int(out.action[slot]), child)
            assert np.array_equal(batched.read(np.array([slot])).visits[0],
                                  single.read(np.array([slot])).visits[0])


# ---- the one search output -------------------------------------------------------------------


def root_children(searcher: Searcher, slot: int = 0) -> range:
    tree = searcher.tree
    start = int(tree.first_child[slot, 0])
    return range(start, start + int(tree.num_children[slot, 0]))


@pytest.mark.parametrize("moves", ["", "4453"])
def test_puct_policy_target_is_the_normalised_root_visits(moves):
    searcher, out = searched(CONNECT4, moves, PythonUniform(), SearchConfig(simulations=90))
    tree, expected = searcher.tree, np.zeros(CONNECT4.num_actions)
    for child in root_children(searcher):  # read from the tree, not from the output
        expected[tree.action[0, child]] = tree.visits[0, child]
    assert expected.sum() == 90
    np.testing.assert_array_equal(out.visits[0], expected)
    np.testing.assert_allclose(out.policy[0], expected / expected.sum(), rtol=0, atol=1e-15)
    assert out.value[0] == pytest.approx(-tree.value_sum[0, 0] / tree.visits[0, 0])
    assert not out.proven[0] and not out.has_exact_policy[0]


@pytest.mark.parametrize("mode", ["puct", "gumbel"])
def test_temperature_zero_plays_a_most_visited_move(mode):
    # Openings with no proven move at the root: the move is chosen by visits alone (PUCT),
    # or is the halving's survivor, the candidate searched most (Gumbel, fresh tree).
    config = SearchConfig(simulations=64, search=mode, gumbel_scale=1.0,
                          max_considered_actions=4)
    for seed in range(6):
        for moves in ["", "44", "1234"]:
            searcher, out = searched(CONNECT4, moves, PythonUniform(), config, seed)
            assert not searcher.tree.solved[0, list(root_children(searcher))].any()
            visits = out.visits[0]
            assert visits[out.action[0]] == visits.max(), (mode, seed, moves, visits)


@pytest.mark.parametrize("mode", ["puct", "gumbel"])
def test_a_proven_won_root_gives_the_exact_policy_and_plays_a_win(mode):
    config = SearchConfig(simulations=200, search=mode, gumbel_scale=1.0)
    for moves, wins in WIN_NOW:
        searcher, out = searched(CONNECT4, moves, PythonUniform(), config)
        tree = searcher.tree
        assert out.proven[0] and out.proven_value[0] == 1 and out.value[0] == 1.0
        proven_wins = [c for c in root_children(searcher)  # read from the tree
                       if tree.solved[0, c] and tree.solved_value[0, c] == 1]
        assert wins <= {int(tree.action[0, c]) for c in proven_wins}  # the immediate ones
        expected = np.zeros(CONNECT4.num_actions)
        for child in proven_wins:
            expected[tree.action[0, child]] = tree.visits[0, child]
        if expected.sum() == 0:  # proven without visiting the wins: uniform over them
            expected[[tree.action[0, c] for c in proven_wins]] = 1.0
        assert out.has_exact_policy[0]
        np.testing.assert_array_equal(out.exact_policy[0], expected / expected.sum())
        assert out.action[0] in {int(tree.action[0, c]) for c in proven_wins}


def test_a_proven_lost_root_has_no_exact_policy():
    # X has 5, 1, 7 and O 2, 9: X threatens 4 (column 1-4-7) and 3 (diagonal 7-5-3); O to
    # move cannot block both.
    for mode in ("puct", "gumbel"):
        config = SearchConfig(simulations=200, search=mode)
        _, out = searched(TICTACTOE, "52197", PythonUniform(), config)
        assert out.proven[0] and out.proven_value[0] == -1 and out.value[0] == -1.0
        assert not out.has_exact_policy[0] and not out.exact_policy[0].any()
        assert out.policy[0].sum() == pytest.approx(1.0)  # the search's target is still there


def test_puct_and_gumbel_run_through_the_same_loop(monkeypatch):
    # The loop's entry points are the ones both rules call, with their rule id ...
    seen: dict[str, set[int]] = {}
    for name, rule_at in (("select_leaves", 1), ("read_roots", 0)):
        kernel = getattr(loop, name)

        def spy(*args, kernel=kernel, name=name, rule_at=rule_at):
            seen.setdefault(name, set()).add(int(args[rule_at]))
            return kernel(*args)

        monkeypatch.setattr(loop, name, spy)
    for mode in ("puct", "gumbel"):
        searched(CONNECT4, "4", PythonUniform(), SearchConfig(simulations=20, search=mode))
    from zeroplay.search.action_selection import GUMBEL, PUCT

    assert seen == {"select_leaves": {PUCT, GUMBEL}, "read_roots": {PUCT, GUMBEL}}
    monkeypatch.undo()
    # ... and one compiled specialisation of each serves both: a Gumbel search after a PUCT
    # one adds no signature (the rule is an integer argument, not a type).
    kernels = (loop.begin_search, loop.select_leaves, loop.expand_and_backup,
               loop.run_compiled, loop.read_roots)
    for evaluator in (PythonUniform(), UniformEvaluator()):
        searched(CONNECT4, "4", evaluator, SearchConfig(simulations=20))
    before = [set(kernel.signatures) for kernel in kernels]
    for evaluator in (PythonUniform(), UniformEvaluator()):
        searched(CONNECT4, "4", evaluator, SearchConfig(simulations=20, search="gumbel"))
    assert [set(kernel.signatures) for kernel in kernels] == before


@pytest.mark.parametrize("mode", ["puct", "gumbel"])
def test_self_play_makes_one_search_call_and_at_most_one_advance_a_move(monkeypatch, mode):
    from zeroplay.learn.config import SelfPlayConfig
    from zeroplay.learn.selfplay import play_games

    calls: dict[str, int] = {}
    public = [name for name in dir(Searcher)
              if not name.startswith("_") and callable(getattr(Searcher, name))]
    for name in public:
        method = getattr(Searcher, name)

        def counted(self, *args, method=method, name=name, **kwargs):
            calls[name] = calls.get(name, 0) + 1
            return method(self, *args, **kwargs)

        monkeypatch.setattr(Searcher, name, counted)
    games = 6
    cfg = SelfPlayConfig(games_per_iteration=games, parallel_games=3, simulations=16,
                         search=mode, full_search_fraction=0.5, cheap_simulations=4)
    _, stats = play_games(TICTACTOE, PythonUniform(), cfg, seed=1)
    rounds = calls.pop("search")
    assert calls.pop("advance_many") <= rounds <= stats.moves
    extra = {name: n for name, n in calls.items()
             if name not in ("simulate", "read", "entry_kernels")}
    assert extra == {"set_root": games}  # a root placed once a game, nothing else a move
    assert calls.pop("simulate", 0) == calls.pop("read", 0) == rounds  # what search does
    assert calls.pop("entry_kernels") == 1  # the constructor's
