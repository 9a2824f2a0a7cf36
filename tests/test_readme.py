"""The README works as written: it stays a short guide, every shell command in it parses,
the quick ones run and say what the README says they do, its Python example runs in a fresh
folder, and every relative link in it and in docs/ points at a file that exists.

Which README commands run here (the rule; ``classify`` applies it, and a command that no rule
covers fails the test, so a new one must be sorted):

* run: ``zeroplay play`` (fed ``quit`` on stdin), ``zeroplay eval`` of tic-tac-toe (a
  fraction of a second of work), ``zeroplay ... --help``;
* parsed only: installs (they download), training and the test suite itself (minutes), and
  commands on a run folder the reader has made first (``runs/...``).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
MAX_LINES = 250
SKIPPED = [  # (pattern, why the test does not run it)
    (r"\bpip install\b", "an install: it downloads packages"),
    (r"^python3 -m venv\b", "an install: it makes an environment and downloads packages"),
    (r"\bpytest\b", "the test suite itself"),
    (r"^zeroplay selfplay\b", "training: a minute or more"),
    (r"\bruns/", "needs a run folder that the reader makes first"),
]
RUN = [r"^zeroplay play\b", r"^zeroplay eval \S+ --game tictactoe\b", r"^zeroplay .*--help$"]


def fenced_blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```", text, flags=re.S | re.M)


def commands(block: str) -> list[str]:
    """The block's commands: continuation lines joined, comments and blank lines dropped; of
    a transcript (lines of ``$ command`` and what it printed), the commands."""
    if block.lstrip().startswith("$ "):
        return [line[2:].strip() for line in block.splitlines() if line.startswith("$ ")]
    joined = re.sub(r"\\\n\s*", " ", block)
    out = []
    for line in joined.splitlines():
        line = re.sub(r"\s+#.*$", "", line).strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


def classify(command: str) -> str | None:
    """None to run ``command``; otherwise why it is only parsed. ``ValueError`` when no rule
    covers it."""
    for pattern, reason in SKIPPED:
        if re.search(pattern, command):
            return reason
    if any(re.search(pattern, command) for pattern in RUN):
        return None
    raise ValueError(f"README command {command!r}: no rule says whether to run it "
                     "(tests/test_readme.py: SKIPPED or RUN)")


def readme_commands() -> list[str]:
    return [c for block in fenced_blocks(README.read_text(), "sh") for c in commands(block)]


def run_readme_command(command: str, cwd: Path) -> subprocess.CompletedProcess:
    """``command`` through bash, with ``zeroplay`` this interpreter's ``python -m zeroplay``
    (this tree's, not whatever is installed) and ``quit`` on stdin."""
    script = f'zeroplay() {{ "{sys.executable}" -m zeroplay "$@"; }}\n{command}\n'
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "OMP_NUM_THREADS": "1"}
    return subprocess.run(["bash", "-c", script], cwd=cwd, input="quit\n", text=True,
                          capture_output=True, timeout=600, env=env)


def test_the_readme_is_a_short_guide():
    lines = README.read_text().splitlines()
    assert len(lines) <= MAX_LINES, f"README.md has {len(lines)} lines; at most {MAX_LINES}"


def test_the_readme_test_command_is_the_one_ci_runs():
    # .ci/run runs "exactly the README's test command": a sh block under a Tests heading.
    text = README.read_text()
    section = re.search(r"^## Tests\n(.*?)(?=^## |\Z)", text, flags=re.S | re.M)
    assert section, "README.md has no '## Tests' section"
    assert fenced_blocks(section.group(1), "sh")[0] == "python -m pytest -q\n"


def test_every_readme_shell_command_parses_and_is_sorted():
    found = readme_commands()
    assert found, "no ```sh blocks in README.md"
    for command in found:
        parsed = subprocess.run(["bash", "-n"], input=command, text=True, capture_output=True)
        assert parsed.returncode == 0, f"{command!r}: {parsed.stderr}"
    for command in found:
        classify(command)  # raises for a command no rule covers


