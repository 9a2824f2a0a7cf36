"""The docs' results tables, made from the records in docs/results/ (docs/results/README.md).

    python -m zeroplay.evaluate.results  # rewrite every table in README.md and docs/**/*.md
    python -m zeroplay.evaluate.results --check    # exit 1, listing the tables that differ

A table lives between ``<!-- results-table: NAME -->`` and ``<!-- /results-table -->``, each
on a line of its own;
``TABLES[NAME]`` makes it from the records (``docs/results/*.json``, by experiment). Rates,
intervals, scores, Elo and medians are computed here from the recorded counts, so a table
cannot disagree with its records.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

from zeroplay.evaluate.records import REPOSITORY, read_records
from zeroplay.play.arena import match_result
from zeroplay.util.errors import UserError
from zeroplay.util.stats import wilson_interval

Records = dict[str, list[dict]]

# Markers count only on lines of their own, so that prose can quote them.
OPEN = re.compile(r"^<!-- results-table: ([A-Za-z0-9_-]+) -->[ \t]*$", re.MULTILINE)
CLOSE = "<!-- /results-table -->"
CLOSE_LINE = re.compile(r"^<!-- /results-table -->[ \t]*$", re.MULTILINE)

PONS_SETS = {"Test_L3_R1": "End-Easy", "Test_L2_R1": "Middle-Easy",
             "Test_L2_R2": "Middle-Medium", "Test_L1_R1": "Begin-Easy",
             "Test_L1_R2": "Begin-Medium", "Test_L1_R3": "Begin-Hard"}


def load_records(folder: Path) -> Records:
    """Every record file in FOLDER, by experiment name."""
    records: Records = {}
    for path in sorted(Path(folder).glob("*.json")):
        data = read_records(path)
        records.setdefault(data["experiment"], []).extend(data["records"])
    return records


# Formatting ----------------------------------------------------------------------------


def markdown(header: Iterable[str], rows: Iterable[Iterable[object]]) -> str:
    header = list(header)
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join("" if cell is None else str(cell) for cell in row) + " |"
              for row in rows]
    return "\n".join(lines)


def percent(fraction: float) -> str:
    value = 100.0 * fraction
    if value == 0.0:
        return "0.0"
    return f"{value:.2g}" if value < 1.0 else f"{value:.1f}"


def rate(mistakes: int, positions: int) -> tuple[str, str]:
    """The rate and its Wilson 95% interval, in percent."""
    low, high = wilson_interval(mistakes, positions)
    return f"{percent(mistakes / positions)}%", f"{percent(low)}-{percent(high)}%"


def counted_rate(mistakes: int, positions: int) -> str:
    """'N (rate, interval)': a count with its rate and Wilson 95% interval, in percent."""
    share, interval = rate(mistakes, positions)
    return f"{mistakes} ({share}, {interval})"


def paired(sets: dict, name: str, network: str, reference: str) -> str:
    """An ablation's cell for NETWORK on set NAME against REFERENCE: the positions only the
    reference erred in / only this network did, with McNemar's p."""
    if network == reference:
        return "reference"
    pair = sets[name]["pairs"][network]
    return f"{pair['only_reference']} / {pair['only_this']}, p = {pair['p']:.2g}"


def count(value: int) -> str:
    return f"{value:,}"


def wdl(result: dict) -> str:
    return f"{result['wins']}-{result['draws']}-{result['losses']}"


def signed(elo: float | None) -> str:
    return "-" if elo is None else f"{elo:+.0f}"


def match_cells(result: dict) -> tuple[str, str, str]:
    """W-D-L, score and Elo with its 95% interval, over ``independent_games`` when the
    record counts repeated games (``zeroplay arena``'s Kish count)."""
    match = match_result(result["wins"], result["draws"], result["losses"],
                         independent_games=result.get("independent_games"))
    if match.elo is None:
        return wdl(result), f"{match.score:.3f}", "-"
    if result.get("repeated_games") and "independent_games" not in result:
        # Games repeated and nobody counted how often: an interval over every game would
        # claim more samples than the match had, so none is given.
        return wdl(result), f"{match.score:.3f}", f"{signed(match.elo)} (repeats not counted)"
    return (wdl(result), f"{match.score:.3f}",
            f"{signed(match.elo)} ({signed(match.elo_low)} to {signed(match.elo_high)})")


