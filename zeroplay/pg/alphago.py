"""The AlphaGo (2016) recipe's value-network stage, after its RL policy has been trained by
``reinforce`` against the pool of its past selves (the run's first iterations).

AlphaGo regressed a value network on positions of the RL policy's self-play games, one
position from each game so that the positions of one game (which share an outcome) do not
let the network memorise results. Here the two-headed network's value head is regressed
(Adam on mean squared error against the result from the side to move) with the rest of the
network frozen, so the policy the RL stage trained stays exactly as it was. The checkpoint
then serves the search the paper describes: the policy as the prior, the value mixed with
random playouts (``--rollout-weight``, ``zeroplay.search.evaluators.MixedEvaluator``). AlphaGo's
supervised stage (a policy learnt from expert games) has no counterpart: there are no expert
games here, and the RL policy starts from a random network.
"""

from __future__ import annotations

import numpy as np
import torch

from zeroplay.games import Game
from zeroplay.net.network import PolicyValueNet
from zeroplay.pg import losses
from zeroplay.pg.algorithms import value_parameters
from zeroplay.pg.config import PGConfig
from zeroplay.pg.rollouts import play_against_pool

HELD_OUT = 0.1  # share of the positions kept aside to measure the value error


def value_positions(game: Game, net: PolicyValueNet, games: int, rng: np.random.Generator,
                    symmetric: bool = False, chunk: int = 512) -> tuple[np.ndarray, np.ndarray]:
    """One position from each of ``games`` self-play games of ``net`` (it plays both
    sides, sampling its policy) and that game's result for the side to move there."""
    planes, results = [], []
    for start in range(0, games, chunk):
        count = min(chunk, games - start)
        batch, _ = play_against_pool(game, net, [net], count, rng, symmetric=symmetric)
        game_of = np.concatenate([[0], np.cumsum(batch.dones)[:-1]])
        outcome = batch.rewards[batch.dones][game_of]  # each step's game result
        for index in range(count):
            steps = np.flatnonzero(game_of == index)
            pick = int(rng.choice(steps))
            planes.append(batch.planes[pick])
            results.append(outcome[pick])
    return np.stack(planes), np.array(results, dtype=np.float32)


def train_value_network(game: Game, net: PolicyValueNet, config: PGConfig,
                        rng: np.random.Generator) -> dict:
    """Regress ``net``'s value head on its own games; returns the errors before and after
    on the held-out positions, and on the training ones."""
    a = config.alphago
    planes, results = value_positions(game, net, a.value_games, rng,
                                      config.update.symmetries)
    held = max(1, int(HELD_OUT * len(results)))
    test_x, test_y = torch.from_numpy(planes[:held]), torch.from_numpy(results[:held])
    train_x, train_y = planes[held:], results[held:]
    parameters = value_parameters(net)
    optimizer = torch.optim.Adam(parameters, lr=config.update.learning_rate)
    net.eval()

    def held_out_error() -> float:
        with torch.no_grad():
            return losses.value_loss(net(test_x)[1], test_y).item()

    before = held_out_error()
    error = 0.0
    for _ in range(a.value_steps):
        rows = rng.integers(len(train_y), size=min(a.value_batch, len(train_y)))
        loss = losses.value_loss(net(torch.from_numpy(train_x[rows]))[1],
                                 torch.from_numpy(train_y[rows]))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        error = loss.item()
    net.zero_grad(set_to_none=True)
    return {"value_loss": error, "held_out_value_loss_before": before,
            "held_out_value_loss": held_out_error(), "value_positions": len(results)}
