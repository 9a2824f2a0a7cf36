"""Nothing in ``zeroplay/`` names a game: a game owns everything about itself (``games/``),
so a new game needs no edit elsewhere. The package's source is walked as code (comments and
docstrings, where a game may stand as an example, are not code): no identifier may name a
registered game, no comparison may branch on one, and no string may name one, but in the few
places listed below, which spell the command line's defaults or name recorded experiments."""

from __future__ import annotations

import ast
import re
from pathlib import Path

from zeroplay.games import GAMES

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "zeroplay"

# Where a game may be named in a string (these strings only; None: any), and why.
# Branches on a game are never allowed.
STRINGS_ALLOWED: dict[str, tuple[frozenset[str] | None, str]] = {
    "zeroplay/cli/main.py": (None, "help texts: the built-in games as examples, the defaults"),
    "zeroplay/cli/serve.py": (frozenset({"connect4"}), "--game's default (the page's board)"),
    "zeroplay/cli/bench.py": (frozenset({"connect4"}),
                              "the game self-play is measured on (SELFPLAY_GAME; record keys)"),
    "zeroplay/cli/configdoc.py": (None, "docs/CONFIG.md's text: the game the policy-gradient "
                                        "defaults are shown for, benchmark scripts' names"),
    "zeroplay/evaluate/results.py": (None, "names of recorded experiments (docs/results)"),
}
IDENTIFIERS_ALLOWED = {
    "zeroplay/evaluate/results.py": "its table functions are named after the experiments",
}


def _game_words() -> tuple[set[str], set[str]]:
    """Each registered game's name (as identifiers spell it) and its title (as prose does)."""
    names = {game.name.lower() for game in GAMES.values()}
    titles = {game.title.lower() for game in GAMES.values()} - names
    return names, titles


def _docstrings(tree: ast.AST) -> set[int]:
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant) \
                    and isinstance(body[0].value.value, str):
                found.add(id(body[0].value))
    return found


def _identifiers(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Name):
        return [node.id]
    if isinstance(node, ast.Attribute):
        return [node.attr]
    if isinstance(node, ast.alias):
        return [node.name, node.asname or ""]
    if isinstance(node, ast.ImportFrom):
        return [node.module or ""]
    if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
        return [node.name]
    if isinstance(node, ast.arg):
        return [node.arg]
    if isinstance(node, ast.keyword):
        return [node.arg or ""]
    return []


def _names_a_game(text: str, names: set[str], titles: set[str]) -> str | None:
    lowered = text.lower()
    words = set(re.split(r"[^a-z0-9]+", lowered))
    return next((name for name in names if name in words), None) or next(
        (title for title in titles if title in lowered), None)


def _allowed(relative: str, text: str) -> bool:
    strings, _why = STRINGS_ALLOWED.get(relative, (frozenset(), ""))
    return strings is None or text in strings


def game_names_in(path: Path) -> list[str]:
    """Where the module at ``path`` names a game outside its comments and docstrings."""
    names, titles = _game_words()
    relative = path.relative_to(ROOT).as_posix()
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=relative)
    docstrings = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        line = getattr(node, "lineno", 0)
        identifiers = [] if relative in IDENTIFIERS_ALLOWED else _identifiers(node)
        for identifier in identifiers:
            if any(name in identifier.lower() for name in names):
                found.append(f"{relative}:{line}: identifier {identifier}")
        if isinstance(node, ast.Compare):
            for side in (node.left, *node.comparators):
                if isinstance(side, ast.Constant) and isinstance(side.value, str) \
                        and _names_a_game(side.value, names, titles):
                    found.append(f"{relative}:{line}: a branch on {side.value!r}")
        if isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and id(node) not in docstrings and not _allowed(relative, node.value):
            word = _names_a_game(node.value, names, titles)
            if word:
                found.append(f"{relative}:{line}: string naming {word}: {node.value[:60]!r}")
    return found


def test_nothing_in_the_package_names_a_game():
    found = [hit for path in sorted(PACKAGE.rglob("*.py")) for hit in game_names_in(path)]
    assert not found, "games named outside games/:\n" + "\n".join(found)


def test_the_walk_finds_a_game_named_in_code(tmp_path, monkeypatch):
    monkeypatch.setattr("test_no_game_names.ROOT", tmp_path)
    module = tmp_path / "zeroplay" / "module.py"
    module.parent.mkdir()
    game = next(iter(GAMES.values()))
    module.write_text(f'"""Mentions {game.name} in a docstring: allowed."""\n'
                      f"# and {game.name} in a comment\n"
                      f"def f(game):\n"
                      f'    """{game.title}: allowed here too."""\n'
                      f'    if game.name == "{game.name}":\n'
                      f"        return 1\n"
                      f"    return {game.name.upper()}_SETTING, \"{game.title}\"\n")
    found = game_names_in(module)
    assert [hit.split(": ", 1)[1].split(":")[0] for hit in found] == [
        f"a branch on '{game.name}'", f"string naming {game.name}",
        f"identifier {game.name.upper()}_SETTING", f"string naming {game.title.lower()}"], found
