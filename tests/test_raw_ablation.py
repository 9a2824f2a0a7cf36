"""benchmarks/raw_ablation.py: the shipped network's raw mistakes on the certification set
are the figure its record holds, and the pairs add up."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from benchmark_script import load_benchmark

from zeroplay.evaluate.mistakes import range_positions
from zeroplay.evaluate.results import TABLES
from zeroplay.games import get_game
from zeroplay.net.checkpoint import save_checkpoint
from zeroplay.net.network import NetworkConfig, PolicyValueNet
from zeroplay.util.errors import UserError


def three_networks(folder) -> dict[str, str]:
    """The shipped network, an untrained one, and the shipped one again."""
    torch.manual_seed(0)
    untrained = folder / "untrained.pt"
    save_checkpoint(untrained, PolicyValueNet(get_game("connect4"),
                                              NetworkConfig(blocks=1, channels=8)), 0, 0)
    return {"shipped": "connect4", "untrained": str(untrained), "again": "connect4"}


def test_the_shipped_network_errs_as_recorded_and_the_pairs_add_up(tmp_path):
    module = load_benchmark("raw_ablation")
    game = get_game("connect4")
    sets = {"certify": range_positions(game, "certify")}
    figures = module.compare(three_networks(tmp_path), sets)
    entry = figures["sets"]["certify"]
    # docs/RESULTS.md, "Strength of the shipped Connect Four network": raw, certify, 120.
    assert entry["positions"] == 1200 and entry["mistakes"]["shipped"] == 120
    assert entry["mistakes"]["untrained"] > 300
    pair = entry["pairs"]["untrained"]
    assert (pair["only_this"] - pair["only_reference"]
            == entry["mistakes"]["untrained"] - entry["mistakes"]["shipped"])
    assert pair["p"] < 1e-6
    assert entry["pairs"]["again"] == {"only_reference": 0, "only_this": 0, "p": 1.0}


@pytest.mark.parametrize("specs", [["a=x.pt"], ["a=x.pt", "b"], ["a=x.pt", "a=y.pt"]])
def test_network_lists_it_refuses_say_why(specs):
    with pytest.raises(UserError):
        load_benchmark("raw_ablation").parse_networks(specs)


def test_agents_compare_on_the_same_positions_with_each_category_counted(tmp_path):
    module = load_benchmark("raw_ablation")
    game = get_game("connect4")
    every_twentieth = range_positions(game, "certify").take(np.arange(0, 1200, 20))
    figures = module.compare(three_networks(tmp_path), {"certify": every_twentieth}, sims=16)
    entry = figures["sets"]["certify"]
    assert entry["positions"] == 60
    assert entry["mistakes"]["untrained"] > entry["mistakes"]["shipped"]
    pair = entry["pairs"]["untrained"]
    assert (pair["only_this"] - pair["only_reference"]
            == entry["mistakes"]["untrained"] - entry["mistakes"]["shipped"])
    # The same network's agent at the same seed searches alike: no discordant pairs.
    assert entry["pairs"]["again"] == {"only_reference": 0, "only_this": 0, "p": 1.0}
    by_set = figures["certify_by_set"]
    assert set(by_set["shipped"]) == set(every_twentieth.set_names) and len(by_set["shipped"]) == 6
    for label, mistakes in entry["mistakes"].items():
        assert sum(by_set[label].values()) == mistakes
    assert figures["certify_by_set_positions"] == {name: 10 for name in every_twentieth.set_names}
    # Its record's table row (docs/RESULTS.md, "The recipe of 2026-12-24 over 180 iterations").
    sample = {"sims": 16, "networks": three_networks(tmp_path)}
    figures["sets"]["tune"] = entry   # the table reads both sets; certify twice will do
    table = TABLES["agent-ablation"]({"agent-ablation": [
        {"label": "test", "figures": figures, "sample": sample, "commit": "0123456",
         "date": "2026-12-24 07:00 UTC"}]})
    shipped = by_set["shipped"]["Test_L1_R3"]
    assert f"B-H {shipped}/10 ({100 * shipped / 10:.1f}%)" in table.splitlines()[2]
    untrained = entry["mistakes"]["untrained"]
    assert f"| test | untrained | 16 | {untrained} ({100 * untrained / 60:.1f}%, " in table
