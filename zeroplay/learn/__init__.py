"""AlphaZero-style learning: self-play games searched in batches (``selfplay``), the rows
learning reads (``samples.Samples``; ``samples.Trajectories`` for ``zeroplay.pg``), the replay
window (``replay``), network training (``training``), the run's configuration
(``config.RunConfig``, read and written by ``settings_file``, which ``zeroplay.pg.config``
shares), the run folder and its commit point (``runfolder``, shared with ``zeroplay.pg.run``),
the loop that ties them together (``run.Run``), and who plays the games: the interface and
the in-process actors (``actors.ActorBackend``), local actor processes (``process_actors``),
Ray actors (``ray_actors``), and ``backends.make_actors``, which picks one.
"""
