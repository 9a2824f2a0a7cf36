"""Playing on against perfect defence (``zeroplay.evaluate.playout``, ``zeroplay eval
--play-out``)."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from zeroplay.cli.main import main
from zeroplay.evaluate.mistakes import load_positions, read_positions, solved_positions
from zeroplay.evaluate.playout import (
    DRAWN,
    WON,
    PlayOutError,
    perfect_defender,
    play_out,
    select_play_out,
)
from zeroplay.games import CONNECT4, TICTACTOE
from zeroplay.play.agents import Agent, Analysis, PerfectAgent, RandomAgent, make_agent


class SolverMover(Agent):
    """Perfect play by the game's solver, but not the ``perfect`` agent (which play_out
    refuses as the mover)."""

    name = "solver-mover"

    def __init__(self, game, seed: int = 5, seconds: float = 30.0):
        super().__init__(game)
        self.perfect = PerfectAgent(game, seed, seconds=seconds)

    def analyze(self, state, progress=None) -> Analysis:
        return self.perfect.analyze(state)


class NeverInTime:
    """A perfect player whose solver never finishes: every move is the fallback's."""

    exhaustive = False

    def move_scores(self, state, seconds):
        return None


def tictactoe_positions(per_outcome: int = 40):
    return select_play_out(solved_positions(TICTACTOE), (1, 5), per_outcome)


def test_random_converts_less_than_a_perfect_mover_who_keeps_every_result():
    positions = tictactoe_positions()
    perfect = play_out(SolverMover(TICTACTOE), positions, seed=1)
    assert perfect.outcome(WON).kept == perfect.outcome(WON).positions == 40
    assert perfect.outcome(DRAWN).kept == perfect.outcome(DRAWN).positions == 40
    assert perfect.outcome(DRAWN).wins == 0  # perfect defence is never beaten
    randomly = play_out(RandomAgent(TICTACTOE, seed=2), positions, seed=1)
    won = randomly.outcome(WON)
    assert won.kept < 30 and won.losses > 0
    assert randomly.outcome(DRAWN).losses > 0


def test_drawn_positions_never_end_with_the_perfect_defender_losing():
    positions = tictactoe_positions(200)
    result = play_out(RandomAgent(TICTACTOE, seed=7), positions, seed=3)
    drawn = positions.outcomes == DRAWN
    assert drawn.sum() == 200
    assert (result.results[drawn] <= 0).all()  # the mover never wins a drawn position
    assert (result.results[~drawn] <= 1).all() and (result.results[drawn] < 0).any()


def test_counts_add_up_to_the_selected_positions():
    every = solved_positions(TICTACTOE)
    positions = select_play_out(every, (2, 4), 25)
    stones = positions.stones
    assert ((stones >= 2) & (stones <= 4)).all()
    assert (positions.outcomes >= 0).all()  # lost positions are left out
    for outcome in (WON, DRAWN):  # the first 25 of each outcome, in the set's order (one set)
        eligible = [m for m, s, o in zip(every.moves, every.stones, every.outcomes,
                                         strict=True) if 2 <= s <= 4 and o == outcome]
        assert [m for m, o in zip(positions.moves, positions.outcomes, strict=True)
                if o == outcome] == eligible[:25]
    result = play_out(RandomAgent(TICTACTOE, seed=4), positions, seed=0)
    for outcome in (WON, DRAWN):
        overall = result.outcome(outcome)
        assert overall.positions == 25 == overall.wins + overall.draws + overall.losses
        for key in ("positions", "kept", "wins", "draws", "losses"):
            assert sum(getattr(s, key) for s in result.stages(outcome).values()) \
                == getattr(overall, key)
        low, high = overall.interval
        assert low <= overall.rate <= high and high > low


def test_the_cap_takes_the_label_files_in_turn(tmp_path):
    header = "moves\tscore\tscores\tbest_outcome\n"
    won, other_won, drawn = ("4\t2\t-1,0,2,1,2,0,-3\t345", "12121\t3\t-2,-1,0,3,1,2,-4\t456",
                             "111111\t0\tx,0,0,0,0,0,0\t234567")
    (tmp_path / "a.tsv").write_text(header + f"{won}\n{other_won}\n{drawn}\n")
    (tmp_path / "b.tsv").write_text(header + f"{other_won}\n{drawn}\n")
    positions = select_play_out(read_positions(CONNECT4, [tmp_path]), per_outcome=2)
    # won: a's first and b's first, not a's first two; drawn: a's and b's
    assert positions.moves == ("4", "111111", "12121", "111111")
    assert positions.set_index.tolist() == [0, 0, 1, 1]
    # Openings are too deep to solve in a test: a defender that always falls back.
    defender = PerfectAgent(CONNECT4, 0, fallback=RandomAgent(CONNECT4, seed=1),
                            player=NeverInTime())
    result = play_out(RandomAgent(CONNECT4, seed=2), positions, defender)
    assert [count.positions for count in result.sets(WON).values()] == [1, 1]
    drawn_b = result.as_dict()["drawn"]["sets"]["b"]
    assert drawn_b["positions"] == 1 and drawn_b["kept"] == int(result.results[3] >= 0)


