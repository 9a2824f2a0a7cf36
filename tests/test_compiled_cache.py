"""Compiled code follows the sources it was built from.

numba's cache checks only the file that defines a kernel, not the files of the kernels it
calls, so a cached search would keep a game's old rules after the game changes. These tests
edit a copy of the package and run it in new processes, as a user editing a game would.
"""

from __future__ import annotations

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# A uniform-evaluator search of the tic-tac-toe opening position (compiled end to end:
# loop.run_compiled): every legal cell gets visits.
SEARCH_SCRIPT = """
import numpy as np
from zeroplay.games import TICTACTOE
from zeroplay.search.config import SearchConfig
from zeroplay.search.evaluators import UniformEvaluator
from zeroplay.search.searcher import Searcher
searcher = Searcher(TICTACTOE, UniformEvaluator(), SearchConfig(simulations=45))
searcher.set_root(0, TICTACTOE.initial_state())
print("visits:", *searcher.search(np.arange(1)).visits[0])
"""


def copy_package(destination: Path) -> Path:
    """games/, checkpoints/ and zeroplay/ copied with their compiled caches (when the tests
    have written them here), so that the first run in the copy loads rather than compiles."""
    for package in ("games", "checkpoints", "zeroplay"):
        shutil.copytree(ROOT / package, destination / package)
    return destination


def run_in(tree: Path, code: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(tree), "NUMBA_DEBUG_CACHE": "1"}
    env.pop("NUMBA_CACHE_DIR", None)  # the cache beside the copy's sources, as by default
    return subprocess.run([sys.executable, "-c", code], cwd=tree, env=env,
                          capture_output=True, text=True, timeout=600)


def search_visits(tree: Path) -> tuple[list[int], str]:
    """The root visit counts of ``SEARCH_SCRIPT`` run in ``tree``, and numba's cache log."""
    result = run_in(tree, SEARCH_SCRIPT)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    visits = [line for line in lines if line.startswith("visits:")]
    assert len(visits) == 1, result.stdout
    return [int(v) for v in visits[0].split()[1:]], result.stdout


def cache_files(tree: Path) -> list[str]:
    return sorted(str(p.relative_to(tree)) for p in tree.rglob("__pycache__/*.nb[ic]"))


def test_the_search_follows_an_edited_rule(tmp_path):
    tree = copy_package(tmp_path)
    visits, _ = search_visits(tree)  # writes (or loads) the compiled search in the copy
    assert sum(visits) == 45 and all(v > 0 for v in visits)
    # The centre is never legal: an edit to one game's file alone (not to the search's).
    rules = tree / "games" / "tictactoe.py"
    text = rules.read_text()
    edits = {"        legal = ((occupied >> cell) & 1) == 0\n":
             "        legal = ((occupied >> cell) & 1) == 0 and cell != 4\n",
             "    return ((state[OCCUPIED] >> action) & 1) == 0\n":
             "    return ((state[OCCUPIED] >> action) & 1) == 0 and action != 4\n"}
    for old, new in edits.items():
        assert text.count(old) == 1, old
        text = text.replace(old, new)
    rules.write_text(text)
    visits, log = search_visits(tree)
    assert visits[4] == 0, f"the search still plays the old rule: visits {visits}"
    assert sum(visits) == 45 and all(v > 0 for i, v in enumerate(visits) if i != 4)
    files = cache_files(tree)
    # Nothing changed since: the next process loads the search and compiles nothing, and
    # the cache does not grow.
    again, log = search_visits(tree)
    assert again == visits
    assert "data saved" not in log, log
    assert any("data loaded" in line and "loop.run_compiled" in line
               for line in log.splitlines()), log
    assert cache_files(tree) == files


def test_a_game_missing_from_the_dispatch_is_one_line(tmp_path):
    # A new user's step: a game file and its registry line, without regenerating dispatch.
    tree = copy_package(tmp_path)
    text = (tree / "games" / "tictactoe.py").read_text()
    assert text.count("GAME_ID = 0\n") == 1 and text.count('name="tictactoe",') == 1
    text = text.replace("GAME_ID = 0\n", "GAME_ID = 9\n")
    (tree / "games" / "tictactoe2.py").write_text(
        text.replace('name="tictactoe",', 'name="tictactoe2",'))
    registry = tree / "games" / "registry.py"
    old = '"othello6")'
    assert registry.read_text().count(old) == 1
    new = '"othello6", "tictactoe2")'
    registry.write_text(registry.read_text().replace(old, new))
    result = subprocess.run(
        [sys.executable, "-m", "zeroplay", "arena", "random", "mcts:10", "--game", "tictactoe2",
         "--games", "2"], cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)},
        capture_output=True, text=True, timeout=300)
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        "zeroplay arena: error: games/dispatch.py has no rules for tictactoe2 (games/registry.py "
        "lists tictactoe, connect4, othello6, tictactoe2): run python -m "
        "zeroplay.games.make_dispatch"]


