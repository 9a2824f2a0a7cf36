"""Tree search, compiled with numba. One loop for PUCT and Gumbel (``loop``: selection to a
leaf, batched evaluation, expansion, backup), which differ only in their action-selection
rules (``action_selection``) and the Q transforms those read (``qtransforms``); the tree and
its MCTS-solver proofs (``tree``); the boundary types (``base``: ``SearchOutput``, the leaf
buffer); random playouts (``rollout``); leaf evaluators (``evaluators``, ``cache``); search
settings (``config.SearchConfig``); and the batched driver every caller uses
(``searcher.Searcher``: one ``search`` call a move returns one ``SearchOutput``). Knows games
only through ``zeroplay.games``'s interface; knows nothing of networks beyond the
``Evaluator`` protocol.
"""
