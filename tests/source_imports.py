"""Every import in the project's source, read with ``ast`` (nothing is imported): the modules
each file names and the names it takes from them. The layering and private-import tests read it."""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# Where each installed package's source lives in the checkout (pyproject's package-dir).
SOURCE_FOLDERS = {"zeroplay": ROOT / "zeroplay", "zeroplay.games": ROOT / "games",
                  "zeroplay.checkpoints": ROOT / "checkpoints"}


@dataclass(frozen=True)
class Import:
    source: str  # the importing module, e.g. "zeroplay.learn.run"
    line: int
    target: str  # the imported module, e.g. "zeroplay.learn.runfolder"
    name: str | None  # the name taken from it (``from target import name``), else None


def module_files() -> dict[str, Path]:
    """Every Python module of the installed package, by dotted name."""
    modules: dict[str, Path] = {}
    for package, folder in SOURCE_FOLDERS.items():
        for path in sorted(folder.rglob("*.py")):
            if package == "zeroplay" and path.relative_to(folder).parts[0] in ("games",):
                continue
            parts = list(path.relative_to(folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join([package, *parts])] = path
    return modules


def script_files(folder: str) -> dict[str, Path]:
    """The scripts of a top-level folder (benchmarks/), named ``folder.stem``."""
    return {f"{folder}.{p.stem}": p for p in sorted((ROOT / folder).glob("*.py"))}


def _resolve(module: str, is_package: bool, level: int, target: str | None) -> str:
    if level == 0:
        return target or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join([*base, target] if target else base)


def imports_of(module: str, path: Path) -> list[Import]:
    """The imports in one file, at any depth (a function's lazy import counts too)."""
    tree = ast.parse(path.read_text(), str(path))
    found: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [Import(module, node.lineno, alias.name, None) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, path.name == "__init__.py", node.level, node.module)
            found += [Import(module, node.lineno, target, alias.name) for alias in node.names]
    return found


def project_imports(files: dict[str, Path], modules: set[str]) -> list[Import]:
    """Imports of project modules; ``from package import module`` is read as the module."""
    result = []
    for module, path in files.items():
        for imp in imports_of(module, path):
            if not (imp.target == "zeroplay" or imp.target.startswith("zeroplay.")):
                continue
            if imp.name and f"{imp.target}.{imp.name}" in modules:
                imp = Import(imp.source, imp.line, f"{imp.target}.{imp.name}", None)
            result.append(imp)
    return result
