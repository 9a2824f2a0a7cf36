"""Result records: what a benchmark measured, with where, when and how (docs/results/README.md).

A record is one run's figures with its provenance::

    {"experiment": NAME, "commit": "d1460be", "date": "2026-12-19", "machine": {...},
     "command": "...", "figures": {...}, "sample": {...}}

``docs/results/NAME.json`` holds the records of one experiment (``docs/experiments/NAME.toml``)
as ``{"experiment": NAME, "records": [...]}``, oldest first; ``zeroplay.evaluate.results`` makes the
docs' tables from them. Benchmarks write them with ``--record PATH``.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from zeroplay.util.errors import UserError

# Every record has these; a record may add others (a "label" for its row, a "note",
# "source" for records transcribed from the README rather than written by a run).
RECORD_FIELDS = ("experiment", "commit", "date", "machine", "command", "figures", "sample")

REPOSITORY = Path(__file__).resolve().parents[2]


def current_commit(repository: Path = REPOSITORY) -> str:
    """The short commit of the checkout, ``+dirty`` when tracked files differ from it."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=repository,
                              capture_output=True, text=True, check=True).stdout.strip()
        status = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                cwd=repository, capture_output=True, text=True,
                                check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if status else "")


def cpu_model() -> str:
    """The CPU's model name from /proc/cpuinfo (Linux), else what platform knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def current_machine() -> dict:
    """The CPU model, the machine's cores and the cores this process may use."""
    usable = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
              else os.cpu_count())
    return {"model": cpu_model(), "cores": os.cpu_count() or 1, "usable_cores": usable}


# Settings that change a run's speed; a record keeps those that were set.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "ZEROPLAY_THREADS")


def command_line(argv: Sequence[str]) -> str:
    """``sys.argv`` as it would be typed again: ``python -m zeroplay ...`` for the package,
    ``python SCRIPT ...`` for a script, arguments quoted for the shell (``--opponents ''``)."""
    first, rest = argv[0], list(argv[1:])
    path = Path(first)
    if path.name == "__main__.py":
        first = f"python -m {path.parent.name}"
    elif path.suffix == ".py":
        try:
            first = f"python {path.resolve().relative_to(REPOSITORY)}"
        except ValueError:
            first = f"python {first}"
    else:
        first = path.name
    return " ".join([first, shlex.join(rest)]) if rest else first


def make_record(experiment: str, figures: dict, sample: dict,
                command: Sequence[str] | None = None, **extra: object) -> dict:
    """A record of a run made now: this checkout's commit, this machine, today's date (UTC),
    the command line (``sys.argv`` unless given) and the thread settings in force."""
    line = command_line(sys.argv) if command is None else shlex.join(command)
    environment = {name: os.environ[name] for name in THREAD_VARIABLES if name in os.environ}
    record = {"experiment": experiment, "commit": current_commit(),
              "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
              "machine": current_machine(), "command": line,
              "figures": figures, "sample": sample}
    if environment:
        record["environment"] = environment
    return {**record, **extra}


def read_records(path: Path) -> dict:
    """The ``{"experiment", "records"}`` object in PATH, checked against the schema."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as error:
        raise UserError(f"{path}: not a readable record file ({error})") from None
    if not isinstance(data, dict) or not isinstance(data.get("records"), list):
        raise UserError(f"{path}: a record file is {{\"experiment\": NAME, \"records\": [...]}}")
    for index, record in enumerate(data["records"]):
        missing = [field for field in RECORD_FIELDS if field not in record]
        if missing:
            raise UserError(f"{path}: record {index} lacks {', '.join(missing)}")
        if record["experiment"] != data.get("experiment"):
            raise UserError(f"{path}: record {index} is of {record['experiment']!r}, "
                            f"the file of {data.get('experiment')!r}")
    return data


def experiment_of(path: Path) -> str:
    """The experiment a record file is for: the one it holds, or else its name's
    (``network_strength.json``: ``network-strength``)."""
    path = Path(path)
    return read_records(path)["experiment"] if path.exists() else path.stem.replace("_", "-")


def write_record(path: Path, record: dict) -> None:
    """Append RECORD to the record file PATH (made if absent): a file keeps every run."""
    path = Path(path)
    if path.exists():
        data = read_records(path)
        if data["experiment"] != record["experiment"]:
            raise UserError(f"{path} holds records of {data['experiment']!r}, "
                            f"not {record['experiment']!r}")
    else:
        data = {"experiment": record["experiment"], "records": []}
    data["records"].append(record)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2, ensure_ascii=False) + "\n")
