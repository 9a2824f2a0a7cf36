"""Names the CLI shows before any heavy module loads (numba, torch)."""

from zeroplay.games.registry import GAME_MODULES

GAME_NAMES = GAME_MODULES  # a game's name is its module's
AGENT_HELP = (
    "random | mcts:N (rollout MCTS, N simulations a move) | perfect (exact solver) | "
    "a checkpoint file (network + search; --sims 0 for the raw policy)"
)

# The network's number formats (``zeroplay.network.compute_dtype``); "auto" picks by hardware.
PRECISIONS = ("auto", "float32", "bfloat16")

# Tree searches (``SearchConfig.search``): AlphaZero's PUCT, Gumbel root search.
SEARCH_MODES = ("puct", "gumbel")
