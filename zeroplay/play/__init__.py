"""Playing: agents that pick moves (``agents.make_agent``: random, rollout MCTS, perfect, a
network with search), matches between two agents (``arena.play_match``), the perfect player's
solver interface (``perfect``) and one position's analysis as a record (``analysis``).
"""
