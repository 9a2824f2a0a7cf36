"""The choices some options allow, in a module that loads nothing, so the command line can
list them in ``--help`` before numba and torch start."""

AGENT_HELP = (
    "random | mcts:N (rollout MCTS, N simulations a move) | perfect (exact solver) | "
    "NAME:N (a fixed opponent the game declares, e.g. classical:4) | "
    "a checkpoint file (network + search; --sims 0 for the raw policy)"
)

# The network's number formats (``zeroplay.net.network.compute_dtype``); "auto" picks by hardware.
PRECISIONS = ("auto", "float32", "bfloat16")

# Tree searches (``zeroplay.search.config.SearchConfig.search``): AlphaZero's PUCT, Gumbel.
SEARCH_MODES = ("puct", "gumbel")
