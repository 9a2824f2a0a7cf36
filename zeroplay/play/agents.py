"""Agents: whatever picks moves. Every command spells them the same way (``--agent``).

Spellings: ``random``; ``mcts:N`` (rollout MCTS, N simulations a move); ``perfect`` (the
game's perfect player, ``Game.perfect_player``); ``NAME:N`` for a fixed opponent the game
declares (``Game.opponents``, e.g. Othello's ``classical:4``); a checkpoint path. ``make_agent``
parses them.

Agents are batch-first: ``act`` chooses moves for several concurrent games (arena, self-play)
so a searching agent can evaluate all their leaves together.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from zeroplay.games import Game
from zeroplay.games.base import PerfectPlayer
from zeroplay.util.choices import AGENT_HELP, SEARCH_MODES
from zeroplay.util.errors import UserError


class AgentSpecError(UserError):
    """An ``--agent`` spelling that names no agent (a user mistake, reported in one line)."""


@dataclass
class Analysis:
    """What an agent thinks of one position. Probabilities and counts are per action."""

    best: int
    policy: np.ndarray | None = None
    value: float | None = None
    visits: np.ndarray | None = None
    network_policy: np.ndarray | None = None  # the raw network's, before any search
    network_value: float | None = None
    proven: bool = False  # ``value`` is exact (the solver proved it), not an estimate
    exact: bool | None = None  # perfect agent: the solver finished (else it fell back)
    scores: np.ndarray | None = None  # perfect agent: each move's solver score
    simulations: int | None = None  # new simulations this search (visits also count reuse)
    # search agents: each move's value for the side to move (exact where proven; NaN where
    # not visited)
    move_values: np.ndarray | None = None


class Agent:
    """Base class. Subclasses override ``analyze`` and, when they keep state, the rest."""

    name = "agent"

    def __init__(self, game: Game):
        self.game = game

    def reset(self, num_games: int) -> None:
        """Start ``num_games`` fresh concurrent games (slots ``0 .. num_games - 1``)."""

    def act(self, slots: np.ndarray, states: np.ndarray) -> np.ndarray:
        """The move for each game ``slots[i]`` at ``states[i]``."""
        return np.array([self.analyze(s).best for s in states], dtype=np.int64)

    def observe(self, slots: np.ndarray, actions: np.ndarray) -> None:
        """Moves ``actions[i]`` were played in games ``slots[i]`` (by either side)."""

    def analyze(self, state: np.ndarray,
                progress: Callable[[float], None] | None = None) -> Analysis:
        """The agent's view of ``state``; searching agents report ``progress(fraction)``."""
        raise NotImplementedError


class RandomAgent(Agent):
    """Uniform over the legal moves."""

    name = "random"

    def __init__(self, game: Game, seed: int | None = None):
        super().__init__(game)
        self.rng = np.random.default_rng(seed)

    def analyze(self, state: np.ndarray,
                progress: Callable[[float], None] | None = None) -> Analysis:
        legal = self.game.legal_mask(state)
        actions = np.flatnonzero(legal)
        return Analysis(best=int(self.rng.choice(actions)))


