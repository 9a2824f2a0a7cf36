"""No module reaches into another's private names: ``from m import _helper`` and
``m._helper`` (for a project module ``m``) are refused in the package, benchmarks/ and tests/. A
helper two modules share is public, with a docstring, in the lower of the two. The tests
keep the same rule."""

from __future__ import annotations

import ast
from pathlib import Path

from source_imports import module_files, project_imports, script_files


def is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def private_uses(files: dict[str, Path]) -> list[str]:
    modules = set(module_files())
    found = []
    for imp in project_imports(files, modules):
        if imp.name and is_private(imp.name) and imp.target != imp.source:
            found.append(f"{imp.source}:{imp.line} imports {imp.target}.{imp.name}")
    for module, path in files.items():
        tree = ast.parse(path.read_text(), str(path))
        aliases = {}  # local name -> project module
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name.startswith("zeroplay") and alias.asname:
                        aliases[alias.asname] = alias.name
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for alias in node.names:
                    if f"{node.module}.{alias.name}" in modules:
                        aliases[alias.asname or alias.name] = f"{node.module}.{alias.name}"
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and is_private(node.attr)
                    and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and aliases[node.value.id] != module):
                found.append(f"{module}:{node.lineno} uses "
                             f"{aliases[node.value.id]}.{node.attr}")
    return found


def test_the_package_uses_no_other_modules_private_names():
    assert private_uses(module_files()) == []


def test_benchmarks_use_no_private_names():
    assert private_uses(script_files("benchmarks")) == []


def test_tests_use_no_private_names():
    # Tests go through the same doors as users and the rest of the code.
    assert private_uses(script_files("tests")) == []


def test_the_check_sees_both_forms(tmp_path):
    source = tmp_path / "probe.py"
    source.write_text("from zeroplay.learn.runfolder import _flat, reached\n"
                      "from zeroplay.learn import runfolder\n"
                      "runfolder._flat({})\nrunfolder.reached('x', 1)\n")
    found = private_uses({"probe": source})
    assert found == ["probe:1 imports zeroplay.learn.runfolder._flat",
                     "probe:3 uses zeroplay.learn.runfolder._flat"]
