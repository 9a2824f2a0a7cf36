"""AlphaZero-style learning: self-play games searched in batches (``selfplay``), the replay
window (``replay``), network training (``training``), the run's configuration
(``config.RunConfig``), the run folder and its commit point (``runfolder``), the loop that ties
them together (``run.Run``), and the actor back-ends (``actors``, ``ray_actors``).
"""
