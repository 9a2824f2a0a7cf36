"""The smallest self-play run configuration the run-folder tests share: tic-tac-toe, a
one-block network, a few games and steps an iteration, held-out games and gating on."""

from zeroplay.learn.config import (
    EvaluationConfig,
    GatingConfig,
    RunConfig,
    SelfPlayConfig,
    TrainingConfig,
)
from zeroplay.net.network import NetworkConfig

TINY = RunConfig(
    game="tictactoe",
    iterations=3,
    network=NetworkConfig(blocks=1, channels=8, value_hidden=8),
    selfplay=SelfPlayConfig(games_per_iteration=8, simulations=16),
    training=TrainingConfig(batch_size=32, steps_per_iteration=5, window_min_positions=60,
                            held_out_every=4),
    gating=GatingConfig(games=4, simulations=8, opening_moves=0),
    evaluation=EvaluationConfig(ground_truth_every=0),
)
