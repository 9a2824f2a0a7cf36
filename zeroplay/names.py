"""Names the CLI shows before any heavy module loads (kept in step with games.GAMES by tests)."""

GAME_NAMES = ("tictactoe", "connect4")
AGENT_HELP = (
    "random | mcts:N (rollout MCTS, N simulations a move) | perfect (tic-tac-toe) | "
    "a checkpoint file (network + search; --sims 0 for the raw policy)"
)

# The network's number formats (``zeroplay.network.compute_dtype``); "auto" picks by hardware.
PRECISIONS = ("auto", "float32", "bfloat16")
