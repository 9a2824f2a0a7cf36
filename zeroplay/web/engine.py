"""What the browser asks of zeroplay, in plain Python (no web framework here): a game's
board described from its ``Game``, positions, analyses (the record ``zeroplay analyze``
prints, with snapshots while the search runs), solver scores and mistakes, and run folders.

Everything the client names is checked here: games and agents by name, checkpoints only as
one of the listed run folders' files (never a path), move sequences by the rules. A bad one
raises ``RequestError``, which the app answers with a 4xx and one line.
"""

from __future__ import annotations

import json
import math
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from zeroplay.games import Game, IllegalMoveError, get_game
from zeroplay.games.registry import GAME_MODULES
from zeroplay.play.agents import Agent, AgentSpecError, Analysis, PerfectAgent, make_agent
from zeroplay.play.analysis import analyze_line
from zeroplay.search import loop
from zeroplay.util.errors import UserError


class RequestError(UserError):
    """A client's request that cannot be answered (a 4xx with this one-line message)."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Limits:
    """What one request may ask for, whoever sends it."""

    max_simulations: int = 20_000  # a search's simulations (the time limit's budget too)
    max_seconds: float = 30.0  # a search's wall time
    solver_seconds: float = 1.0  # the solver's time for one position's scores
    review_seconds: float = 8.0  # the solver's time for a whole game's review


# Client-side agent names; a run's checkpoint is "run:NAME/FILE.pt" (``Runs.agents``).
BUILTIN_AGENTS = {
    "network": "the shipped network (search)",
    "mcts": "rollout MCTS",
    "perfect": "perfect play (solver)",
    "random": "random moves",
}
RUN_AGENT_PREFIX = "run:"


def game_named(name: str | None) -> Game:
    if not name:
        raise RequestError("no game given (known: " + ", ".join(GAME_MODULES) + ")")
    if name not in GAME_MODULES:
        raise RequestError(f"unknown game {name[:40]!r} (known: {', '.join(GAME_MODULES)})",
                           404)
    return get_game(name)


def describe_game(game: Game) -> dict:
    """The board a page draws, from what the game says about itself: its shape, its moves'
    notation, and whether a move picks a column (the stone drops to the lowest free cell:
    as many moves as columns, each landing in its own column) or a cell."""
    rows, cols = game.board_shape
    start = game.initial_state()
    landing = [game.landing_cell(start, action) for action in range(game.num_actions)
               if action != game.pass_action]
    drops = (len(landing) == cols and None not in landing
             and sorted(cell % cols for cell in landing) == list(range(cols)))
    return {
        "name": game.name,
        "title": game.title,
        "rows": rows,
        "cols": cols,
        "num_actions": game.num_actions,
        "moves": game.move_names(),
        "pass": None if game.pass_action is None else game.format_move(game.pass_action),
        "separator": game.move_separator(),
        "move_help": game.move_help,
        "example_moves": game.example_moves,
        "input": "column" if drops else "cell",
        "max_moves": game.max_game_length,
        "solver": solvers.has_solver(game),
        "players": list(game.appearance.player_names),
        "stone_colours": list(game.appearance.stone_colours),
        "square_colour": game.appearance.square_colour,
    }


def play_moves(game: Game, moves: str) -> tuple[np.ndarray, list[int]]:
    """The state after ``moves`` (the game's notation, e.g. ``4453``); ``RequestError``
    naming the first bad move."""
    moves = (moves or "").strip()
    try:
        count = len(game.split_moves(moves))
        if count > game.max_game_length:
            raise RequestError(f"{count} moves: a {game.name} game has at most "
                               f"{game.max_game_length}")
        return game.play_sequence(moves)
    except IllegalMoveError as error:
        raise RequestError(str(error)) from None


def position(game: Game, moves: str) -> dict:
    """A position as the page shows it: who holds each cell (0 empty, 1, 2), whose move it
    is, the legal moves with the cell each fills, and the result once the game is over."""
    state, actions = play_moves(game, moves)
    board = [int(owner) for owner in game.cell_owners(state)]
    last = None  # the last move's cell; None before any move, or after a pass
    if actions:
        before = game.play_sequence(game.format_sequence(actions[:-1]))[0]
        last = game.landing_cell(before, actions[-1])
    terminal = game.is_terminal(state)
    winner = game.winner(state)
    return {
        "game": game.name,
        "moves": game.format_sequence(actions),
        "move_list": [game.format_move(a) for a in actions],
        "board": board,
        "to_move": game.to_move(state),
        "legal": [] if terminal else [
            {"move": game.format_move(a), "cell": game.landing_cell(state, a)}
            for a in game.legal_actions(state)],
        "last": last,
        "terminal": terminal,
        "winner": winner,
        "line": game.winning_line(state) if terminal and game.has_winning_line else [],
        "result": None if winner is None else (
            "draw" if winner == 0 else f"player {winner} wins"),
    }


# ---- agents ---------------------------------------------------------------------------------
def agent_spec(game: Game, name: str | None, runs: Runs,
               default: str | None = None) -> str | None:
    """The ``make_agent`` spelling of a client's agent name (None: the shipped network);
    ``default`` is the operator's ``--agent``, which the client names as "default"."""
    name = (name or "network").strip()
    if name == "default" and default:
        return default
    if name == "network":
        return None
    if name in ("mcts", "random", "perfect"):
        return name
    if name.startswith(RUN_AGENT_PREFIX):
        run_game, path = runs.checkpoint(name[len(RUN_AGENT_PREFIX):])
        if run_game != game.name:
            raise RequestError(f"{name[:80]} is a {run_game} network, not {game.name}")
        return str(path)
    raise RequestError(f"unknown agent {name[:40]!r} (expected one of "
                       f"{', '.join(BUILTIN_AGENTS)}, or a run's checkpoint as listed)", 404)


def budget(limits: Limits, simulations: object, seconds: object) -> tuple[int | None,
                                                                         float | None]:
    """A request's simulations and seconds, checked against the limits. Seconds alone
    search up to the simulation limit and stop at the time."""
    sims = parse_number(simulations, "simulations", int)
    secs = parse_number(seconds, "seconds", float)
    if sims is not None and not 1 <= sims <= limits.max_simulations:
        raise RequestError(f"simulations {sims}: expected 1 to {limits.max_simulations}")
    if secs is not None and not 0 < secs <= limits.max_seconds:
        raise RequestError(f"seconds {secs:g}: expected more than 0, at most "
                           f"{limits.max_seconds:g}")
    if secs is not None and sims is None:
        sims = limits.max_simulations
    return sims, secs


def parse_number(value: object, what: str, kind: type) -> int | float | None:
    if value is None or value == "":
        return None
    try:
        number = kind(value)
    except (TypeError, ValueError):
        raise RequestError(f"{what} {str(value)[:20]!r}: expected a number") from None
    if isinstance(number, float) and not math.isfinite(number):
        raise RequestError(f"{what} {value!r}: expected a finite number")
    return number


def build_agent(game: Game, spec: str | None, simulations: int | None,
                seconds: float | None) -> Agent:
    """A fresh agent per analysis, built as ``zeroplay analyze --agent SPEC --sims N`` builds
    it: a new tree and random stream, so the numbers are the command's."""
    try:
        return make_agent(spec, game, simulations=simulations,
                          time_limit=seconds if spec == "perfect" else None)
    except AgentSpecError as error:
        raise RequestError(str(error)) from None


# ---- analysis -------------------------------------------------------------------------------
class ClientGoneError(Exception):
    """The client went away: the search stops at its next chunk."""


class _TimeUpError(Exception):
    pass


def principal_variation(game: Game, searcher, length: int = 12) -> list[str]:
    """The most visited line from the root of the searcher's tree in slot 0."""
    tree = searcher.tree
    node, line = 0, []
    while len(line) < length:
        start, count = int(tree.first_child[0, node]), int(tree.num_children[0, node])
        if start < 0 or count == 0:
            break
        children = range(start, start + count)
        best = max(children, key=lambda child: tree.visits[0, child])
        if tree.visits[0, best] == 0:
            break
        line.append(game.format_move(int(tree.action[0, best])))
        node = best
    return line


def root_move_values(game: Game, searcher) -> dict[str, float]:
    """Each searched root move's value for the side to move at the root, in slot 0's tree as
    it stands (the snapshot thread reads it while the search runs)."""
    values = np.empty(game.num_actions)
    loop.root_move_values(searcher.tree, 0, values)
    return move_values_record(game, values)


def move_values_record(game: Game, values: np.ndarray) -> dict[str, float]:
    """Per move, a searched move's value (``SearchOutput.move_values``: its proven result or
    the mean of its subtree; NaN where not visited, left out)."""
    return {game.format_move(action): round(float(value), 4)
            for action, value in enumerate(values) if not np.isnan(value)}


def root_priors(game: Game, searcher) -> dict[str, float]:
    tree = searcher.tree
    start, count = int(tree.first_child[0, 0]), int(tree.num_children[0, 0])
    if start < 0:
        return {}
    return {game.format_move(int(tree.action[0, child])): round(float(tree.prior[0, child]), 4)
            for child in range(start, start + count)}


class _StoppingEvaluator:
    """A Python evaluator that raises ``ClientGoneError`` at its next batch once ``stop``
    is set, and otherwise answers exactly as the one it wraps: so a network's search stops
    within one batch of its client leaving, whatever its size."""

    compiled_kind = None

    def __init__(self, inner, stop: threading.Event):
        self.inner, self.stop = inner, stop
        self.needs_planes = inner.needs_planes

    def evaluate(self, game, planes, legal, states):
        if self.stop.is_set():
            raise ClientGoneError
        return self.inner.evaluate(game, planes, legal, states)

    def __getattr__(self, name: str):
        return getattr(self.inner, name)


SNAPSHOT_SECONDS = 0.15  # how often a search of fixed size is looked at while it runs


class _StreamingAgent(Agent):
    """Wraps an agent for ``analyze_line``, reporting snapshots of its search as it goes.

    A search of fixed size runs exactly as ``zeroplay analyze`` runs it (in one piece: a
    search cut into chunks batches its leaves differently and ends elsewhere), while a
    second thread reads the tree every ``SNAPSHOT_SECONDS``. A timed search runs in chunks
    (``Agent.analyze``'s progress) and at the time limit answers from the search so far.
    Either stops when the client leaves: a network's search at its next batch of leaves,
    a rollout search (compiled, no Python between leaves) at its next chunk, or, of fixed
    size, at its end (bounded by the simulation limit)."""

    def __init__(self, inner: Agent, emit: Callable[[dict], None] | None,
                 stop: threading.Event, deadline: float | None):
        super().__init__(inner.game)
        self.inner, self.emit, self.stop, self.deadline = inner, emit, stop, deadline
        self.searcher = None
        self.analysis: Analysis | None = None
        self.timed_out = False

    def analyze(self, state: np.ndarray, progress=None) -> Analysis:
        self.analysis = self._analyze(state)
        return self.analysis

    def _analyze(self, state: np.ndarray) -> Analysis:
        self.searcher = getattr(self.inner, "searcher", None)
        if self.searcher is None:  # no search to follow (raw network, random, perfect)
            return self.inner.analyze(state)
        if self.searcher.evaluator.compiled_kind is None:  # rollouts run compiled: chunks
            self.searcher.evaluator = _StoppingEvaluator(self.searcher.evaluator, self.stop)
        if self.deadline is None:
            done = threading.Event()
            watcher = threading.Thread(target=self._watch, args=(done,), daemon=True)
            watcher.start()
            try:
                return self.inner.analyze(state)
            finally:
                done.set()
                watcher.join()
        try:
            return self.inner.analyze(state, progress=self._progress)
        except _TimeUpError:
            self.timed_out = True
            return self._so_far(state)

    def _watch(self, done: threading.Event) -> None:
        total = self.inner.config.simulations
        while not done.wait(SNAPSHOT_SECONDS):
            if self.emit is not None and not self.stop.is_set():
                snapshot = self.snapshot()
                snapshot["fraction"] = round(min(1.0, snapshot["simulations"] / total), 3)
                self.emit(snapshot)

    def _progress(self, fraction: float) -> None:
        if self.stop.is_set():
            raise ClientGoneError
        if self.emit is not None:
            self.emit({**self.snapshot(), "fraction": round(float(fraction), 3)})
        if time.monotonic() > self.deadline and fraction < 1:
            raise _TimeUpError

    def snapshot(self) -> dict:
        """The root's visits, value and most visited line so far, read from the tree."""
        game, tree = self.game, self.searcher.tree
        visits = {}
        start, count = int(tree.first_child[0, 0]), int(tree.num_children[0, 0])
        if start >= 0:
            visits = {game.format_move(int(tree.action[0, child])): int(tree.visits[0, child])
                      for child in range(start, start + count) if tree.visits[0, child] > 0}
        root_visits = int(tree.visits[0, 0])
        value = -float(tree.value_sum[0, 0]) / root_visits if root_visits else 0.0
        return {"simulations": sum(visits.values()), "visits": visits,
                "value": round(value, 4), "values": root_move_values(game, self.searcher),
                "pv": principal_variation(game, self.searcher)}

    def _so_far(self, state: np.ndarray) -> Analysis:
        out = self.searcher.read(np.array([0]))
        visits = out.visits[0].astype(np.int64)
        analysis = Analysis(best=int(np.argmax(visits)), policy=visits / max(1, visits.sum()),
                            value=float(out.value[0]), visits=visits,
                            proven=bool(out.proven[0]), simulations=int(visits.sum()),
                            move_values=out.move_values[0])
        evaluator = getattr(self.inner, "evaluator", None)
        if hasattr(evaluator, "policy_value"):
            analysis.network_policy, analysis.network_value = evaluator.policy_value(
                self.game, state)
        return analysis


def analyse(game: Game, spec: str | None, moves: str, simulations: int | None,
            seconds: float | None, stop: threading.Event | None = None,
            emit: Callable[[dict], None] | None = None) -> dict:
    """``zeroplay analyze``'s record for ``moves`` (``analyze_line``), with the search's
    principal variation and root priors, ``timed_out`` when the time limit cut it short;
    ``emit`` gets a snapshot after each chunk of the search."""
    play_moves(game, moves)  # a bad sequence is the client's error, not a record
    stop = stop or threading.Event()
    if stop.is_set():
        raise ClientGoneError
    agent = build_agent(game, spec, simulations, seconds)
    deadline = None if seconds is None else time.monotonic() + seconds
    streaming = _StreamingAgent(agent, emit, stop, deadline if spec != "perfect" else None)
    record = analyze_line(game, streaming, moves)
    record["agent"] = agent.name
    if streaming.searcher is not None and not record["terminal"]:
        record["pv"] = principal_variation(game, streaming.searcher)
        record["prior"] = root_priors(game, streaming.searcher)
        record["values"] = move_values_record(game, streaming.analysis.move_values)
        record["simulations"] = int(sum(record.get("visits", {}).values()))
    record["timed_out"] = streaming.timed_out
    return record


# ---- the solver -----------------------------------------------------------------------------
class Solvers:
    """Each game's perfect agent (where the project has a solver) for exact move scores,
    one solve at a time per game, and the scores of positions already solved."""

    CACHE_SIZE = 20_000

    def __init__(self) -> None:
        self._agents: dict[str, PerfectAgent | None] = {}
        self._locks: dict[str, threading.Lock] = {}
        self._cache: OrderedDict[tuple[str, str], list[int] | None] = OrderedDict()
        self._guard = threading.Lock()

    def _agent(self, game: Game) -> PerfectAgent | None:
        with self._guard:
            if game.name not in self._agents:
                # No fallback: scores come from the solver or not at all.
                self._agents[game.name] = (PerfectAgent(game) if game.perfect_player
                                           else None)
                self._locks[game.name] = threading.Lock()
            return self._agents[game.name]

    def has_solver(self, game: Game) -> bool:
        return self._agent(game) is not None

    def scores(self, game: Game, moves: str, seconds: float) -> list[int] | None:
        """Each action's solver score at the position after ``moves`` (larger is better for
        the side to move; ``ILLEGAL_SCORE`` where illegal); None where the game has no
        solver or it did not finish in ``seconds``."""
        key = (game.name, moves)
        with self._guard:
            if key in self._cache:
                self._cache.move_to_end(key)
                return self._cache[key]
        agent = self._agent(game)
        if agent is None:
            return None
        state, _ = play_moves(game, moves)
        if game.is_terminal(state):
            return None
        with self._locks[game.name]:
            agent.seconds = seconds
            scores = agent.move_scores(state)
        result = None if scores is None else [int(s) for s in scores]
        if result is not None:  # an unfinished solve may finish with more time
            with self._guard:
                self._cache[key] = result
                while len(self._cache) > self.CACHE_SIZE:
                    self._cache.popitem(last=False)
        return result


solvers = Solvers()


def outcome(score: int) -> int:
    """1 win, 0 draw, -1 loss: what a solver score keeps (the eval's criterion)."""
    return (score > 0) - (score < 0)


def solve(game: Game, moves: str, limits: Limits) -> dict:
    """The exact score of every legal move at ``moves`` (Pons' scores for Connect Four), or
    ``scores: None`` when the solver gives up in time or the game has none."""
    state, _ = play_moves(game, moves)
    scores = solvers.scores(game, moves, limits.solver_seconds)
    legal = game.legal_actions(state)
    return {
        "game": game.name,
        "moves": moves,
        "solver": solvers.has_solver(game),
        "scores": None if scores is None else {
            game.format_move(a): scores[a] for a in legal},
    }


def review(game: Game, moves: str, limits: Limits) -> dict:
    """Each played move checked by the solver: a mistake when another legal move keeps a
    better outcome (win > draw > loss; a slower win is not a mistake, as in ``zeroplay
    eval``). Positions the solver cannot finish in time, or beyond the review's time
    budget, have ``mistake: None``."""
    _, actions = play_moves(game, moves)
    deadline = time.monotonic() + limits.review_seconds
    plies = []
    # Last move first: late positions solve fastest, so the budget is not spent on an
    # opening the solver cannot finish before it reaches them.
    for ply, action in reversed(list(enumerate(actions))):
        before = game.format_sequence(actions[:ply])
        left = deadline - time.monotonic()
        scores = None
        if left > 0.01:
            scores = solvers.scores(game, before, min(limits.solver_seconds, left))
        entry = {"ply": ply, "move": game.format_move(action), "mistake": None}
        if scores is not None:
            legal = [s for s in scores if s > -1000]
            best, played = outcome(max(legal)), outcome(scores[action])
            entry.update(score=scores[action], best_score=max(legal),
                         mistake=played < best, outcome_before=best, outcome_after=played)
        plies.append(entry)
    return {"game": game.name, "moves": moves, "plies": plies[::-1]}


# ---- run folders ----------------------------------------------------------------------------
class Runs:
    """The run folders directly under ``root`` (a folder with ``config.toml``), their
    checkpoints and metrics. Clients name a run and a file only as listed here."""

    def __init__(self, root: Path | str | None):
        self.root = None if root is None else Path(root)

    def _folders(self) -> dict[str, Path]:
        if self.root is None or not self.root.is_dir():
            return {}
        return {folder.name: folder for folder in sorted(self.root.iterdir())
                if folder.is_dir() and (folder / "config.toml").is_file()}

    def list(self) -> list[dict]:
        runs = []
        for name, folder in self._folders().items():
            runs.append({
                "name": name,
                "game": _run_game(folder),
                "iteration": _run_iteration(folder),
                "checkpoints": _checkpoints(folder),
            })
        return runs

    def _folder(self, name: str) -> Path:
        folder = self._folders().get(name)
        if folder is None:
            raise RequestError(f"no run {name[:60]!r} under --runs", 404)
        return folder

    def checkpoint(self, name: str) -> tuple[str | None, Path]:
        """``RUN/FILE.pt`` as listed: the run's game and the checkpoint's path."""
        run, _, file = name.partition("/")
        folder = self._folder(run)
        if file not in _checkpoints(folder):
            raise RequestError(f"no checkpoint {file[:60]!r} in run {run[:60]!r}", 404)
        return _run_game(folder), folder / file

    def metrics(self, name: str, since: int = 0) -> dict:
        """The run's metrics records after iteration ``since``, their numbers flattened
        (``ground_truth.stages.opening``) for plotting."""
        folder = self._folder(name)
        records = []
        path = folder / "metrics.jsonl"
        if path.is_file():
            for line in path.read_text().splitlines():
                try:  # a run that is writing may have left half a line
                    record = json.loads(line)
                except json.JSONDecodeError:
                    continue
                if isinstance(record, dict) and record.get("iteration", 0) > since:
                    records.append(_flatten(record))
        return {"name": name, "game": _run_game(folder), "iteration": _run_iteration(folder),
                "checkpoints": _checkpoints(folder), "records": records}


def _run_game(folder: Path) -> str | None:
    for line in (folder / "config.toml").read_text().splitlines():
        key, _, value = line.partition("=")
        if key.strip() == "game":
            return value.strip().strip('"')
    return None


def _run_iteration(folder: Path) -> int:
    try:
        return int(json.loads((folder / "state.json").read_text())["iteration"])
    except (OSError, ValueError, KeyError, TypeError):
        return 0


def _checkpoints(folder: Path) -> list[str]:
    names = [path.name for path in folder.glob("*.pt")
             if path.name == "best.pt" or path.name.startswith("gen_")]
    return sorted(names, key=lambda name: (name != "best.pt", name))


def _flatten(record: dict, prefix: str = "", depth: int = 0) -> dict[str, float]:
    flat: dict[str, float] = {}
    for key, value in record.items():
        name = f"{prefix}{key}"
        if isinstance(value, bool):
            flat[name] = float(value)
        elif isinstance(value, int | float) and math.isfinite(value):
            flat[name] = value
        elif isinstance(value, dict) and depth < 3:
            flat.update(_flatten(value, name + ".", depth + 1))
    return flat
