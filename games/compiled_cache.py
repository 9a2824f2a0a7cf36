"""Compiled code that follows the sources it was built from.

numba's cache checks only the file that defines a kernel: a cached ``search.run_compiled``
keeps the game rules it inlined when it was compiled, so after ``games/<game>.py`` or the
generated ``games/dispatch.py`` changes (a rule edited, a game added) the search would play
the old rules, or fail with "unknown game id". Here the kernels of ``DEPENDENT_MODULES``
(those that call game rules, directly or through each other) get a cache stamp over every
source in ``stamped_files()``: any edit there makes numba discard those kernels' cached
entries and compile them again, overwriting the old files (the cache does not grow). While
nothing changes, a new process loads them from the cache as before.

``games/dispatch.py`` calls ``follow_sources()`` before its kernels are defined, and every
dependent module imports it before defining its own, so each process stamps the same kernels.
Any other module whose cached kernels inline a neighbour in ``games/`` (a solver or an opponent
built on a game's kernels, a game on its board geometry) calls ``follow_sources(__file__)``
at its top, and its kernels are stamped the same way (tests/test_compiled_cache.py finds the
modules that should).
A ``NUMBA_CACHE_LOCATOR_CLASSES`` set by the user replaces numba's locators, this one too.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.util
import os
from pathlib import Path
from typing import Any

from zeroplay.games.registry import GAME_MODULES

# Modules with cached kernels that call game rules (directly or through each other).
DEPENDENT_MODULES = ("zeroplay.games.dispatch", "zeroplay.search.rollout", "zeroplay.search.tree",
                     "zeroplay.search.qtransforms", "zeroplay.search.action_selection",
                     "zeroplay.search.loop")
# What those kernels are built from besides the registered games' modules: their own files
# and what they inline (the state layout, the random numbers).
SOURCE_MODULES = ("zeroplay.games.base", "zeroplay.games.registry", *DEPENDENT_MODULES,
                  "zeroplay.search.rng")


def _module_file(name: str) -> str | None:
    spec = importlib.util.find_spec(name)  # finds the file without running the module
    return os.path.realpath(spec.origin) if spec is not None and spec.origin else None


def _games_imported_by(path: str) -> list[str]:
    """The ``zeroplay.games`` modules that the file at ``path`` imports at its top (a game
    module's compiled rules may inline constants or kernels from a neighbour, e.g. its board
    geometry; a function's lazy import compiles nothing in); read with ``ast``, nothing runs."""
    found = []
    for node in ast.parse(Path(path).read_text(), path).body:
        if isinstance(node, ast.ImportFrom) and node.module == "zeroplay.games":
            found += [f"zeroplay.games.{alias.name}" for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("zeroplay.games."):
            found.append(node.module)
    return found


def stamped_files() -> list[str]:
    """The source files whose contents the dependent kernels' cache entries are stamped with:
    ``SOURCE_MODULES``, every game module in ``games/registry.py``, and the modules of
    ``games/`` those import (a game may be several files)."""
    names = [*SOURCE_MODULES, *(f"zeroplay.games.{game}" for game in GAME_MODULES)]
    paths: set[str] = set()
    while names:
        path = _module_file(names.pop())
        if path is None or path in paths or not path.endswith(".py"):
            continue
        paths.add(path)
        names += _games_imported_by(path)
    return sorted(paths)


@functools.cache
def sources_stamp() -> str:
    """A hash of the names and contents of ``stamped_files()`` (read once a process)."""
    digest = hashlib.sha256()
    for path in stamped_files():
        with open(path, "rb") as source:
            content = source.read()
        digest.update(f"{os.path.basename(path)}\0{len(content)}\0".encode())
        digest.update(content)
    return digest.hexdigest()


# Files that asked to be stamped: follow_sources(__file__).
_FOLLOWERS: set[str] = set()


@functools.cache
def _dependent_module_files() -> frozenset[str]:
    return frozenset(path for path in map(_module_file, DEPENDENT_MODULES) if path is not None)


def dependent_files() -> frozenset[str]:
    """The files whose kernels are stamped: ``DEPENDENT_MODULES``' and the followers'."""
    return _dependent_module_files() | _FOLLOWERS


def _numba_locator_classes() -> list:
    """numba's list of cache locators, tried in order for each cached function (the class
    that holds it was renamed in numba 0.62)."""
    from numba.core import caching

    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    return impl._locator_classes


class SourcesStampLocator:
    """The locator numba would pick for a dependent kernel, with ``sources_stamp()`` added to
    the source stamp numba checks the kernel's cache index against."""

    def __init__(self, inner: Any):
        self._inner = inner

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> SourcesStampLocator | None:
        if os.path.realpath(py_file) not in dependent_files():
            return None  # numba's own locators handle it
        for other in _numba_locator_classes():
            if other is not cls:
                inner = other.from_function(py_func, py_file)
                if inner is not None:
                    return cls(inner)
        return None

    def get_source_stamp(self) -> Any:
        return (self._inner.get_source_stamp(), sources_stamp())

    def get_cache_path(self) -> str:
        return self._inner.get_cache_path()

    def get_disambiguator(self) -> str:
        return self._inner.get_disambiguator()

    def ensure_cache_path(self) -> None:
        self._inner.ensure_cache_path()

    def __getattr__(self, name: str) -> Any:  # anything else numba asks of a locator
        if name == "_inner":  # not set yet (a copy being built): no recursion
            raise AttributeError(name)
        return getattr(self._inner, name)


def follow_sources(follower: str | None = None) -> None:
    """Stamp the cache entries of the dependent kernels defined from now on (idempotent);
    ``follower`` (a module's ``__file__``): that module's kernels too."""
    if follower is not None:
        _FOLLOWERS.add(os.path.realpath(follower))
    classes = _numba_locator_classes()
    if SourcesStampLocator not in classes:
        classes.insert(0, SourcesStampLocator)