def seconds(value: float) -> str:
    if value < 1e-3:
        return f"{value * 1e6:.3g} us"
    if value < 1.0:
        return f"{value * 1e3:.3g} ms"
    return f"{value:.3g} s"


def score_interval(result: dict) -> tuple[int, float, float, float, float]:
    """A match's games, independent games, score and the score's Wilson 95% interval over
    the independent games (every game where the record does not count them)."""
    games = result["wins"] + result["draws"] + result["losses"]
    independent = result.get("independent_games") or games
    score = (result["wins"] + 0.5 * result["draws"]) / games
    low, high = wilson_interval(score * independent, independent)
    return games, independent, score, low, high


def machine_name(record: dict) -> str:
    """The record's machine without its parenthesised details, for a table cell."""
    return record["machine"]["model"].split(" (")[0]


def provenance(record: dict) -> str:
    """Commit and date, for a table's last column."""
    return f"{record['commit'][:7]}, {record['date'][:10]}"


# Tables --------------------------------------------------------------------------------


def shipped_strength(records: Records) -> str:
    """Mistakes of the shipped Connect Four network on Pons' positions: the tune and
    certify ranges, the agent at its defaults and the raw network, overall and by set."""
    rows = []
    for record in records["shipped-strength"]:
        figures = record["figures"]
        sets = figures["sets"]
        mistakes = sum(item["mistakes"] for item in sets.values())
        positions = sum(item["positions"] for item in sets.values())
        described = figures["range"] + (f": {figures['range_meaning']}"
                                         if figures.get("range_meaning") else "")
        rows.append((record["label"], described, f"{count(positions)} mistake-possible",
                     mistakes, *rate(mistakes, positions)))
        for name, item in sets.items():
            rows.append((record["label"], f"{figures['range']}, {PONS_SETS[name]} ({name})",
                         f"{count(item['positions'])} mistake-possible", item["mistakes"],
                         *rate(item["mistakes"], item["positions"])))
    return markdown(("agent", "set", "denominator", "mistakes", "rate", "interval (95%)"),
                    rows)


def shipped_summary(records: Records) -> str:
    """The README's short form of ``shipped_strength``: one row per agent and range."""
    rows = []
    for record in records["shipped-strength"]:
        figures = record["figures"]
        sets = figures["sets"].values()
        mistakes = sum(item["mistakes"] for item in sets)
        positions = sum(item["positions"] for item in sets)
        found, interval = rate(mistakes, positions)
        rows.append((record["label"], f"`{figures['range']}`",
                     f"{mistakes} of {count(positions)}", f"{found} ({interval})"))
    return markdown(("`connect4.pt`", "positions (mistake-possible)", "mistakes",
                     "rate (95%)"), rows)


def network_strength(records: Records) -> str:
    """Each shipped Connect Four network: matches against mcts:1000 and Pons mistakes."""
    rows = []
    for record in records["network-strength"]:
        figures = record["figures"]
        matches = figures.get("against_mcts1000")
        if matches is None:  # as connect4_strength.py records it: one seed's matches
            found = figures.get("matches", {}).get("mcts:1000")
            matches = [] if found is None else [{"seed": record["sample"]["seed"], **found}]
        pons = {"pons_agent": figures.get("pons_agent"), "pons_raw": figures.get("pons_raw")}
        if pons["pons_agent"] is None and figures.get("sets"):
            pons["pons_agent"] = {
                "mistakes": sum(item["mistakes"] for item in figures["sets"].values()),
                "positions": sum(item["positions"] for item in figures["sets"].values())}
        against = "; ".join(f"seed {match['seed']}: {wdl(match)}" for match in matches)
        if len(matches) > 1:
            wins = sum(match["wins"] for match in matches)
            games = sum(match["wins"] + match["draws"] + match["losses"] for match in matches)
            against += f" ({wins} wins in {games})"
        cells = []
        for key in ("pons_agent", "pons_raw"):
            item = pons[key]
            cells.append("" if item is None else
                         f"{item['mistakes']} / {count(item['positions'])} "
                         f"({rate(item['mistakes'], item['positions'])[0]})")
        rows.append((record["label"], against, *cells))
    return markdown(("agent (Connect Four)", "against `mcts:1000`, 100 games a seed",
                     "Pons, agent: first 200 mistake-possible positions of each set",
                     "Pons, raw network: first 200 positions of each set, all counted"), rows)


