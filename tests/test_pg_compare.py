"""The comparison script's summary: which rows it ranks, and by what."""

from __future__ import annotations

import pytest
from benchmark_script import load_benchmark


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
