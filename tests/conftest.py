"""Fixtures the learning tests share (the run configurations they build on are module
constants in ``tiny_runs.py``, importable at collection time)."""

from __future__ import annotations

import os
from collections.abc import Callable

import pytest


class Crash(BaseException):
    """Raised in place of ``os._exit``: what a kill -9 at a write leaves, in this process."""


@pytest.fixture
def crash_at(monkeypatch) -> Callable[[str, int, Callable[[], object]], None]:
    """``crash_at(point, iteration, work)``: run ``work`` with the run folder's test hook set
    to die at ``point:iteration`` (``zeroplay.learn.runfolder.reached``), and check that it
    did."""

    def crash(code: int) -> None:
        raise Crash

    def run_until(point: str, iteration: int, work: Callable[[], object]) -> None:
        from zeroplay.learn.runfolder import CRASH_AT_ENV  # here: conftest serves every test

        monkeypatch.setenv(CRASH_AT_ENV, f"{point}:{iteration}")
        monkeypatch.setattr(os, "_exit", crash)
        with pytest.raises(Crash):
            work()
        monkeypatch.delenv(CRASH_AT_ENV)

    return run_until
