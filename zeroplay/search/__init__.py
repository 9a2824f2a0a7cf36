"""Tree search, compiled with numba: the tree and its MCTS-solver proofs (``tree``), the PUCT
and Gumbel searches (``puct``, ``gumbel``), random playouts (``rollout``), leaf evaluators
(``evaluators``, ``cache``), search settings (``config.SearchConfig``), and the batched driver
every caller uses (``searcher.Searcher``). Knows games only through ``zeroplay.games``'s
interface; knows nothing of networks beyond the ``Evaluator`` protocol.
"""