class PerfectAgent(Agent):
    """Perfect play, random among the best moves, by the game's perfect player
    (``Game.perfect_player``) where it proves every move within ``seconds``, else the
    ``fallback`` agent's choice (the analysis says ``exact=False``)."""

    name = "perfect"

    def __init__(self, game: Game, seed: int | None = None, seconds: float = 1.0,
                 fallback: Agent | None = None, player: PerfectPlayer | None = None):
        super().__init__(game)
        self.rng = np.random.default_rng(seed)
        self.seconds = seconds
        self.fallback = fallback
        if player is None:
            if game.perfect_player is None:
                raise AgentSpecError(f"'perfect' has no solver for {game.name}")
            player = game.perfect_player()
        self.player = player

    def move_scores(self, state: np.ndarray) -> np.ndarray | None:
        """Each legal move's score for the side to move (the perfect player's: its sign is
        the outcome, larger is better), ``ILLEGAL_SCORE`` elsewhere; None when the solver
        did not finish within the time limit."""
        scores = self.player.move_scores(state, self.seconds)
        if scores is None:
            return None
        scores = np.array(scores, dtype=np.int64)
        scores[~self.game.legal_mask(state)] = ILLEGAL_SCORE
        return scores

    def act_proven(self, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The move in each of ``states``, and whether the solver proved it (False: the
        solver ran out of time and the fallback agent chose it)."""
        analyses = [self.analyze(state) for state in states]
        return (np.array([a.best for a in analyses], dtype=np.int64),
                np.array([a.exact is not False for a in analyses], dtype=np.bool_))

    def analyze(self, state: np.ndarray,
                progress: Callable[[float], None] | None = None) -> Analysis:
        scores = self.move_scores(state)
        if scores is None:
            if self.fallback is None:
                raise AgentSpecError("perfect: the solver ran out of time and has no fallback")
            analysis = self.fallback.analyze(state, progress)
            analysis.exact = False
            return analysis
        best = np.flatnonzero(scores == scores.max())
        policy = np.zeros(self.game.num_actions)
        policy[best] = 1.0 / len(best)
        return Analysis(best=int(self.rng.choice(best)), policy=policy,
                        value=float(np.sign(scores.max())), proven=True, exact=True,
                        scores=scores)


ILLEGAL_SCORE = -1000  # PerfectAgent.move_scores where a move is illegal


class OpponentAgent(Agent):
    """One of the fixed opponents a game ships (``Game.opponents``): a move function of the
    state and a seed, drawn afresh each move from the agent's own seed."""

    def __init__(self, game: Game, name: str, move: Callable[[np.ndarray, int], int],
                 seed: int | None = None):
        super().__init__(game)
        self.name = name
        self.move = move
        self.rng = np.random.default_rng(seed)

    def analyze(self, state: np.ndarray,
                progress: Callable[[float], None] | None = None) -> Analysis:
        return Analysis(best=int(self.move(state, int(self.rng.integers(2**62)))))


def opponent_agent(spec: str, game: Game, seed: int | None = None) -> OpponentAgent:
    """``NAME:N`` (or ``NAME``: N = 1) for an opponent ``game.opponents`` declares."""
    name, _, strength = spec.partition(":")
    if not strength.isdigit():
        raise AgentSpecError(f"bad agent {spec!r}: expected {name}:N with a whole number N")
    try:
        move = game.opponents[name](int(strength))
    except ValueError as error:
        raise AgentSpecError(f"bad agent {spec!r}: {error}") from None
    return OpponentAgent(game, spec, move, seed)


class SearchAgent(Agent):
    """PUCT or Gumbel search with any evaluator; one tree per concurrent game, reused
    between moves."""

    def __init__(self, game: Game, evaluator, config, seed: int | None = None, name: str = ""):
        super().__init__(game)
        self.evaluator = evaluator
        self.seed = 0 if seed is None else seed
        self.name = name or f"search:{config.simulations}"
        self.temperature = 0.0
        self.configure(config)

    def reset(self, num_games: int) -> None:
        from zeroplay.search.searcher import Searcher

        if self.searcher is None or self.searcher.num_trees != num_games:
            self.searcher = Searcher(
                self.game, self.evaluator, self.config, num_games, seed=self.seed
            )
        self._roots = [None] * num_games  # the state each tree's root holds, if any

    def configure(self, config) -> None:
        """Search with ``config`` from now on; the trees start afresh."""
        self.config = config
        self.searcher = None
        self.reset(1)

    def _place_roots(self, slots, states) -> None:
        for slot, state in zip(slots, states, strict=True):
            root = self._roots[slot]
            if root is None or not np.array_equal(root, state):
                self.searcher.set_root(int(slot), state)
                self._roots[slot] = state.copy()

    def act(self, slots: np.ndarray, states: np.ndarray) -> np.ndarray:
        self._place_roots(slots, states)
        return self.searcher.search(slots, temperatures=self.temperature).action

    def observe(self, slots: np.ndarray, actions: np.ndarray) -> None:
        for slot, action in zip(slots, actions, strict=True):
            root = self._roots[slot]
            if root is None:
                continue
            child = self.game.apply(root, int(action))
            if self.game.is_terminal(child):
                self._roots[slot] = None
                continue
            self.searcher.advance(int(slot), int(action), child)
            self._roots[slot] = child

    def analyze(self, state: np.ndarray,
                progress: Callable[[float], None] | None = None) -> Analysis:
        """Search ``state`` (game slot 0). ``progress(fraction)`` is called as the search
        goes, when given: the search then runs in chunks of simulations."""
        self._place_roots([0], [state])
        slot = np.array([0])
        total = self.config.simulations
        if progress is None or self.config.search == "gumbel":
            # Gumbel's halving plans the whole budget at once: no chunks.
            out = self.searcher.search(slot, temperatures=self.temperature)
            if progress is not None:
                progress(1.0)
        else:
            chunk = max(1, total // 20)
            for done in range(0, total, chunk):
                self.searcher.simulate(slot, simulations=min(chunk, total - done))
                progress(min(1.0, (done + chunk) / total))
            out = self.searcher.read(slot, self.temperature)
        # The policy is the search's output: visit shares (PUCT) or improved policy (Gumbel).
        best, policy, visits = int(out.action[0]), out.policy[0], out.visits[0].astype(np.int64)
        value, solved = float(out.value[0]), bool(out.proven[0])
        analysis = Analysis(best=best, policy=policy, value=value, visits=visits,
                            proven=solved, simulations=total, move_values=out.move_values[0])
        if hasattr(self.evaluator, "policy_value"):
            analysis.network_policy, analysis.network_value = self.evaluator.policy_value(
                self.game, state)
        return analysis


def rollout_mcts(game: Game, simulations: int, seed: int | None = None,
                 search: str | None = None) -> SearchAgent:
    from zeroplay.search.config import ROLLOUT_SEARCH
    from zeroplay.search.evaluators import RolloutEvaluator

    config = ROLLOUT_SEARCH.with_(simulations=simulations, search=search or "puct")
    name = f"mcts:{simulations}" + (f" ({search})" if search == "gumbel" else "")
    return SearchAgent(game, RolloutEvaluator(), config, seed, name=name)


class PolicyAgent(Agent):
    """The raw network: its most probable move, no search (``--sims 0``)."""

    def __init__(self, game: Game, evaluator, name: str):
        super().__init__(game)
        self.evaluator = evaluator
        self.name = name

    def analyze(self, state: np.ndarray,
                progress: Callable[[float], None] | None = None) -> Analysis:
        policy, value = self.evaluator.policy_value(self.game, state)
        return Analysis(best=int(np.argmax(policy)), policy=policy, value=value)


ROLLOUTS_PER_LEAF = 4
NETWORK_MIN_BATCH = 8


def network_agent(path: str, game: Game, seed: int | None = None,
                  simulations: int | None = None,
                  rollout_weight: float | None = None, search: str | None = None,
                  device: str | None = None) -> Agent:
    """A checkpoint as an agent: PUCT (or ``search="gumbel"``: Gumbel) search guided by the
    network (its leaf values mixed with random playouts by ``rollout_weight``), or the raw
    policy (``simulations == 0``); the network on torch ``device`` (default the CPU)."""
    from zeroplay.net.checkpoint import CheckpointError, is_shipped_name, load_checkpoint
    from zeroplay.net.network import NetworkEvaluator
    from zeroplay.search.config import SearchConfig
    from zeroplay.search.evaluators import MixedEvaluator

    try:
        net, _meta = load_checkpoint(path, game, device or "cpu")
    except CheckpointError as error:
        raise AgentSpecError(str(error)) from None
    evaluator = NetworkEvaluator(net)
    name = Path(path).name
    if is_shipped_name(name) and not Path(path).is_file():
        name = name.removesuffix(".pt") + ".pt"  # a game's name: its shipped network
    if simulations == 0:
        return PolicyAgent(game, evaluator, f"{name} (raw policy)")
    sims = simulations or game.agent_defaults.simulations
    weight = game.agent_defaults.rollout_weight if rollout_weight is None else rollout_weight
    if weight > 0:
        evaluator = MixedEvaluator(evaluator, weight, ROLLOUTS_PER_LEAF, seed or 0)
        name += f" ({sims} sims, rollout weight {weight:g})"
    else:
        name += f" ({sims} sims)"
    search = search or "puct"
    if search != "puct":
        name = name[:-1] + f", {search})"
    # At least 8 leaves per network call (virtual loss within a tree when few games are
    # searched) keep a single game from paying one forward pass per simulation.
    config = SearchConfig(simulations=sims, min_batch_leaves=NETWORK_MIN_BATCH, search=search)
    return SearchAgent(game, evaluator, config, seed, name=name)


def default_agent_spec(game: Game) -> str:
    """The shipped checkpoint for ``game``; ``AgentSpecError`` when this install lacks it
    (never a silent stand-in)."""
    from zeroplay.checkpoints import shipped_checkpoint

    path = shipped_checkpoint(game.name)
    if path is None:
        raise AgentSpecError(
            f"no shipped {game.name} network in this install (checkpoints/{game.name}.pt); "
            f"name an agent with --agent, e.g. mcts:1000")
    return str(path)


def make_agent(
    spec: str | None, game: Game, seed: int | None = None, simulations: int | None = None,
    rollout_weight: float | None = None, time_limit: float | None = None,
    search: str | None = None, device: str | None = None,
) -> Agent:
    """Build the agent an ``--agent`` spelling names; ``AgentSpecError`` when none.

    ``simulations`` (``--sims``) is the simulation count of checkpoint agents (0: the raw
    network) and of a bare ``mcts``; ``mcts:N`` keeps its N. ``rollout_weight``
    (``--rollout-weight``) is checkpoint agents' share of playouts in leaf values (None: the
    game's default). ``time_limit`` (``--time``) is the seconds a move that ``perfect``
    gives its solver before the shipped network's search plays instead (default 1).
    ``search`` (``--search``) is the tree search of checkpoint and ``mcts`` agents:
    ``"puct"`` (None: the default) or ``"gumbel"``. ``device`` (``--device``) is the torch
    device of checkpoint agents' networks (None: the CPU).
    ``None`` is the default agent for the game (the shipped checkpoint).
    """
    spec = (spec or default_agent_spec(game)).strip()
    if time_limit is not None and not time_limit > 0:
        raise AgentSpecError(f"--time {time_limit:g}: expected a number of seconds > 0")
    if rollout_weight is not None and not 0.0 <= rollout_weight <= 1.0:
        raise AgentSpecError(
            f"--rollout-weight {rollout_weight:g}: expected a number from 0 to 1")
    if search is not None and search not in SEARCH_MODES:
        raise AgentSpecError(f"--search {search}: expected one of {', '.join(SEARCH_MODES)}")
    from zeroplay.net.checkpoint import is_shipped_name

    if spec.endswith(".pt") or "/" in spec or Path(spec).is_file() or is_shipped_name(spec):
        return network_agent(spec, game, seed, simulations, rollout_weight, search, device)
    if spec == "random":
        return RandomAgent(game, seed)
    if spec == "perfect":
        if game.perfect_player is None:
            raise AgentSpecError(f"'perfect' has no solver for {game.name}")
        player = game.perfect_player()
        fallback = None
        if not player.exhaustive:  # the solver may not finish in time: the network plays
            fallback = make_agent(None, game, seed, simulations, rollout_weight,
                                  search=search, device=device)
        return PerfectAgent(game, seed, seconds=time_limit or 1.0, fallback=fallback,
                            player=player)
    if spec.startswith("mcts"):
        count = spec[4:].lstrip(":")
        if not count and simulations == 0:
            raise AgentSpecError("--sims 0 (the raw network) needs a checkpoint agent, not "
                                 "a bare mcts")
        if count and (not count.isdigit() or int(count) < 1):
            raise AgentSpecError(f"bad agent {spec!r}: expected mcts:N with N >= 1")
        # An explicit mcts:N keeps its N (so `arena PATH mcts:1000 --sims 800` changes only
        # the checkpoint); a bare "mcts" takes --sims, or 1000.
        return rollout_mcts(game, int(count) if count else (simulations or 1000), seed,
                            search)
    name = spec.partition(":")[0]
    if name in game.opponents:
        return opponent_agent(spec if ":" in spec else f"{spec}:1", game, seed)
    from zeroplay.net.checkpoint import shipped_names

    own = "".join(f", {other}:N" for other in game.opponents)
    ships = f" ({game.name} ships{own[1:]})" if own else f" ({game.name} ships no NAME:N opponent)"
    raise AgentSpecError(f"unknown agent {spec!r} (expected {AGENT_HELP}, or a shipped "
                         f"network: {', '.join(shipped_names())}){ships}")
