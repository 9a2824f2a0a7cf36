"""Where the tests find Pascal Pons' Connect Four test sets (his raw files and the per-move
labels, docs/GUIDE.md "Position sets"): the folder ``$ZEROPLAY_PONS`` names, else
``../shared/benchmarks/connect4-pons`` beside the repository. Tests that need them skip,
saying so, when neither holds them."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PONS = Path(os.environ.get("ZEROPLAY_PONS")
            or ROOT.parent / "shared" / "benchmarks" / "connect4-pons")
