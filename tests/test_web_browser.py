"""``zeroplay serve`` end to end: the page in a real headless Chromium (Debian's, at
/usr/bin/chromium) driven by Playwright, against the server as a user starts it.

Skipped where Playwright or Chromium is missing, except under CI (``CI`` set), where
``.ci/run`` installs both and a missing one fails. ``ZEROPLAY_SCREENSHOTS=DIR`` saves the
play and analysis views there (the docs' images: docs/images/web_*.png).
"""

from __future__ import annotations

import itertools
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_web_api import answer, free_port

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu",
                  "--disable-background-networking", "--disable-component-update",
                  "--no-first-run"]
WAIT_MS = 120_000  # the first search compiles numba's code in the server (~30-60 s)

if os.environ.get("CI"):
    from playwright.sync_api import sync_playwright
    assert CHROMIUM.exists(), "CI installs chromium (.ci/run)"
else:
    sync_playwright = pytest.importorskip("playwright.sync_api").sync_playwright
    if not CHROMIUM.exists():
        pytest.skip("no /usr/bin/chromium (apt-get install chromium)", allow_module_level=True)


def metrics_line(iteration: int) -> str:
    return json.dumps({"iteration": iteration, "policy_loss": 2.0 - 0.3 * iteration,
                       "value_loss": 0.6 - 0.1 * iteration,
                       "ground_truth": {"mistake_rate": 0.3 / iteration,
                                        "stages": {"opening": 0.2 / iteration,
                                                   "middle": 0.3 / iteration,
                                                   "end": 0.1 / iteration}}}) + "\n"


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    run = root / "ttt-small"
    run.mkdir()
    (run / "config.toml").write_text('game = "tictactoe"\n')
    (run / "metrics.jsonl").write_text("".join(metrics_line(i) for i in (1, 2, 3)))
    (run / "state.json").write_text('{"iteration": 3}')
    shutil.copy("checkpoints/tictactoe.pt", run / "best.pt")
    return root


@pytest.fixture(scope="module")
def server(runs):
    port = free_port()
    process = subprocess.Popen([sys.executable, "-m", "zeroplay", "serve", "--port", str(port),
                                "--runs", str(runs)], stdout=subprocess.DEVNULL)
    try:
        answer(port, "/api/games")
        yield f"http://127.0.0.1:{port}"
    finally:
        process.terminate()
        process.wait(timeout=30)


@pytest.fixture(scope="module")
def browser():
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(executable_path=str(CHROMIUM),
                                              args=CHROMIUM_FLAGS)
        yield chromium
        chromium.close()


@pytest.fixture
def page(browser):
    context = browser.new_context(viewport={"width": 1280, "height": 820})
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    yield page
    context.close()
    assert not errors, errors


def analysed(page, moves: str) -> None:
    """Wait until the page shows the finished analysis of the position after ``moves``."""
    page.wait_for_function(f"document.body.dataset.analysed === {json.dumps(moves)}",
                           timeout=WAIT_MS)


def screenshot(page, name: str) -> None:
    folder = os.environ.get("ZEROPLAY_SCREENSHOTS")
    if folder:
        page.screenshot(path=str(Path(folder) / name))


def stones(page) -> int:
    return page.locator("#board circle[data-owner]").count()


def test_browser_plays_connect_four_to_the_end_by_clicking(server, page):
    # Against rollout MCTS at 20 simulations, always the leftmost column that has room.
    page.goto(f"{server}/?game=connect4&agent=mcts&sims=20")
    page.uncheck("#analyse")
    for _ in range(30):
        if page.locator("#result").inner_text().strip():
            break
        page.wait_for_function("document.getElementById('status').textContent === 'your move'"
                               " || document.getElementById('result').textContent !== ''",
                               timeout=WAIT_MS)
        if page.locator("#result").inner_text().strip():
            break
        before = stones(page)
        legal = page.evaluate("window.zeroplayPosition().legal.map(m => m.cell % 7)")
        page.click(f"#board g[data-col='{min(legal)}'] >> nth=0")
        page.wait_for_function(f"document.querySelectorAll('#board circle[data-owner]').length"
                               f" > {before}", timeout=WAIT_MS)
    result = page.locator("#result").inner_text()
    assert "wins" in result or "Draw" in result
    moves = page.evaluate("new URLSearchParams(location.search).get('moves')")
    assert stones(page) == len(moves) >= 7
    # A finished game takes no more moves: a click changes nothing.
    page.click("#board g[data-col='6'] >> nth=0")
    assert stones(page) == len(moves)