def gumbel_vs_puct(records: Records) -> str:
    """Gumbel root search against PUCT with the same network."""
    rows = []
    for record in records["gumbel-vs-puct"]:
        for match in record["figures"]["matches"]:
            games = match["wins"] + match["draws"] + match["losses"]
            independent = (f"{match['independent_games']:g} of {games}"
                           if "independent_games" in match else f"not counted, of {games}")
            rows.append((record["label"], match["gumbel_sims"], match["puct_sims"],
                         match.get("setting", ""), record["sample"]["opening_moves"],
                         *match_cells(match), independent))
    return markdown(("network", "Gumbel sims", "PUCT sims", "setting", "opening moves",
                     "Gumbel W-D-L", "score", "Elo (95%)", "independent games"), rows)


def bench(records: Records) -> str:
    """``zeroplay bench``'s self-play part."""
    rows = []
    for record in records["bench"]:
        for row in record["figures"]["selfplay"]:
            hits = row.get("cache_hit_rate")
            rows.append((record["label"], row["self_play"], f"{row['mean_batch']:.1f}",
                         "-" if hits is None else f"{100 * hits:.1f}%",
                         row.get("evaluations_per_position", "-"),
                         f"{row['positions_per_second']:.1f}", provenance(record)))
    return markdown(("network", "self-play", "mean network batch", "cache hits",
                     "network evaluations a position", "positions a second", "commit, date"),
                    rows)


def solver_speed(records: Records) -> str:
    """The project's Connect Four solver against Pons' own, mean time a position."""

    def pair(times: list | None) -> str:
        if times is None:
            return "-"
        ours, his = times
        return seconds(ours) if his is None else f"{seconds(ours)} / {seconds(his)}"

    def ratio(value: float | None) -> str:
        return "-" if value is None else f"{value:.2f}"

    rows = [(f"{PONS_SETS[row['set']]} ({row['set']})", row["positions"],
             pair(row["score_seconds"]), ratio(row["score_ratio"]),
             pair(row["all_moves_seconds"]), ratio(row["all_moves_ratio"]), row["mismatches"])
            for record in records["solver-speed"] for row in record["figures"]["sets"]]
    return markdown(("set", "positions", "score, ours / his", "ratio", "all moves, ours / his",
                     "ratio", "mismatches"), rows)


def busy_machine(records: Records) -> str:
    """Wall time of each case alone and beside one busy process per usable core."""
    rows = []
    for record in records["busy-machine"]:
        for case, result in record["figures"]["cases"].items():
            quiet, busy = result["quiet"]["wall_seconds"], result["busy"]["wall_seconds"]
            rows.append((record["commit"][:7], record["label"], case, f"{quiet:.2f}",
                         f"{busy:.2f}", f"{busy / quiet:.2f}x"))
    return markdown(("commit", "run", "case", "quiet (s)", "beside the hog (s)", "ratio"),
                    rows)


def play_first_move(records: Records) -> str:
    """The wait for ``play``'s first move, on a first and a second start."""
    rows = []
    for record in records["play-first-move"]:
        for case in record["figures"]["cases"]:
            rows.append((record["commit"][:13], record["label"], case["start"],
                         f"{case['think_seconds']:g}", f"{case['seconds_to_prompt']:.2f}",
                         f"{case['seconds_from_move_to_answer']:.2f}",
                         "yes" if case["compiling_notice"] else "no"))
    return markdown(("commit", "run", "start", "move typed after (s)", "to the prompt (s)",
                     "move to answer (s)", "'compiling' notice"), rows)


def web_load(records: Records) -> str:
    """``zeroplay serve`` with many clients analysing at once."""
    rows = []
    for record in records["web-load"]:
        figures, sample = record["figures"], record["sample"]
        asked = sample["clients"] * sample["requests_per_client"]
        rows.append((record["label"], sample["clients"], sample["simulations"],
                     f"{figures['moves_answered']} of {asked}", figures["errors"],
                     f"{figures['latency_p50_s']:.2f}", f"{figures['latency_p95_s']:.2f}",
                     f"{figures['answers_per_s']:.1f}", provenance(record)))
    return markdown(("server", "clients", "simulations", "moves answered", "errors",
                     "p50 (s)", "p95 (s)", "answers a second", "commit, date"), rows)


