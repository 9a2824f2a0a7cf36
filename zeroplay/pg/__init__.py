"""The policy-gradient family on zeroplay's games and network: REINFORCE, A2C, A3C, PPO,
TRPO and the AlphaGo (2016) pipeline (``zeroplay pg``), plus CartPole as the single-agent
check.

Modules: ``config`` (the settings), ``losses`` (losses and estimators, network-free),
``rollouts`` (self-play against the pool of past selves), ``algorithms`` (one update of
each method), ``evaluation`` (the raw policy against fixed opponents), ``run`` (the run
folder), ``a3c`` (asynchronous actor processes), ``alphago`` (the value-network stage),
``cartpole`` (REINFORCE on CartPole-v1, its recipe in ``cartpole.toml``; the board games'
recipes are theirs, ``games/<name>.pg.toml``).
"""
