"""Proofs (MCTS-solver) through tree compaction: a node is marked solved only while the
children that prove it are in the tree, so trimming a tree (``make_room``) or moving its root
(``advance``) never leaves a proven node whose proof is gone, and the moves and targets read
from a proven root stay right."""

from __future__ import annotations

import numpy as np
import pytest

from zeroplay.games import CONNECT4, TICTACTOE, Game
from zeroplay.games.base import LAST_MOVER_WON, ONGOING, STATUS
from zeroplay.games.connect4_solver import Connect4Solver
from zeroplay.play.agents import SearchAgent
from zeroplay.play.perfect import Solver
from zeroplay.search.action_selection import improved_policy
from zeroplay.search.config import SearchConfig
from zeroplay.search.evaluators import RolloutEvaluator, UniformEvaluator
from zeroplay.search.searcher import Searcher
from zeroplay.search.tree import compact, make_room, make_tree


def proof_errors(tree, b: int = 0, exact_value=None) -> list[str]:
    """Every way tree ``b`` breaks the invariant, described (empty when it holds).

    Written independently of the search: a terminal node is solved with its result; any
    other node marked solved has children, and they prove the value it records (some child
    a proven win for the side to move, or every child proven, the best of them taken).
    ``exact_value(state)``, where given, is the game-theoretic value for the side to move,
    which every solved node's value (the view of the player who moved into it) must negate.
    """
    errors = []
    for node in range(int(tree.node_count[b])):
        status = tree.state[b, node, STATUS]
        solved, value = bool(tree.solved[b, node]), int(tree.solved_value[b, node])
        if status != ONGOING:
            if not solved or value != (1 if status == LAST_MOVER_WON else 0):
                errors.append(f"terminal node {node}: solved={solved} value={value}")
            continue
        if solved:
            start, count = int(tree.first_child[b, node]), int(tree.num_children[b, node])
            if start < 0:
                errors.append(f"node {node} is solved ({value}) with no children")
                continue
            children = range(start, start + count)
            proven = [int(tree.solved_value[b, c]) for c in children if tree.solved[b, c]]
            if 1 in proven:
                derived = -1
            elif len(proven) == count:
                derived = -max(proven)
            else:
                errors.append(f"node {node} is solved ({value}); its children prove nothing")
                continue
            if derived != value:
                errors.append(f"node {node} is solved as {value}; its children prove {derived}")
        if solved and exact_value is not None and value != -exact_value(tree.state[b, node]):
            errors.append(f"node {node} is solved as {value}, the game says "
                          f"{-exact_value(tree.state[b, node])}")
    return errors


def root_moves_keeping(searcher: Searcher, result: int, exact_value) -> set[int]:
    """Root moves whose exact value, for the side to move there, is ``result``."""
    tree = searcher.tree
    state = tree.state[0, 0]
    game = searcher.game
    return {int(a) for a in np.flatnonzero(game.legal_mask(state))
            if -exact_value(game.apply(state, int(a))) == result}


def assert_root_outputs_hold(searcher: Searcher, exact_value) -> None:
    """What self-play and play read from the root: finite policy targets; where the root is
    proven, a proven policy on moves that keep its result, and a proven win played."""
    tree = searcher.tree
    if tree.first_child[0, 0] < 0:
        assert not tree.solved[0, 0], "a proven root with no moves to play"
        return
    out = searcher.read(np.array([0]))
    improved = np.zeros(searcher.game.num_actions)  # Gumbel's target, defined on any tree
    improved_policy(tree, 0, searcher.params, improved)
    assert np.isfinite(improved).all() and improved.sum() == pytest.approx(1.0)
    assert np.isfinite(out.policy).all()
    if searcher.config.search == "gumbel":
        assert np.array_equal(out.policy[0], improved)
    elif out.visits[0].sum() > 0:
        assert out.policy[0].sum() == pytest.approx(1.0)
    if not out.proven[0]:
        assert not out.has_exact_policy[0]
        return
    result = int(out.proven_value[0])
    assert result == exact_value(tree.state[0, 0])
    if result < 0:
        assert not out.has_exact_policy[0]
        return
    exact = out.exact_policy[0]
    assert out.has_exact_policy[0] and np.isfinite(exact).all(), f"proven policy {exact}"
    assert exact.sum() == pytest.approx(1.0)
    assert set(np.flatnonzero(exact)) <= root_moves_keeping(searcher, result, exact_value)
    if result == 1:
        assert out.action[0] in root_moves_keeping(searcher, 1, exact_value)


# ---- a proven win through a trim, as an agent that keeps its tree meets it -----------------

# X (to move) wins by a fork at cell 3 (action 2), and only there; the first legal move
# (action 1) does not win: a search that loses track of the proof can drift onto it.
FORK_MOVES = "61"
FORK_WIN = 2
TRIM_SIMULATIONS = 60