def actors_throughput(records: Records) -> str:
    """The same run in-process, with local actor processes and with Ray actors."""
    rows = []
    for record in records["actors-throughput"]:
        machine = machine_name(record)
        for run in record["figures"]["runs"]:
            steady = run.get("steady_made_per_second")
            rows.append((run["run"], machine, run["learner_threads"],
                         f"{run['wall_seconds']:.1f} s", count(run["games"]),
                         count(round(run["made_per_second"])),
                         "-" if steady is None else count(round(steady)),
                         count(round(run["used_per_second"])),
                         "-" if run.get("per_actor") is None else count(round(run["per_actor"])),
                         run.get("result", "")))
    return markdown(("run", "machine", "learner threads", "wall (whole command)", "games",
                     "made", "made, steady", "used", "per actor", "result"), rows)


def gating_noise(records: Records) -> str:
    """How often a clearly stronger network passes a 30-game gating match."""
    rows = []
    for record in records["gating-noise"]:
        figures, sample = record["figures"], record["sample"]
        rows.append((record["label"],
                     f"{sample['matches']} of {sample['games_per_match']} games",
                     f"{figures['mean_score']:.3f}",
                     f"{figures['passed']} of {sample['matches']} "
                     f"({percent(figures['passed'] / sample['matches'])}%)",
                     figures["threshold"], provenance(record)))
    return markdown(("candidate against the best", "matches", "mean score", "passed the gate",
                     "threshold", "commit, date"), rows)


def pg_tictactoe(records: Records) -> str:
    """Each policy-gradient method on tic-tac-toe, 10 minutes at most, raw policy of best.pt."""
    rows = []
    for record in records["pg-tictactoe"]:
        for run in record["figures"]["methods"]:
            baseline = f" ({run['baseline']} baseline)" if "baseline" in run else ""
            rows.append((f"`{run['method']}`{baseline}",
                         f"{run['updates']} ({run['games_per_update']})", run["training"],
                         f"{run['optimal_percent']:.1f}%",
                         wdl(run["against_random"]), run["criterion"]))
    return markdown(("method", "updates (games each)", "training", "optimal moves (of 4,520)",
                     "vs random (W-D-L)", "criterion"), rows)


def pg_tictactoe_bar(records: Records) -> str:
    """Each method against tic-tac-toe's bar (>= 95% optimal moves, no loss in 1,000 games
    against random, within its budget): best.pt certified on games its run never saw."""
    rows = []
    for record in records["pg-tictactoe-bar"]:
        for run in record["figures"]["methods"]:
            label = f" ({record['label']})" if record.get("label") else ""
            if "error" in run:
                rows.append((f"`{run['method']}`{label}", run["seed"], "", "", "", "", "",
                             run["error"], "", provenance(record)))
                continue
            exact = run["exact_against_random"]["losses"]
            first = (f"update {run['first_met_update']:,}, {run['first_met_seconds'] / 60:.1f} min"
                     if run["first_met_update"] else "never")
            rows.append((
                f"`{run['method']}`{label}", run["seed"],
                f"{run['updates']:,} ({run['games_per_update']}), "
                f"{run['budget_minutes']:g} min",
                f"update {run['best_update']:,}, {run['best_seconds'] / 60:.1f} min",
                f"{100 * run['optimal_rate']:.1f}%", wdl(run["against_random"]),
                "0 (never loses)" if exact == 0 else f"{100 * exact:.3f}%",
                "**met**" if run["met"] else "not met", first,
                provenance(record)))
    return markdown(("method", "seed", "updates (games each), budget", "best.pt",
                     "optimal moves (of 4,520)", "vs random (W-D-L, fresh games)",
                     "loses to random (exact, every line)", "bar",
                     "the run's own evaluation first met it", "commit, date"), rows)


def pg_tictactoe_5min(records: Records) -> str:
    """The AlphaZero loop and the policy-gradient methods at 5 minutes, tic-tac-toe."""
    rows = [(run["method"], f"{run['optimal_percent']:.1f}%", run["losses_to_random"])
            for record in records["pg-tictactoe-5min"] for run in record["figures"]["methods"]]
    return markdown(("method", "optimal moves at 5 minutes", "losses to random (200 games)"),
                    rows)