def test_fallback_moves_are_counted_per_game():
    positions = tictactoe_positions(10)
    defender = PerfectAgent(TICTACTOE, 0, fallback=RandomAgent(TICTACTOE, seed=1),
                            player=NeverInTime())
    result = play_out(RandomAgent(TICTACTOE, seed=2), positions, defender)
    # The mover moves first, so the defender made every second move of each game.
    assert result.fallback_moves.tolist() == [len(moves) // 2 for moves in result.played]
    assert result.fallback_moves.sum() > 0
    assert result.games_with_fallback == int((result.fallback_moves > 0).sum())


def test_connect4_perfect_mover_keeps_results_random_does_not():
    positions = select_play_out(load_positions(CONNECT4), (30, 41), 3)
    assert (positions.outcomes == WON).sum() == 3 and (positions.outcomes == DRAWN).sum() == 3
    defender = PerfectAgent(CONNECT4, 1, seconds=30.0)  # no fallback: a timeout would raise
    perfect = play_out(SolverMover(CONNECT4), positions, defender)
    assert perfect.results.tolist() == positions.outcomes.tolist()
    randomly = play_out(RandomAgent(CONNECT4, seed=3), positions, defender)
    assert randomly.outcome(WON).kept < 3 and (randomly.results <= positions.outcomes).all()


def test_json_lines_replay_to_the_reported_results_and_repeat_for_a_seed(capsys):
    argv = ["eval", "random", "--game", "tictactoe", "--play-out", "--stones", "3-5",
            "--per-outcome", "15", "--json", "--seed", "4"]
    assert main(argv) == 0
    first = capsys.readouterr().out
    report = json.loads(first)
    assert len(report["games"]) == 30 and report["stones"] == [3, 5]
    assert report["won"]["overall"]["positions"] == report["drawn"]["overall"]["positions"] == 15
    for record in report["games"]:
        final, _ = TICTACTOE.play_sequence(record["line"])
        assert TICTACTOE.is_terminal(final)
        start, _ = TICTACTOE.play_sequence(record["start"])
        assert record["line"] == record["start"] + record["moves"]
        # terminal_value is the result for the side to move at the end
        same_side = TICTACTOE.to_move(final) == TICTACTOE.to_move(start)
        value = TICTACTOE.terminal_value(final)
        assert (value if same_side else -value) == record["result"]
    kept = sum(record["result"] == 1 for record in report["games"] if record["outcome"] == 1)
    assert kept == report["won"]["overall"]["kept"]
    assert main(argv) == 0
    again = json.loads(capsys.readouterr().out)
    assert {**again, "seconds": 0} == {**report, "seconds": 0}  # the same games for a seed


def test_play_out_table_on_the_command_line(capsys):
    assert main(["eval", "random", "--game", "tictactoe", "--play-out", "--per-outcome", "5"]) == 0
    out = capsys.readouterr().out
    assert "won positions" in out and "converted" in out and "held" in out
    assert "fallback: none" in out


@pytest.mark.parametrize(("argv", "words"), [
    (["eval", "perfect", "--game", "tictactoe", "--play-out"], "is 'perfect' itself"),
    (["eval", "random", "--game", "tictactoe", "--stones", "3-5"], "add it"),
    (["eval", "random", "--game", "tictactoe", "--play-out", "--stones", "20-30"],
     "no won or drawn position"),
])
def test_play_out_errors_are_one_line(capsys, argv, words):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1


def test_bad_stone_window_and_a_game_without_a_perfect_player(capsys):
    with pytest.raises(SystemExit):
        main(["eval", "random", "--game", "tictactoe", "--play-out", "--stones", "9-3"])
    assert "LOW <= HIGH" in capsys.readouterr().err
    unsolved = dataclasses.replace(TICTACTOE, perfect_player=None)
    with pytest.raises(PlayOutError, match="needs a perfect player"):
        perfect_defender(unsolved)
    every = solved_positions(TICTACTOE)
    with pytest.raises(PlayOutError, match="lost positions"):
        play_out(make_agent("random", TICTACTOE), every.take(np.flatnonzero(every.outcomes < 0)))
