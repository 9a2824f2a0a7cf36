"""Measuring: mistake rates against perfect play over position sets by stage (``mistakes``),
plots of runs and evaluations (``report``), several pg runs' learning curves side by side
(``curves``), recorded results (``records``) and the docs' tables generated from them
(``results``; ``python -m zeroplay.evaluate.results``).
"""
