"""The strength benchmark's search overrides: typed, checked, and reaching the search."""

from __future__ import annotations

import pytest
from benchmark_script import load_benchmark

from zeroplay.games import CONNECT4
from zeroplay.play.agents import make_agent


def _script():
    return load_benchmark("connect4_strength")


def test_search_options_take_their_fields_types():
    options = _script().search_options(
        ["c_puct=2.5", "reuse_tree=false", "dirichlet_alpha=0.3", "max_considered_actions=8"])
    assert options == {"c_puct": 2.5, "reuse_tree": False, "dirichlet_alpha": 0.3,
                       "max_considered_actions": 8}
    assert isinstance(options["max_considered_actions"], int)


@pytest.mark.parametrize("pair", ["cpuct=2", "c_puct=", "c_puct=high", "search"])
def test_bad_search_options_are_one_line_errors(pair):
    with pytest.raises(SystemExit, match="--search-option"):
        _script().search_options([pair])


def test_search_options_reach_the_searcher():
    agent = make_agent("mcts:10", CONNECT4, seed=0)
    changed = _script().with_search_options(agent, {"c_puct": 0.5, "fpu_value": 0.0})
    assert changed.searcher.config.c_puct == 0.5
    assert changed.searcher.config.fpu_value == 0.0
    assert changed.config.simulations == 10  # untouched fields keep the agent's
