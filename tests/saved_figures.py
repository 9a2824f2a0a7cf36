"""The figures a plotting module saves, kept for a test to read their lines back."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType


def keep_saved_figures(monkeypatch, module: ModuleType) -> dict:
    """Patch ``module.finish_figure`` so that each figure it saves is also kept, by file name
    (read back after it is saved); returns that dict."""
    figures: dict = {}
    real = module.finish_figure

    def keep(fig, axes, path):
        written = real(fig, axes, path)
        figures[Path(path).name] = fig
        return written

    monkeypatch.setattr(module, "finish_figure", keep)
    return figures