def test_browser_undo_redo_and_a_full_column(server, page):
    page.goto(f"{server}/?game=connect4&side=both&sims=1&agent=mcts")
    for _ in range(6):
        count = stones(page)
        page.click("#board g[data-col='3'] >> nth=0")
        page.wait_for_function(f"document.querySelectorAll('#board circle[data-owner]')"
                               f".length === {count + 1}")
    page.click("#board g[data-col='3'] >> nth=0")
    page.wait_for_function("document.getElementById('message').textContent.includes('full')")
    page.click("#undo")
    page.wait_for_function("new URLSearchParams(location.search).get('moves') === '44444'")
    assert stones(page) == 5
    page.click("#redo")
    page.wait_for_function("new URLSearchParams(location.search).get('moves') === '444444'")
    page.click("#undo")
    page.wait_for_function("new URLSearchParams(location.search).get('moves') === '44444'")
    page.click("#new")
    page.wait_for_function("document.querySelectorAll('#board circle[data-owner]').length === 0")


def zeroplay_analyze(game: str, moves: str, *args: str) -> dict:
    result = subprocess.run([sys.executable, "-m", "zeroplay", "analyze", "--game", game, *args],
                            input=moves + "\n", capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def test_browser_position_from_the_url_shows_zeroplay_analyzes_numbers(server, page):
    page.goto(f"{server}/?game=connect4&moves=4453&side=both&agent=network&sims=200")
    analysed(page, "4453")
    assert stones(page) == 4
    expected = zeroplay_analyze("connect4", "4453", "--sims", "200")
    shown = {}
    for row in page.locator("#moves-table tbody tr").all():
        shown[row.get_attribute("data-move")] = int(row.locator("td.visits").inner_text())
    assert {m: n for m, n in shown.items() if n} == expected["visits"]
    assert page.locator("#best").inner_text() == expected["best"]
    assert page.locator("#value").inner_text() in (f"{expected['value']:+.2f}",
                                                   f"{expected['value']:.2f}")


def test_browser_solver_scores_and_a_mistake_marked(server, page):
    # Tic-tac-toe: after the centre, an edge (2) loses; the solver marks it.
    page.goto(f"{server}/?game=tictactoe&moves=52&side=both&agent=mcts&sims=50")
    analysed(page, "52")
    page.wait_for_selector("#movelist li.mistake")
    assert page.locator("#movelist li.mistake").inner_text() == "2. 2?"
    page.wait_for_selector("#moves-table td.score >> text=1")
    scores = {row.get_attribute("data-move"): row.locator("td.score").inner_text()
              for row in page.locator("#moves-table tbody tr").all()}
    assert scores["1"] == "1" and set(scores.values()) <= {"1", "0", "-1"}
    # The graph: every earlier position of the line evaluated on request.
    page.click("#evaluate-game")
    page.wait_for_function("document.getElementById('status').textContent === 'game evaluated'",
                           timeout=WAIT_MS)
    assert sorted(page.evaluate("Object.keys(window.zeroplayEvals())")) == ["", "5", "52"]
    # Connect Four late enough for the solver: Pons' scores on the board, as on his page.
    moves = "43667555344554334234"
    page.goto(f"{server}/?game=connect4&moves={moves}&side=both&agent=network&sims=200")
    analysed(page, moves)
    page.wait_for_selector("#board text[data-score-move]")
    page.click("#evaluate-game")
    page.wait_for_function("document.getElementById('status').textContent === 'game evaluated'",
                           timeout=WAIT_MS)
    screenshot(page, "web_analysis.png")
    assert page.locator("#board text[data-score-move]").count() == len(
        page.evaluate("window.zeroplayPosition().legal"))


def test_browser_plays_against_the_engine_and_shows_its_view(server, page):
    page.goto(f"{server}/?game=connect4&moves=44&agent=network&sims=100")
    analysed(page, "44")
    page.click("#board g[data-col='2'] >> nth=0")  # the engine answers
    page.wait_for_function("document.querySelectorAll('#board circle[data-owner]').length"
                           " === 4", timeout=WAIT_MS)
    analysed(page, page.evaluate("new URLSearchParams(location.search).get('moves')"))
    screenshot(page, "web_play.png")
    assert page.locator("#evalbar").get_attribute("data-value") != ""


def test_browser_opens_a_run_sees_its_plots_update_and_plays_a_checkpoint(server, page, runs):
    page.goto(f"{server}/")
    page.click("#tab-runs")
    # The server may still be finishing an earlier test's search on a busy machine.
    page.click("#runs li[data-run='ttt-small']", timeout=WAIT_MS)
    page.wait_for_selector(".run-plot[data-points='3'] canvas", timeout=WAIT_MS)
    titles = [t.get_attribute("data-plot") for t in page.locator(".run-plot").all()]
    assert titles == ["Losses", "Strength by generation", "Mistakes by stage (raw network)"]
    with open(runs / "ttt-small" / "metrics.jsonl", "a") as metrics:  # the run trains on
        metrics.write(metrics_line(4))
    page.wait_for_selector(".run-plot[data-points='4']", timeout=WAIT_MS)
    page.click("a.checkpoint >> text=best.pt")
    page.wait_for_function("document.getElementById('agent').value === 'run:ttt-small/best.pt'",
                           timeout=WAIT_MS)
    analysed(page, "")
    assert "best.pt" in page.locator("#agent-name").inner_text()


def test_browser_plays_othello_to_the_end_with_flips_and_passes(server, page):
    # Always the first legal cell (the pass button when passing is the only move) against
    # rollout MCTS; each time it is our move the drawn stones are the server's board.
    page.goto(f"{server}/?game=othello6&agent=mcts&sims=10")
    page.uncheck("#analyse")
    drawn = ("[...document.querySelectorAll('#board g[data-cell]')].map(g => {"
             " const stone = g.querySelector('circle[data-owner]');"
             " return stone ? Number(stone.dataset.owner) : 0; })")
    boards, passes = [], 0
    for _ in range(40):
        page.wait_for_function("['your move', 'game over'].includes("
                               "document.getElementById('status').textContent)",
                               timeout=WAIT_MS)
        position = page.evaluate("window.zeroplayPosition()")
        assert page.evaluate(drawn) == position["board"]
        boards.append(position["board"])
        if position["terminal"]:
            break
        cells = [entry["cell"] for entry in position["legal"] if entry["cell"] is not None]
        if cells:
            page.click(f"#board g[data-cell='{min(cells)}']")
        else:
            assert page.locator("#pass").is_visible()
            page.click("#pass")
            passes += 1
        moves = json.dumps(position["moves"])
        page.wait_for_function(f"window.zeroplayPosition().moves !== {moves}", timeout=WAIT_MS)
    result = page.locator("#result").inner_text()
    assert any(text in result for text in ("Black (player 1) wins", "White (player 2) wins",
                                           "Draw")), result
    # Stones change colour between our turns: the page draws flips, not only placements.
    assert any(a and b and a != b for before, after in itertools.pairwise(boards)
               for a, b in zip(before, after, strict=True))
    screenshot(page, "web_othello6.png")
