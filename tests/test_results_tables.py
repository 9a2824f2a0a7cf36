"""The results tables in README.md and docs/ are generated from the records in docs/results/
(``python -m zeroplay.evaluate.results``): a table edited by hand, or a record changed without
regenerating the tables, fails here."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from zeroplay.evaluate.records import RECORD_FIELDS, make_record, write_record
from zeroplay.evaluate.results import (
    TABLES,
    check_documents,
    load_records,
    rewrite_text,
    table_names,
)
from zeroplay.util.errors import UserError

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
    command = [sys.executable, "-m", "zeroplay.evaluate.results", "--root", str(root)]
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
    result = subprocess.run([sys.executable, "-m", "zeroplay.evaluate.results", "--check"],
                            capture_output=True, text=True, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr


# The benchmarks' --record: what each writes becomes a row of its table. -------------------


def table_of(record: dict) -> str:
    return TABLES[record["experiment"]]({record["experiment"]: [record]})


def test_connect4_strength_records_the_strength_tables_rows() -> None:
    from tests.benchmark_script import load_benchmark

    module = load_benchmark("connect4_strength")
    report = {"agent": "checkpoints/connect4.pt", "sims": None, "seed": 0,
              "rollout_weight": None, "search_options": {}, "range": "unseen-pons", "skip": None,
              "matches": {"mcts:1000": {"games": 100, "wins": 98, "draws": 0, "losses": 2,
                                        "score": 0.98, "independent_games": 100.0}},
              "mistakes": {"Test_L3_R1": {"positions": 200, "mistakes": 0, "mistake_rate": 0.0},
                           "Test_L1_R1": {"positions": 200, "mistakes": 1,
                                          "mistake_rate": 0.005}}}
    record = module.strength_record("shipped-strength", report, games=100, label="shipped")
    assert record["sample"]["positions"] == 400 and record["sample"]["games_per_opponent"] == 100
    table = table_of(record)
    assert "| shipped | unseen-pons: mistake-possible positions 201-400" in table
    assert "| 400 mistake-possible | 1 | 0.25% | 0.044-1.4% |" in table
    assert ("| shipped | unseen-pons, Begin-Easy (Test_L1_R1) | 200 mistake-possible | 1 | 0.5% |"
            in table)
    strength = table_of({**record, "experiment": "network-strength"})
    assert "| shipped | seed 0: 98-0-2 | 1 / 400 (0.25%) |" in strength


def test_connect4_playout_records_the_play_out_tables_rows() -> None:
    from tests.benchmark_script import load_benchmark
    from zeroplay.evaluate.mistakes import solved_positions
    from zeroplay.evaluate.playout import DRAWN, WON, play_out, select_play_out
    from zeroplay.evaluate.results import rate
    from zeroplay.games import TICTACTOE
    from zeroplay.play.agents import RandomAgent

    module = load_benchmark("connect4_playout")
    # Any game's play-out has the same figures: tic-tac-toe's solve at once.
    positions = select_play_out(solved_positions(TICTACTOE), (1, 5), 200)
    result = play_out(RandomAgent(TICTACTOE, seed=2), positions, seed=1)
    figures = module.play_out_figures(result, ["won", "drawn"])
    record = make_record("connect4-playout", {"agent": "random", **figures}, sample={},
                         command=[], label="random")
    table = table_of(record)
    won, drawn = result.outcome(WON), result.outcome(DRAWN)
    assert drawn.losses > 0 and won.kept < 200
    opening, middle = (result.stages(WON)[name] for name in ("opening", "middle"))
    assert opening.positions and middle.positions  # both stages in the row, by name
    assert (f"| random | won (converted) | 200 | {won.kept} | {rate(won.kept, 200)[0]} |"
            in table)
    assert (f"| {won.wins}-{won.draws}-{won.losses} | opening {opening.kept}/"
            f"{opening.positions}, middle {middle.kept}/{middle.positions} | 0 (0) |") in table
    assert f"| random | drawn (held) | 200 | {drawn.kept} |" in table
    only_drawn = module.play_out_figures(result, ["drawn"])
    assert "won (converted)" not in table_of({**record, "figures": only_drawn})


def test_gumbel_vs_puct_records_its_matches() -> None:
    from tests.benchmark_script import load_benchmark

    module = load_benchmark("gumbel_vs_puct")
    rows = [{"gumbel_sims": 32, "puct_sims": 32, "rescale": False, "opening_moves": 3,
             "seconds": 135.0, "games": 200, "wins": 82, "draws": 39, "losses": 79,
             "score": 0.5075, "distinct_games": 200, "independent_games": 200.0}]
    record = module.gumbel_record(rows, label="generation 430", games=200, seed=0)
    assert "| generation 430 | 32 | 32 |  | 3 | 82-39-79 | 0.507 | +5 (-43 to +53) | 200 of 200 |" \
        in table_of(record)


def test_gating_noise_records_the_promotions() -> None:
    from tests.benchmark_script import load_benchmark

    module = load_benchmark("gating_noise")
    record = module.gating_record([0.6, 0.5, 0.55, 0.35], threshold=0.55, games=30,
                                  candidate_sims=160, best_sims=80)
    assert record["figures"]["passed"] == 2
    assert "| 4 of 30 games | 0.500 | 2 of 4 (50.0%) | 0.55 |" in table_of(record)


def test_pg_cartpole_records_episodes_to_200() -> None:
    from tests.benchmark_script import load_benchmark

    module = load_benchmark("pg_cartpole")
    results = {"none": [{"seed": 0, "episodes_to_200": None, "seconds": 1.0},
                        {"seed": 1, "episodes_to_200": 68, "seconds": 1.0}],
               "value": [{"seed": 0, "episodes_to_200": 78, "seconds": 1.0},
                         {"seed": 1, "episodes_to_200": 250, "seconds": 1.0}]}
    record = module.cartpole_record(results, episodes=1000, learning_rate=0.01, seconds=4.0)
    table = table_of(record)
    assert "| none | 1 of 2 | 1,000 | -, 68 | 68 (of the 1) |" in table
    assert "| value | 2 of 2 | 1,000 | 78, 250 | 164 |" in table


def test_actors_throughput_records_its_runs() -> None:
    from tests.benchmark_script import load_benchmark

    module = load_benchmark("actors_throughput")
    result = {"mode": "workers", "wall_seconds": 60.04, "iterations": 40, "games": 12864,
              "made_per_second": 1718.4, "steady_made_per_second": 1650.2,
              "used_per_second": 9366.2, "actor_positions_per_second": 915.3,
              "ground_truth": {"positions": 4520, "mistakes": 0},
              "vs_perfect": {"wins": 0, "draws": 200, "losses": 0}}
    record = module.actors_record([result], game="tictactoe", learner_threads=1, workers=2)
    row = next(line for line in table_of(record).splitlines()
               if line.startswith("| tictactoe, `--workers 2` | "))  # then this machine
    assert row.endswith("| 1 | 60.0 s | 12,864 | 1,718 | 1,650 | 9,366 | 915 | "
                        "0 of 4,520 raw mistakes; 0-200-0 against `perfect` |")


def test_the_steady_rate_leaves_out_the_first_and_last_iterations() -> None:
    from tests.benchmark_script import load_benchmark

    module = load_benchmark("actors_throughput")

    def iteration(positions: int, seconds: float) -> dict:
        return {"selfplay": {"positions": positions}, "seconds": {"total": seconds}}

    metrics = [iteration(100, 100.0), iteration(300, 2.0), iteration(500, 3.0),
               iteration(100, 50.0)]
    assert module.steady_rate(metrics) == 800 / 5.0
    assert module.steady_rate(metrics[:3]) is None


def test_bench_records_its_selfplay_rows() -> None:
    from zeroplay.cli.bench import bench_record

    def selfplay(search="puct", slots=128, games=128, cache=True, precision="bfloat16",
                 rate=187.9):
        return {"games": games, "slots": slots, "mean_batch": 87.04, "simulations": 80,
                "search": search, "network": "shipped connect4.pt",
                "positions_per_second": rate, "precision": precision,
                "cache_hit_rate": 0.734 if cache else None,
                "network_evaluations_per_position": 33.2 if cache else None,
                "failed_expansions": 0}

    report = {"selfplay_connect4": selfplay(), "selfplay_connect4_float32":
              selfplay(precision="float32", rate=49.4),
              "selfplay_connect4_no_cache": selfplay(cache=False, rate=82.5),
              "selfplay_connect4_continuous": selfplay(slots=128, games=256, rate=190.7),
              "selfplay_connect4_gumbel": selfplay(search="gumbel", rate=122.6)}
    table = table_of(bench_record(report, label="shipped"))
    assert "| shipped | PUCT, lock-step, cache, bfloat16 | 87.0 | 73.4% | 33 | 187.9 |" in table
    assert ("| shipped | PUCT, lock-step, no cache, bfloat16 | 87.0 | - | (80 simulations) "
            "| 82.5 |") in table
    assert "| shipped | PUCT, 256 games on 128 continuous slots, cache, bfloat16 |" in table
    assert "| shipped | Gumbel, lock-step, cache, bfloat16 |" in table


def test_a_record_says_how_to_run_its_command_again(monkeypatch: pytest.MonkeyPatch) -> None:
    from zeroplay.evaluate.records import command_line

    script = ROOT / "benchmarks" / "gating_noise.py"
    assert command_line([str(script), "--matches", "2"]) == \
        "python benchmarks/gating_noise.py --matches 2"
    assert command_line([str(ROOT / "zeroplay" / "__main__.py"), "bench"]) == \
        "python -m zeroplay bench"
    assert command_line([str(script), "--opponents", ""]) == \
        "python benchmarks/gating_noise.py --opponents ''"
    monkeypatch.setattr(sys, "argv", [str(script), "--games", "30"])
    from zeroplay.evaluate.records import THREAD_VARIABLES

    for name in THREAD_VARIABLES:  # other tests run the CLI in-process, which sets some
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    record = make_record("gating-noise", figures={}, sample={})
    assert record["command"] == "python benchmarks/gating_noise.py --games 30"
    assert record["environment"] == {"OMP_NUM_THREADS": "1"}


def test_the_tables_compute_what_the_readme_reported() -> None:
    # Rates, intervals and Elo are computed from the recorded counts; these are the
    # README's figures at d1460be for the same counts.
    records = load_records(RESULTS)
    assert "| 28 | 2.3% | 1.6-3.4% |" in TABLES["shipped-strength"](records)
    assert "| 49-19-32 | 0.585 | +60 (-9 to +128) |" in TABLES["head-to-head"](records)
    assert "| 73-44-83 | 0.475 | -17 (-92 to +57) | 82.6 of 200 |" in \
        TABLES["gumbel-vs-puct"](records)
    # CartPole's record was measured again at d8bc10e: the medians, of the seeds that
    # reached 200 steps only, computed from its per-seed episodes
    assert "| 5 of 5 | 1,000 | 87, 87, 150, 86, 95 | 87 |" in TABLES["cartpole"](records)
    assert "| 3 of 5 | 1,000 | 188, 331, -, 147, - | 188 (of the 3) |" in \
        TABLES["cartpole"](records)


def test_connect4_solver_records_its_timings() -> None:
    from tests.benchmark_script import load_benchmark

    module = load_benchmark("connect4_solver")
    score = {"positions": 1000, "mismatches": 0, "mean_s": 15e-6, "pons_mismatches": 0,
             "pons_mean_s": 16e-6, "ratio_of_means": 0.93}
    moves = {"positions": 1000, "mismatches": 0, "mean_s": 26e-6}
    record = module.solver_record({"Test_L3_R1": {"score": score, "moves": moves}},
                                  positions=None, weak=False, table_bits=24)
    assert ("| End-Easy (Test_L3_R1) | 1000 | 15 us / 16 us | 0.93 | 26 us | - | 0 |"
            in table_of(record))


def test_every_experiment_file_names_its_records_and_table() -> None:
    import tomllib

    for path in sorted((ROOT / "docs" / "experiments").glob("*.toml")):
        experiment = tomllib.loads(path.read_text())
        assert experiment["name"] == path.stem
        for key in ("game", "recipe", "budget", "evaluation"):
            assert experiment[key], f"{path.name}: {key} is empty"
        assert experiment["commands"], f"{path.name}: no commands"
        assert (ROOT / experiment["records"]).exists(), f"{path.name}: no {experiment['records']}"
        assert experiment["table"] in TABLES
