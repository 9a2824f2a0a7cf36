"""The comparison scripts: which rows pg_compare ranks, and by what; what pg_tictactoe_bar
reads from a run's metrics and how its table shows a certified run."""

from __future__ import annotations

import json

import pytest
from benchmark_script import load_benchmark

from zeroplay.evaluate.results import TABLES


def _script():
    return load_benchmark("pg_compare")


def test_rows_are_ranked_by_the_raw_mistake_share():
    results = {"ppo": {"pons_mistake_rate": 0.218}, "trpo": {"optimal_rate": 0.935},
               "broken": {"seconds": 3.0, "error": "no best.pt"},
               "c4big/gen_0057": {"pons_mistake_rate": 0.106, "vs_mcts200": {}}}
    rows = _script().mistake_shares(results)
    assert [name for name, _ in rows] == ["trpo", "c4big/gen_0057", "ppo"]
    assert [share for _, share in rows] == pytest.approx([0.065, 0.106, 0.218])


def test_the_plot_is_written(tmp_path):
    pytest.importorskip("matplotlib")
    path = _script().plot({"a": {"pons_mistake_rate": 0.2}, "b": {"optimal_rate": 0.9}},
                          "title", tmp_path / "comparison.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _save(iteration: int, elapsed: float, optimal: float, losses: int) -> dict:
    return {"iteration": iteration, "elapsed": elapsed,
            "evaluation": {"optimal_rate": optimal, "vs_random": {"games": 1000,
                                                                  "losses": losses}}}


def test_the_bar_script_finds_the_best_save_and_the_first_that_met_the_bar(tmp_path):
    bar = load_benchmark("pg_tictactoe_bar")
    saves = [_save(50, 6.0, 0.96, 1), _save(100, 12.0, 0.94, 0), _save(150, 18.0, 0.951, 0),
             _save(200, 24.0, 0.97, 0)]
    lines = [json.dumps(r) for r in saves] + [json.dumps({"iteration": 201, "elapsed": 24.5})]
    (tmp_path / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    (tmp_path / "state.json").write_text(json.dumps({"best_iteration": 150}))
    history = bar.run_history(tmp_path)
    assert history == {"updates": 201, "best_update": 150, "best_seconds": 18.0,
                       "first_met_update": 150, "first_met_seconds": 18.0}
    assert bar.meets_bar(0.95, 0) and not bar.meets_bar(0.949, 0) and not bar.meets_bar(1.0, 1)


def test_the_bar_table_shows_exact_losses_and_the_verdict():
    run = {"method": "trpo", "seed": 1, "budget_minutes": 10.0, "games_per_update": 128,
           "updates": 1050, "best_update": 1025, "best_seconds": 573.0,
           "first_met_update": None, "first_met_seconds": None, "optimal_rate": 0.9588,
           "against_random": {"wins": 928, "draws": 69, "losses": 3},
           "exact_against_random": {"losses": 0.00265}, "met": False}
    never = {**run, "method": "ppo", "exact_against_random": {"losses": 0.0}, "met": True,
             "first_met_update": 850, "first_met_seconds": 180.0}
    record = {"experiment": "pg-tictactoe-bar", "commit": "b7f6fa7", "date": "2026-12-23",
              "figures": {"methods": [run, never]}, "sample": {}}
    table = TABLES["pg-tictactoe-bar"]({"pg-tictactoe-bar": [record]})
    assert ("| `trpo` | 1 | 1,050 (128), 10 min | update 1,025, 9.6 min | 95.9% | 928-69-3 "
            "| 0.265% | not met | never | b7f6fa7, 2026-12-23 |") in table
    assert "| 0 (never loses) | **met** | update 850, 3.0 min |" in table