def pg_connect4(records: Records) -> str:
    """The AlphaZero loop and the policy-gradient methods after 30 minutes, Connect Four."""
    rows = []
    for record in records["pg-connect4"]:
        for run in record["figures"]["methods"]:
            pons = run["pons_raw_mistakes"]
            rows.append((run["method"], run["updates"], run.get("best_at", ""),
                         f"{run['shipped300_optimal_percent']:.1f}%",
                         wdl(run["against_mcts200"]), wdl(run["against_mcts1000"]),
                         f"{pons} ({rate(pons, 1200)[0]})"))
    rows.sort(key=lambda row: row[0].startswith("for scale"))  # the reference row last
    return markdown(("method (30 minutes, one core)", "updates", "best.pt at",
                     "shipped 300: optimal", "vs `mcts:200` (W-D-L)", "vs `mcts:1000` (W-D-L)",
                     "Pons raw mistakes (of 1,200)"), rows)


def cartpole(records: Records) -> str:
    """REINFORCE on CartPole-v1: the episode that first balanced the pole for 200 steps."""
    rows = []
    for record in records["cartpole"]:
        for run in record["figures"]["baselines"]:
            episodes = run["episodes_to_200"]
            reached = [episode for episode in episodes if episode is not None]
            median = statistics.median(reached) if reached else None
            rows.append((run["baseline"], f"{len(reached)} of {len(episodes)}",
                         count(record["sample"]["episodes"]),
                         ", ".join("-" if e is None else str(e) for e in episodes),
                         "-" if median is None else
                         f"{median:g}" + ("" if len(reached) == len(episodes)
                                          else f" (of the {len(reached)})")))
    return markdown(("baseline", "seeds that reached 200 steps", "within (episodes)",
                     "episodes to 200 (per seed)", "median"), rows)


def _spread(values: dict | None, show) -> str:
    """``median (min-max)``, or "-" for none."""
    if values is None:
        return "-"
    return f"{show(values['median'])} ({show(values['min'])}-{show(values['max'])})"


def cartpole_methods(records: Records) -> str:
    """Each method on CartPole-v1 from its recipe: the seeds that solved it (the last 100
    training episodes averaging 475), and the environment steps and seconds it took."""
    rows = []
    for record in records["cartpole-methods"]:
        for row in record["figures"]["methods"]:
            per_seed = ", ".join(f"{run['solved']['steps'] / 1000:.0f}k" if run["solved"] else
                                 f"- ({run['mean_last_100']:.0f})" for run in row["runs"])
            budget = {run["budget_steps"] for run in row["runs"]}
            label = f" ({record['label']})" if record.get("label") else ""
            rows.append((f"`{row['method']}`{label}", f"{row['solved']} of {row['of']}",
                         ", ".join(count(b) for b in sorted(budget)),
                         _spread(row["steps"], lambda v: count(round(v))), per_seed,
                         _spread(row["seconds"], lambda v: f"{v:.0f}"), provenance(record)))
    return markdown(("method", "seeds solved", "budget (steps)",
                     "steps to solved: median (range)",
                     "per seed (unsolved: the last 100 episodes' mean)",
                     "seconds: median (range)", "commit, date"), rows)


def training_times(records: Records) -> str:
    """Training the shipped networks from scratch, by machine."""
    rows = [(record["label"], record["machine"]["model"], record["figures"]["wall"],
             record["figures"]["result"], provenance(record))
            for record in records["training-times"]]
    return markdown(("training run", "machine", "time", "result", "commit, date"), rows)


def precision(records: Records) -> str:
    """bfloat16 against float32 and channels-last, by machine."""
    rows = [(record["label"], record["machine"]["model"], row["what"], row["measured"])
            for record in records["precision"] for row in record["figures"]["rows"]]
    return markdown(("measurement", "machine", "what", "measured"), rows)


def head_to_head(records: Records) -> str:
    """Connect Four networks against each other, both at their defaults."""
    rows = [(record["label"], *match_cells(record["figures"]), record["sample"]["games"],
             machine_name(record), provenance(record))
            for record in records["head-to-head"]]
    return markdown(("match (A against B)", "A's W-D-L", "score", "Elo (95%)", "games",
                     "machine", "commit, date"), rows)


def search_settings(records: Records) -> str:
    """One search setting changed at a time, on Pons positions the other tables leave out."""
    rows = []
    for record in records["search-settings"]:
        sets = record["figures"]["positions"]
        for row in record["figures"]["rows"]:
            mistakes = row["mistakes"]
            rows.append((row["setting"], *(mistakes[name] for name in sets),
                         sum(mistakes.values())))
        header = ("setting", *(f"{PONS_SETS[name]} (of {count(total)})"
                               for name, total in sets.items()),
                  f"of {count(sum(sets.values()))}")
    return markdown(header, rows)


ABLATION_SETS = ("Test_L1_R1", "Test_L1_R2", "Test_L1_R3", "Test_L2_R1", "Test_L2_R2",
                 "Test_L3_R1")


def recipe_ablation(records: Records) -> str:
    """What each piece of the training recipe buys: the raw network after 30 minutes."""
    rows = []
    for record in records["recipe-ablation"]:
        figures = record["figures"]
        per_set = record["sample"]["pons_positions_per_set"]
        mistakes = figures["mistakes"]
        total = sum(mistakes.values())
        machine = record["machine"]
        rows.append((record["label"],
                     "; ".join(filter(None, (machine_name(record),
                                             machine.get("note")))),
                     figures.get("iterations", "-"),
                     count(figures["positions"]) if "positions" in figures else "-",
                     *(percent(mistakes[name] / per_set) for name in ABLATION_SETS),
                     f"{total} ({rate(total, record['sample']['pons_positions'])[0]})"))
    return markdown(("run (30 minutes)", "machine, cores", "iterations", "positions", "B-E", "B-M",
                     "B-H", "M-E", "M-M", "E-E", "overall (of 1,200)"), rows)


def raw_ablation(records: Records) -> str:
    """Raw networks on the same positions, each against the record's first (paired)."""
    rows = []
    for record in records["raw-ablation"]:
        sets, reference = record["figures"]["sets"], record["figures"]["reference"]
        for network in record["sample"]["networks"]:
            cells = [counted_rate(sets[name]["mistakes"][network], sets[name]["positions"])
                     for name in ("tune", "pons", "certify")]
            cells += [paired(sets, name, network, reference) for name in ("pons", "certify")]
            rows.append((record["label"], network, *cells, provenance(record)))
    return markdown(("comparison", "network", "tune: Pons' first 200 a set, all (of 1,200)",
                     "pons: all of his, all counted (of 5,690)",
                     "certify (of 1,200 mistake-possible)",
                     "pons: only the reference erred / only this", "certify: the same",
                     "commit, date"), rows)


def short_set_name(name: str) -> str:
    """'Test_L1_R3' (Begin-Hard) as 'B-H'."""
    return "-".join(word[0] for word in PONS_SETS[name].split("-"))


def agent_ablation(records: Records) -> str:
    """Agents (a search at the record's simulations) on the same mistake-possible positions,
    each against the record's first (paired), with the certification set by category."""
    rows = []
    for record in records["agent-ablation"]:
        figures = record["figures"]
        sets, reference = figures["sets"], figures["reference"]
        sizes = figures["certify_by_set_positions"]
        for network in record["sample"]["networks"]:
            cells = [counted_rate(sets[name]["mistakes"][network], sets[name]["positions"])
                     for name in ("tune", "certify")]
            by_set = figures["certify_by_set"][network]
            cells.append(", ".join(
                f"{short_set_name(name)} {found}/{sizes[name]} ({percent(found / sizes[name])}%)"
                for name, found in by_set.items()))
            cells += [paired(sets, name, network, reference) for name in ("tune", "certify")]
            rows.append((record["label"], network, record["sample"]["sims"], *cells,
                         provenance(record)))
    return markdown(("comparison", "network", "simulations",
                     "tune: Pons' first 200 mistake-possible a set (of 1,200)",
                     "certify (of 1,200 mistake-possible)", "certify by category",
                     "tune: only the reference erred / only this", "certify: the same",
                     "commit, date"), rows)


def shipped_set(records: Records) -> str:
    """Each network on the 300 positions ``zeroplay eval`` ships, at its defaults and raw."""
    rows = []
    for record in records["shipped-set"]:
        figures, positions = record["figures"], record["sample"]["positions"]
        cells = []
        for kind in ("agent", "raw"):
            stages = figures.get(f"{kind}_stages")
            mistakes = (sum(stage["mistakes"] for stage in stages.values()) if stages
                        else figures[f"{kind}_mistakes"])
            cells += [counted_rate(mistakes, positions),
                      ", ".join(str(stage["mistakes"]) for stage in stages.values())
                      if stages else "-"]
        rows.append((record["label"], *cells, provenance(record)))
    return markdown(("network", "agent: mistakes of 300 (95%)", "by stage (opening, middle, end)",
                     "raw: mistakes of 300 (95%)", "by stage", "commit, date"), rows)


def tictactoe_defaults(records: Records) -> str:
    """How tic-tac-toe's defaults were found: one change at a time."""
    rows = [(record["label"], record["figures"]["iterations"], record["figures"]["wall"],
             record["figures"]["mistakes_at_end"]) for record in records["tictactoe-defaults"]]
    return markdown(("change from the previous defaults", "iterations", "wall",
                     "mistakes at the end (of 4,520)"), rows)


def othello6_matches(records: Records) -> str:
    """Othello 6x6 agents against the classical opponent: score with its 95% interval over
    the independent games."""
    rows = []
    for record in records["othello6-strength"]:
        for opponent, result in record["figures"]["matches"].items():
            games, independent, score, low, high = score_interval(result)
            rows.append((record["label"], f"`{opponent}`", wdl(result),
                         f"{percent(score)}%", f"{percent(low)}-{percent(high)}%",
                         match_cells(result)[2], f"{games} ({independent:.0f})",
                         provenance(record)))
    return markdown(("agent", "opponent", "W-D-L", "score", "score (95%)", "Elo (95%)",
                     "games (independent)", "commit, date"), rows)


def othello6_summary(records: Records) -> str:
    """The README's short form for the shipped Othello network: the latest record of the
    default agent, its matches and its late-game mistakes."""
    record = [found for found in records["othello6-strength"]
              if found["figures"]["sims"] is None][-1]
    rows = []
    for opponent, result in record["figures"]["matches"].items():
        games, _, score, low, high = score_interval(result)
        rows.append((f"against `{opponent}`", f"{wdl(result)} in {games} games",
                     f"score {percent(score)}% ({percent(low)}-{percent(high)}%)"))
    for name, found in record["figures"]["mistakes"].items():
        found_rate, interval = rate(found["mistakes"], found["positions"])
        rows.append((f"late-game mistakes, `{name}` set", f"{found['mistakes']} of "
                     f"{found['positions']}", f"{found_rate} ({interval})"))
    return markdown((f"`othello6.pt`, {record['label']}", "count", "rate (95%)"), rows)


def othello6_mistakes(records: Records) -> str:
    """Othello 6x6 agents' late-game mistakes against the endgame solver, by empty cells."""
    rows = []
    for record in records["othello6-strength"]:
        for name, found in record["figures"]["mistakes"].items():
            parts = [("10-16", found)] + [(key, value) for key, value in found.items()
                                          if isinstance(value, dict)]
            for empties, item in parts:
                rows.append((record["label"], name, empties, item["positions"],
                             item["mistakes"], *rate(item["mistakes"], item["positions"])))
    return markdown(("agent", "set", "empty cells", "positions (mistake-possible)",
                     "mistakes", "rate", "interval (95%)"), rows)


def connect4_playout(records: Records) -> str:
    """Connect Four agents playing on against perfect defence from the play-out set's won
    positions (converted: won) and drawn ones (held: drawn or won), overall and by stage,
    with the defender's fallback moves (where its solver ran out of time)."""
    rows = []
    for record in records["connect4-playout"]:
        for outcome, kept in (("won", "converted"), ("drawn", "held")):
            found = record["figures"].get(outcome)
            if found is None:
                continue
            overall, fallback = found["overall"], found["fallback"]
            stages = ", ".join(f"{name} {stage['kept']}/{stage['positions']}"
                               for name, stage in found["stages"].items() if stage["positions"])
            rows.append((record["label"], f"{outcome} ({kept})", overall["positions"],
                         overall["kept"], *rate(overall["kept"], overall["positions"]),
                         wdl(overall), stages, f"{fallback['moves']} ({fallback['games']})",
                         provenance(record)))
    return markdown(("agent", "positions (kept means)", "games", "kept", "rate",
                     "rate (95%)", "W-D-L", "kept by stage of the start",
                     "defender's fallback moves (games)", "commit, date"), rows)


