"""The results tables in README.md and docs/ are generated from the records in docs/results/
(``python -m zeroplay.results``): a table edited by hand, or a record changed without
regenerating the tables, fails here."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from zeroplay.errors import UserError
from zeroplay.records import RECORD_FIELDS, make_record, write_record
from zeroplay.results import TABLES, check_documents, load_records, rewrite_text, table_names

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "docs" / "results"


def copy_tree(tmp_path: Path) -> Path:
    """The documents and records of this checkout, in a scratch folder to break."""
    root = tmp_path / "repo"
    (root / "docs").mkdir(parents=True)
    shutil.copy(ROOT / "README.md", root / "README.md")
    for item in (ROOT / "docs").iterdir():
        target = root / "docs" / item.name
        (shutil.copytree if item.is_dir() else shutil.copy)(item, target)
    return root


def test_every_table_in_the_docs_is_what_the_records_give() -> None:
    assert check_documents(ROOT) == []


def test_the_docs_show_the_tables_the_generator_knows() -> None:
    # Every generator's table is shown somewhere, so no record set is orphaned.
    shown = {name for path in (ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")))
             for name in table_names(path.read_text())}
    assert set(TABLES) <= shown


def test_a_hand_edited_table_fails_the_check(tmp_path: Path) -> None:
    root = copy_tree(tmp_path)
    results_md = root / "docs" / "RESULTS.md"
    text = results_md.read_text()
    start = text.index("<!-- results-table: shipped-strength -->")
    row = text.index("| ", text.index("|---", start))
    edited = text[:row] + text[row:].replace("2.3%", "1.9%", 1)
    assert edited != text
    results_md.write_text(edited)
    assert check_documents(root) == [("docs/RESULTS.md", "shipped-strength")]
    # The command says so and exits 1; without --check it rewrites the table back.
    command = [sys.executable, "-m", "zeroplay.results", "--root", str(root)]
    checked = subprocess.run([*command, "--check"], capture_output=True, text=True)
    assert checked.returncode == 1
    assert "docs/RESULTS.md: shipped-strength" in checked.stdout
    assert subprocess.run(command, capture_output=True, text=True).returncode == 0
    assert results_md.read_text() == text
    assert check_documents(root) == []


def test_a_changed_record_fails_the_check(tmp_path: Path) -> None:
    root = copy_tree(tmp_path)
    path = root / "docs" / "results" / "shipped_strength.json"
    data = json.loads(path.read_text())
    data["records"][0]["figures"]["sets"]["Test_L1_R3"]["mistakes"] += 1
    path.write_text(json.dumps(data))
    assert ("docs/RESULTS.md", "shipped-strength") in check_documents(root)


def test_every_record_has_the_schema_and_names_its_experiment() -> None:
    records = load_records(RESULTS)
    assert records, "no records in docs/results"
    experiments = {path.stem for path in (ROOT / "docs" / "experiments").glob("*.toml")}
    for experiment, items in records.items():
        assert experiment in experiments, f"{experiment} has no docs/experiments/ file"
        for record in items:
            assert set(RECORD_FIELDS) <= set(record), record
            assert record["experiment"] == experiment


def test_unknown_or_unclosed_markers_are_one_line_errors() -> None:
    records = load_records(RESULTS)
    with pytest.raises(UserError, match="no-such-table"):
        rewrite_text("<!-- results-table: no-such-table -->\n<!-- /results-table -->\n",
                     records)
    with pytest.raises(UserError, match="not closed"):
        rewrite_text("<!-- results-table: shipped-strength -->\n| a |\n", records)


def test_a_written_record_carries_its_provenance(tmp_path: Path) -> None:
    record = make_record("gating-noise", figures={"mean_score": 0.5},
                         sample={"matches": 2, "games_per_match": 30},
                         command=["benchmarks/gating_noise.py", "--matches", "2"])
    assert set(RECORD_FIELDS) <= set(record)
    assert record["command"] == "benchmarks/gating_noise.py --matches 2"
    assert record["machine"]["cores"] >= 1 and record["machine"]["model"]
    assert len(record["commit"].split("+")[0]) >= 7
    path = tmp_path / "gating_noise.json"
    write_record(path, record)
    write_record(path, record)   # a second run is appended, not written over
    data = json.loads(path.read_text())
    assert data["experiment"] == "gating-noise" and len(data["records"]) == 2
    with pytest.raises(UserError, match="holds"):
        write_record(path, make_record("busy-machine", figures={}, sample={}, command=[]))


def test_the_check_runs_as_a_command() -> None:
    result = subprocess.run([sys.executable, "-m", "zeroplay.results", "--check"],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr
