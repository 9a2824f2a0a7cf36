"""Othello 6x6 through the front door: the registry, the kit, the interface a game declares,
its agents and the commands, with no game-specific code in zeroplay/."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from zeroplay.games import get_game
from zeroplay.games.base import Symmetry
from zeroplay.games.othello6 import PASS, Othello6
from zeroplay.games.testing import check_game

GAME = get_game("othello6")


def _variant(cls: type = Othello6, **changes) -> Othello6:
    fields = {f.name: getattr(GAME, f.name) for f in dataclasses.fields(GAME)}
    fields.update(changes)
    return cls(**fields)


class _NoStateMap(Othello6):
    def transform_state(self, state, symmetry):
        return None


def test_the_kit_needs_a_state_map_for_symmetries_that_swap_the_starts_colours():
    # Before Game.transform_state the kit rejected Othello: "rotate90 moves the start position".
    with pytest.raises(AssertionError, match="rotate90 moves the start position: give "
                                             r"Game\.transform_state"):
        check_game(_variant(_NoStateMap), games=5, compiled=False)


def test_the_kit_catches_a_colour_swapping_symmetry_with_wrong_moves():
    symmetries = list(GAME.symmetries)
    index = [s.name for s in symmetries].index("rotate90")
    wrong = symmetries[index]
    actions = wrong.action_source.copy()
    actions[:-1] = symmetries[[s.name for s in symmetries].index("rotate270")].cell_source
    symmetries[index] = Symmetry(wrong.name, wrong.cell_source, actions)
    with pytest.raises(AssertionError,
                       match=r"rotate90: (legal moves differ|the move.s image does not reach)"):
        check_game(_variant(symmetries=tuple(symmetries)), games=5, compiled=False)


def test_the_kit_catches_a_pass_that_is_no_action():
    with pytest.raises(AssertionError, match="landing_cell is None exactly for the pass"):
        check_game(_variant(pass_action=None), games=20, compiled=False)


def test_the_interface_it_declares():
    assert GAME.title == "Othello 6x6" and GAME.pass_action == PASS == 36
    assert not GAME.has_winning_line
    state, actions = GAME.play_sequence("c2b2")
    assert GAME.play_sequence("c2 b2")[1] == actions == [GAME.parse_move("c2"),
                                                         GAME.parse_move("b2")]
    assert GAME.format_sequence(actions) == "c2b2"
    assert GAME.play_sequence("C2B2")[1] == actions  # as parse_move, either case
    assert GAME.split_moves("C2 Pass") == ["c2", "pass"]
    assert GAME.landing_cell(state, PASS) is None
    assert GAME.stage(GAME.initial_state()) == "opening"
    assert [GAME.stage_index(n) for n in (12, 13, 19, 20)] == [0, 1, 1, 2]
    assert set(GAME.run_defaults) >= {"network", "selfplay", "training"}


def test_the_perfect_player_answers_endgames_only():
    from zeroplay.games.othello6_solver import random_position

    player = GAME.perfect_player()
    assert not player.exhaustive
    assert player.move_scores(GAME.initial_state(), seconds=5.0) is None  # 32 empties
    state = random_position(np.random.default_rng(1), 10)
    scores = player.move_scores(state, seconds=30.0)
    legal = GAME.legal_actions(state)
    best = max(scores[a] for a in legal)
    assert player.describe_score(state, int(best)).startswith(
        ("a win by", "a draw", "a loss by"))
    assert player.describe_score(state, 0) == "a draw"
    assert player.describe_score(state, -1) == "a loss by 1 disc"


def test_the_classical_opponent_is_an_agent_the_game_declares():
    from zeroplay.play.agents import AgentSpecError, make_agent

    agent = make_agent("classical:2", GAME, seed=3)
    state = GAME.initial_state()
    assert agent.analyze(state).best in GAME.legal_actions(state)
    assert make_agent("classical", GAME).name == "classical:1"
    with pytest.raises(AgentSpecError, match="at least 1 ply"):
        make_agent("classical:0", GAME)
    with pytest.raises(AgentSpecError, match="expected classical:N"):
        make_agent("classical:deep", GAME)
    # A game that declares no such opponent says so in one line.
    with pytest.raises(AgentSpecError, match="connect4 ships no NAME:N opponent"):
        make_agent("classical:2", get_game("connect4"))


PASS_POSITION = "e4e5e6c5b5f6c6e3f2e2e1a6b2d5a5f1b3f3d2d6f4a4"  # Black has no move


def test_the_web_board_shows_a_6x6_board_with_stones_and_a_pass():
    from starlette.testclient import TestClient

    from zeroplay.web.app import create_app

    with TestClient(create_app()) as client:
        games = {g["name"]: g for g in client.get("/api/games").json()["games"]}
        described = games["othello6"]
        assert (described["rows"], described["cols"]) == (6, 6)
        assert described["pass"] == "pass" and described["title"] == "Othello 6x6"
        assert described["players"] == ["Black", "White"]  # the page's names, not Red/Yellow
        assert games["connect4"]["players"] == ["Red", "Yellow"]
        start = client.get("/api/position", params={"game": "othello6", "moves": ""}).json()
        assert sorted(start["board"]).count(1) == 2 and sorted(start["board"]).count(2) == 2
        stuck = client.get("/api/position",
                           params={"game": "othello6", "moves": PASS_POSITION}).json()
        assert [entry["move"] for entry in stuck["legal"]] == ["pass"]
        passed = client.post("/api/move", json={"game": "othello6", "moves": PASS_POSITION,
                                                "move": "pass"})
        assert passed.status_code == 200, passed.text
        assert passed.json()["to_move"] == 2 and passed.json()["board"] == stuck["board"]
        assert passed.json()["move_list"][-1] == "pass"
        page = client.get("/").text
        assert "static" in page


def test_the_commands_take_it_with_no_game_specific_code(tmp_path):
    import subprocess
    import sys

    def zeroplay(*arguments: str, stdin: str = "") -> str:
        result = subprocess.run([sys.executable, "-m", "zeroplay", *arguments], input=stdin,
                                capture_output=True, text=True, timeout=240)
        assert result.returncode == 0, result.stderr
        return result.stdout

    played = zeroplay("play", "--game", "othello6", "--agent", "classical:1", "--no-color",
                      "--position", PASS_POSITION, stdin="pass\n")
    assert "engine plays" in played and "X 16  O 10" in played
    analyzed = zeroplay("analyze", "--game", "othello6", "--agent", "classical:2",
                        stdin=PASS_POSITION + "\nc2\n").splitlines()
    assert '"best": "pass"' in analyzed[0] and '"legal": ["b2", "d2", "b4"]' in analyzed[1]
    arena = zeroplay("arena", "classical:2", "random", "--game", "othello6", "--games", "4")
    assert "classical:2 vs random, othello6, 4 games" in arena
    evaluated = zeroplay("eval", "classical:1", "--game", "othello6", "--limit", "40")
    assert "shipped set othello6_positions.tsv" in evaluated and "end" in evaluated