TABLES: dict[str, Callable[[Records], str]] = {
    "shipped-strength": shipped_strength,
    "shipped-summary": shipped_summary,
    "play-first-move": play_first_move,
    "web-load": web_load,
    "network-strength": network_strength,
    "gumbel-vs-puct": gumbel_vs_puct,
    "bench": bench,
    "solver-speed": solver_speed,
    "busy-machine": busy_machine,
    "actors-throughput": actors_throughput,
    "gating-noise": gating_noise,
    "pg-tictactoe": pg_tictactoe,
    "pg-tictactoe-bar": pg_tictactoe_bar,
    "pg-tictactoe-5min": pg_tictactoe_5min,
    "pg-connect4": pg_connect4,
    "cartpole": cartpole,
    "cartpole-methods": cartpole_methods,
    "training-times": training_times,
    "precision": precision,
    "head-to-head": head_to_head,
    "search-settings": search_settings,
    "recipe-ablation": recipe_ablation,
    "raw-ablation": raw_ablation,
    "shipped-set": shipped_set,
    "tictactoe-defaults": tictactoe_defaults,
    "othello6-matches": othello6_matches,
    "othello6-summary": othello6_summary,
    "othello6-mistakes": othello6_mistakes,
    "connect4-playout": connect4_playout,
    "agent-ablation": agent_ablation,
}


# Documents -----------------------------------------------------------------------------


def table_names(text: str) -> list[str]:
    return OPEN.findall(text)


def rewrite_text(text: str, records: Records) -> tuple[str, list[str]]:
    """TEXT with every marked table made from RECORDS, and the names of those that changed."""
    out, changed, position = [], [], 0
    for match in OPEN.finditer(text):
        if match.start() < position:
            raise UserError(f"results-table {match.group(1)!r} opens inside another table")
        name = match.group(1)
        if name not in TABLES:
            raise UserError(f"unknown results-table {name!r}; known: {', '.join(TABLES)}")
        closing = CLOSE_LINE.search(text, match.end())
        end = closing.start() if closing else -1
        if end < 0:
            raise UserError(f"results-table {name!r} is not closed by {CLOSE}")
        try:
            table = TABLES[name](records)
        except KeyError as error:
            raise UserError(f"results-table {name!r}: no records for {error}") from None
        body = "\n" + table + "\n"
        if text[match.end():end] != body:
            changed.append(name)
        out += [text[position:match.end()], body]
        position = end
    out.append(text[position:])
    return "".join(out), changed


def documents(root: Path) -> list[Path]:
    """README.md and every Markdown file under docs/."""
    readme = root / "README.md"
    return ([readme] if readme.exists() else []) + sorted((root / "docs").rglob("*.md"))


def check_documents(root: Path, write: bool = False) -> list[tuple[str, str]]:
    """(document, table) for every table that differs from what the records give; with
    WRITE, those tables are rewritten."""
    records = load_records(root / "docs" / "results")
    differing = []
    for path in documents(root):
        text = path.read_text()
        new_text, changed = rewrite_text(text, records)
        differing += [(path.relative_to(root).as_posix(), name) for name in changed]
        if write and new_text != text:
            path.write_text(new_text)
    return differing


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m zeroplay.evaluate.results",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="change nothing; exit 1 listing the tables that differ")
    parser.add_argument("--root", type=Path, default=REPOSITORY,
                        help="the repository (default: this checkout)")
    args = parser.parse_args(argv)
    try:
        differing = check_documents(args.root, write=not args.check)
    except UserError as error:
        print(f"zeroplay.evaluate.results: {error}", file=sys.stderr)
        return 2
    for document, name in differing:
        print(f"{document}: {name}" + (" differs from its records" if args.check
                                       else " rewritten"))
    if args.check and differing:
        print("(python -m zeroplay.evaluate.results rewrites them from docs/results/*.json; edit a "
              "record, not a table)")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
