"""Weight averaging (``training.weight_average``): the average's arithmetic against a plain
loop over the weights, and what a run with it saves: the trained weights train as they would
without it, and the generation is their average, not them."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch
from tiny_runs import TINY, TINY_NET, start_selfplay_run

from zeroplay.games import TICTACTOE
from zeroplay.learn.averaging import WeightAverage, average_decay
from zeroplay.net.network import PolicyValueNet


def weights(path) -> dict[str, torch.Tensor]:
    return torch.load(path, weights_only=True)["weights"]


def test_the_average_follows_its_recurrence_for_weights_and_batchnorm_statistics():
    torch.manual_seed(0)
    trained = PolicyValueNet(TICTACTOE, TINY_NET)
    average = WeightAverage(trained, decay=0.8, steps_done=3)
    expected = {k: v.clone().double() for k, v in trained.state_dict().items()}
    for step in range(4, 9):
        with torch.no_grad():  # any change stands in for an optimiser step
            for tensor in trained.state_dict().values():
                if tensor.is_floating_point():
                    tensor.add_(torch.randn_like(tensor))
                else:
                    tensor.add_(1)
        average.update(trained)
        decay = min(0.8, (1 + step) / (10 + step))
        for name, tensor in trained.state_dict().items():
            if tensor.is_floating_point():
                expected[name] = decay * expected[name] + (1 - decay) * tensor.double()
            else:
                expected[name] = tensor.clone().double()
    got = average.network.state_dict()
    assert any(not t.is_floating_point() for t in got.values())  # the batch counter is there
    for name, tensor in expected.items():
        assert torch.allclose(got[name].double(), tensor, atol=1e-5), name
    now = trained.state_dict()
    assert all(not torch.allclose(got[name], now[name]) for name in got
               if got[name].is_floating_point() and got[name].numel() > 1)


def test_the_decay_is_low_at_first_then_the_configured_one():
    assert average_decay(0.995, 1) == pytest.approx(2 / 11)
    assert average_decay(0.995, 10_000) == 0.995
    with pytest.raises(ValueError):
        WeightAverage(PolicyValueNet(TICTACTOE, TINY_NET), decay=1.0, steps_done=0)


def test_a_run_with_averaging_trains_as_without_and_plays_the_average(tmp_path):
    plain, averaged = tmp_path / "plain", tmp_path / "averaged"
    start_selfplay_run(plain).run(1)
    config = replace(TINY, training=replace(TINY.training, weight_average=0.5))
    start_selfplay_run(averaged, config).run(1)
    # Iteration 1 plays with generation 0 in both runs, so it trains on the same games.
    plain_net = weights(plain / "gen_0001.pt")
    trained = weights(averaged / "trained_0001.pt")
    generation = weights(averaged / "gen_0001.pt")
    start = weights(averaged / "gen_0000.pt")
    for name, tensor in plain_net.items():
        assert torch.equal(trained[name], tensor), name
    moved = [name for name, tensor in generation.items()
             if tensor.is_floating_point() and not torch.equal(tensor, trained[name])]
    assert len(moved) > len(generation) // 2
    # The average lies between the start and the trained weights, nearer the latter.
    name = next(n for n in moved if n.endswith("weight"))
    to_trained = (generation[name] - trained[name]).norm()
    assert to_trained < (start[name] - trained[name]).norm()
    assert torch.equal(weights(averaged / "best.pt")[name], generation[name])
