"""One position's analysis as a JSON-ready record: the moves, whose turn, the legal moves, and
what the agent says (its move, visits, policy, value, and the solver's scores where exact).
``zeroplay analyze``, the web board and ``zeroplay.api.analyse`` all answer with it."""

from __future__ import annotations

from zeroplay.games import Game, IllegalMoveError
from zeroplay.play.agents import Agent


def analyze_line(game: Game, agent: Agent, line: str) -> dict:
    """The JSON object for one input line."""
    moves = line.strip()
    try:
        state, _ = game.play_sequence(moves)
    except IllegalMoveError as error:
        return {"moves": moves, "error": str(error)}
    terminal = game.is_terminal(state)
    record = {
        "moves": moves,
        "to_move": game.to_move(state),
        "legal": [] if terminal else [game.format_move(a) for a in game.legal_actions(state)],
        "terminal": terminal,
        "winner": game.winner(state),
        "best": None,
    }
    if terminal:
        return record
    analysis = agent.analyze(state)
    record["best"] = game.format_move(analysis.best)
    if analysis.visits is not None:
        record["visits"] = {
            game.format_move(a): int(n) for a, n in enumerate(analysis.visits) if n > 0
        }
    if analysis.policy is not None:
        record["policy"] = per_move(game, analysis.policy)
    if analysis.value is not None:
        record["value"] = round(float(analysis.value), 4)
    if analysis.exact is not None:  # the perfect agent: did its solver finish in time?
        record["exact"] = analysis.exact
    if analysis.scores is not None:
        record["scores"] = {game.format_move(a): int(analysis.scores[a])
                            for a in game.legal_actions(state)}
    if analysis.network_policy is not None:
        record["network_policy"] = per_move(game, analysis.network_policy)
        record["network_value"] = round(float(analysis.network_value), 4)
    return record


def per_move(game: Game, probabilities) -> dict[str, float]:
    return {game.format_move(a): round(float(p), 4) for a, p in enumerate(probabilities) if p > 0}