def project_imports(path: Path) -> set[str]:
    """The modules of games/ and zeroplay/ that the file at ``path`` imports."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            for alias in node.names:
                name = f"{node.module}.{alias.name}"
                is_module = (ROOT / (name.replace(".", "/") + ".py")).exists()
                found.add(name if is_module else node.module)
    return {name for name in found if name.split(".")[0] in ("games", "zeroplay")}


def defines_cached_kernels(path: Path) -> bool:
    """Whether the file at ``path`` defines a function decorated ``@njit(cache=True, ...)``."""
    return any(isinstance(node, ast.FunctionDef) and any(
        isinstance(d, ast.Call) and getattr(d.func, "id", None) == "njit"
        and any(k.arg == "cache" and getattr(k.value, "value", None) is True for k in d.keywords)
        for d in node.decorator_list) for node in ast.walk(ast.parse(path.read_text())))


def test_every_kernel_that_calls_game_rules_follows_their_sources():
    from zeroplay.games.compiled_cache import DEPENDENT_MODULES, SOURCE_MODULES, stamped_files
    from zeroplay.games.registry import GAME_MODULES

    kernel_modules = {
        ".".join(path.relative_to(ROOT).with_suffix("").parts): path
        for package in ("games", "zeroplay") for path in (ROOT / package).rglob("*.py")
        if defines_cached_kernels(path)}
    sources = {*SOURCE_MODULES, *(f"zeroplay.games.{game}" for game in GAME_MODULES)}
    for name, path in kernel_modules.items():
        imports = project_imports(path)
        if name == "zeroplay.games.dispatch" or imports & set(DEPENDENT_MODULES):
            assert name in DEPENDENT_MODULES, f"{name} calls game rules: list it"
        if name in DEPENDENT_MODULES:  # what its kernels are built from is stamped
            built_from = {m for m in imports if m in kernel_modules or m == "zeroplay.games.base"}
            assert built_from <= sources, f"{name} uses {built_from - sources}: stamp them"
    assert {Path(p).name for p in stamped_files()} >= {"tictactoe.py", "dispatch.py", "loop.py"}


def follows_sources(path: Path) -> bool:
    """Whether the file at ``path`` calls ``compiled_cache.follow_sources(__file__)`` at its
    top (before its kernels are defined, as the stamp must be in place by then)."""
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.FunctionDef):
            return False
        call = node.value if isinstance(node, ast.Expr) else None
        if (isinstance(call, ast.Call) and getattr(call.func, "attr", None) == "follow_sources"
                and [getattr(a, "id", None) for a in call.args] == ["__file__"]):
            return True
    return False


def test_kernels_that_inline_another_games_module_follow_its_source():
    # numba's own stamp covers only the defining file: a solver or opponent whose kernels
    # inline a game's kernels or board constants (othello6_solver: othello6's move
    # generator; connect4_solver: connect4_board's geometry) would keep the old ones.
    from zeroplay.games.compiled_cache import DEPENDENT_MODULES, dependent_files

    followers = []
    for path in sorted((ROOT / "games").glob("*.py")):
        name = f"zeroplay.games.{path.stem}"
        # The imports at its top (a function's lazy import inlines nothing).
        top_imports = {node.module for node in ast.parse(path.read_text()).body
                       if isinstance(node, ast.ImportFrom) and node.module}
        neighbours = {m for m in top_imports if m.startswith("zeroplay.games.")} - {
            "zeroplay.games.base", "zeroplay.games.make_dispatch"}
        if defines_cached_kernels(path) and neighbours and name not in DEPENDENT_MODULES:
            assert follows_sources(path), (
                f"{path.name} inlines {sorted(neighbours)} into cached kernels: call "
                "compiled_cache.follow_sources(__file__) before defining them")
            followers.append(path)
    assert {p.name for p in followers} >= {"othello6_solver.py", "othello6_classical.py"}
    import zeroplay.games.othello6_solver  # noqa: F401  (registers itself on import)

    assert os.path.realpath(ROOT / "games" / "othello6_solver.py") in dependent_files()