@pytest.mark.parametrize("config", [
    SearchConfig(simulations=TRIM_SIMULATIONS),
    SearchConfig(simulations=TRIM_SIMULATIONS, search="gumbel", gumbel_scale=1.0),
], ids=["puct", "gumbel"])
def test_a_proven_win_is_still_played_after_its_proof_is_trimmed(config):
    solver = Solver(TICTACTOE)
    state, _ = TICTACTOE.play_sequence(FORK_MOVES)
    assert {a for a, v in solver.action_values(state).items() if v == 1} == {FORK_WIN}
    agent = SearchAgent(TICTACTOE, UniformEvaluator(), config, seed=0)
    searcher = agent.searcher
    # Room for one search beside the kept root block and little more, so the next search
    # trims the tree below the root's children, where the win's proof lies.
    needed = (TRIM_SIMULATIONS + 1) * TICTACTOE.num_actions  # as begin_search asks
    searcher.tree = make_tree(1, needed + 12, searcher.tree.rng)
    slot = np.array([0])
    assert agent.act(slot, state[None])[0] == FORK_WIN
    out = searcher.read(slot)
    assert out.proven[0] and out.proven_value[0] == 1  # proven through the fork's replies
    used = int(searcher.tree.node_count[0])
    make_room(searcher.tree, 0, needed)  # what the next search starts with
    assert int(searcher.tree.node_count[0]) < used
    assert proof_errors(searcher.tree, exact_value=solver.value) == []
    assert_root_outputs_hold(searcher, solver.value)
    assert agent.act(slot, state[None])[0] == FORK_WIN  # the same position, searched again
    assert searcher.failed_expansions == 0
    assert proof_errors(searcher.tree, exact_value=solver.value) == []
    assert_root_outputs_hold(searcher, solver.value)


# ---- random searches in tiny trees ---------------------------------------------------------


class Connect4Exact:
    """Connect Four's game-theoretic value (sign of the solver's score), side to move."""

    def __init__(self):
        self.solver = Connect4Solver()
        self.values: dict[tuple[int, ...], int] = {}

    def __call__(self, state: np.ndarray) -> int:
        if state[STATUS] != ONGOING:
            return int(CONNECT4.terminal_value(state))
        key = tuple(int(x) for x in state)
        if key not in self.values:
            self.values[key] = int(np.sign(self.solver.score(state, weak=True)))
        return self.values[key]


# Late Connect Four positions (Pons' Test_L3_R1 set): proofs form within a few simulations.
CONNECT4_OPENINGS = ["11617255152412223243461443755", "12156756715535615116237724723",
                     "736735536662233125221645231174161747474"]


def play_with_tiny_trees(game: Game, opening: str, mode: str, seed: int, exact_value) -> int:
    """One game of small random searches in a tree far smaller than ``capacity_for`` says,
    reused from move to move, checking the invariant after every compaction and search.
    Returns how many proven non-terminal nodes the checks saw."""
    rng = np.random.default_rng(seed)
    simulations = int(rng.integers(2, 48))
    config = SearchConfig(simulations=simulations, search=mode, gumbel_scale=1.0,
                          max_considered_actions=int(rng.integers(1, game.num_actions + 1)))
    evaluator = UniformEvaluator() if rng.random() < 0.5 else RolloutEvaluator(seed)
    searcher = Searcher(game, evaluator, config, 1, seed=seed)
    capacity = int(rng.integers(game.num_actions + 1, 12 * game.num_actions))
    tree = searcher.tree = make_tree(1, capacity, searcher.tree.rng)
    state, _ = game.play_sequence(opening)
    searcher.set_root(0, state)
    proofs = 0

    def check(when: str) -> None:
        nonlocal proofs
        errors = proof_errors(tree, exact_value=exact_value)
        assert errors == [], f"seed {seed}, {when}: {errors[:3]}"
        used = int(tree.node_count[0])
        proofs += int((tree.solved[0, :used] & (tree.state[0, :used, STATUS] == ONGOING)).sum())

    while not game.is_terminal(state):
        if tree.node_count[0] > 1:
            compact(tree, 0, 0, int(rng.integers(1, tree.node_count[0] + 1)))
            check("after a random trim")
            assert_root_outputs_hold(searcher, exact_value)
        sims = int(rng.integers(1, simulations + 1))
        make_room(tree, 0, (sims + 1) * game.num_actions)  # begin_search's own trim
        check("after make_room")
        assert_root_outputs_hold(searcher, exact_value)
        out = searcher.search(np.array([0]), simulations=sims)
        check("after the search")
        assert_root_outputs_hold(searcher, exact_value)
        legal = np.flatnonzero(game.legal_mask(state))
        action = int(out.action[0]) if rng.random() < 0.7 else int(rng.choice(legal))
        assert action in legal
        state = game.apply(state, action)
        if not game.is_terminal(state):
            searcher.advance(0, action, state)
            check("after advance")
    return proofs


@pytest.mark.parametrize("mode", ["puct", "gumbel"])
def test_tiny_reused_trees_keep_only_proofs_that_hold_tictactoe(mode):
    solver = Solver(TICTACTOE)
    proofs = sum(play_with_tiny_trees(TICTACTOE, "", mode, seed, solver.value)
                 for seed in range(60))
    assert proofs > 1000  # the checks saw many proofs (terminal nodes not counted)


@pytest.mark.parametrize("mode", ["puct", "gumbel"])
def test_tiny_reused_trees_keep_only_proofs_that_hold_connect4(mode):
    exact = Connect4Exact()
    proofs = sum(play_with_tiny_trees(CONNECT4, opening, mode, seed, exact)
                 for seed in range(8) for opening in CONNECT4_OPENINGS)
    assert proofs > 100
