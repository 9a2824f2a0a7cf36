"""Connect Four's board geometry, which the rules (``connect4``) and the solver
(``connect4_solver``) share: each column is ``HEIGHT`` bits plus a sentinel bit."""

WIDTH, HEIGHT = 7, 6
COLUMN_BITS = HEIGHT + 1