def quick_commands() -> list[str]:
    quick = []
    for command in readme_commands():
        try:
            if classify(command) is None:
                quick.append(command)
        except ValueError:
            pass  # an unsorted command fails test_every_readme_shell_command_parses_...
    return quick


QUICK = quick_commands()


@pytest.mark.parametrize("command", QUICK)
def test_the_quick_readme_commands_run(command):
    done = run_readme_command(command, ROOT)
    assert done.returncode == 0, f"{command}: {done.stderr[-2000:]}"
    assert "Traceback" not in done.stderr
    if command.startswith("zeroplay play"):
        assert "the engine is" in done.stdout and done.stdout.rstrip().endswith("bye")


def eval_transcripts(text: str) -> list[tuple[str, str]]:
    """(command, its overall line) of each tic-tac-toe ``$ zeroplay eval`` transcript."""
    found = []
    for block in fenced_blocks(text, "sh"):
        lines = block.splitlines()
        if lines and lines[0].startswith("$ zeroplay eval") and "--game tictactoe" in lines[0]:
            overall = next(line for line in lines if line.startswith("overall"))
            found.append((lines[0][2:], overall))
    return found


def overall_line(command: str) -> str:
    done = run_readme_command(command, ROOT)
    assert done.returncode == 0, done.stderr[-2000:]
    return next(line for line in done.stdout.splitlines() if line.startswith("overall"))


def test_the_eval_transcripts_show_what_eval_prints():
    # A newcomer found the README's tic-tac-toe eval showing 9 mistakes where the text said
    # 0: every shown transcript is run again and its totals compared.
    shown = [t for path in markdown_files() for t in eval_transcripts(path.read_text())]
    assert shown, "no tic-tac-toe eval transcript in README.md or docs/"
    for command, overall in shown:
        assert overall_line(command).split() == overall.split(), command


def test_the_readme_quotes_what_its_eval_command_prints():
    quoted = re.search(r"prints, among its lines, `(overall[^`]*)`", README.read_text())
    assert quoted, "the README no longer quotes the eval command's overall line"
    command = next(c for c in readme_commands() if c.startswith("zeroplay eval checkpoints/"))
    assert overall_line(command).startswith(quoted.group(1))


def test_the_python_example_runs_as_written_in_a_fresh_folder(tmp_path):
    blocks = [b for b in fenced_blocks(README.read_text(), "python") if "import zeroplay" in b]
    assert len(blocks) == 1, "README.md should have one example of the zeroplay API"
    (tmp_path / "example.py").write_text(blocks[0])
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    done = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, text=True,
                          capture_output=True, timeout=600, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    best, value = done.stdout.splitlines()[0].split()
    assert best in {str(cell) for cell in range(1, 10)} and -1 <= float(value) <= 1
    wins, draws, losses = (int(n) for n in done.stdout.splitlines()[1].split()[:3])
    assert wins + draws + losses == 10


def markdown_files() -> list[Path]:
    return [README, *sorted((ROOT / "docs").rglob("*.md"))]


def test_every_relative_link_points_at_a_file():
    broken = []
    for path in markdown_files():
        for target in re.findall(r"\]\(([^)\s]+)\)", path.read_text()):
            if re.match(r"[a-z]+:", target) or target.startswith("#"):
                continue  # a web address or a place in the same file
            resolved = (path.parent / target.split("#", 1)[0]).resolve()
            if not resolved.exists():
                broken.append(f"{path.relative_to(ROOT)}: {target}")
    assert broken == []


def test_the_docs_shell_blocks_parse():
    for path in markdown_files()[1:]:
        for block in fenced_blocks(path.read_text(), "sh"):
            if block.lstrip().startswith("$ "):
                continue  # a transcript: a command and what it printed
            parsed = subprocess.run(["bash", "-n"], input=block, text=True,
                                    capture_output=True)
            assert parsed.returncode == 0, f"{path.name}: {block!r}: {parsed.stderr}"
