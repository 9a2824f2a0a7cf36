"""Helpers every layer may use and that know nothing of games or networks: user-facing errors
(``errors.UserError``), settings with ranges (``settings``), durable file writes (``files``),
thread counts (``threads``), intervals (``stats.wilson_interval``), and the option choices the
command line lists before heavy modules load (``choices``).
"""
