// zeroplay serve: the page. Plain JavaScript, no build step; charts by uPlot (vendored).
// The board is drawn from what /api/games says about each game (rows, columns, whether a
// move picks a column or a cell), so a new game needs no work here.
"use strict";

const $ = (id) => document.getElementById(id);
const SVG = "http://www.w3.org/2000/svg"; // an XML namespace name, not a download
const CELL = 64;

const state = {
  games: {}, game: null, moves: "", redo: [], position: null,
  agent: null, side: "1", evals: {}, review: null, stream: null, solve: null,
  analysis: null, runTimer: null, run: null, runPlots: [],
};

function setStatus(text) { $("status").textContent = text; }
function say(text) { $("message").textContent = text || ""; }

async function api(path, options) {
  const response = await fetch(path, options);
  const body = await response.json().catch(() => ({ error: `HTTP ${response.status}` }));
  if (!response.ok) throw new Error(body.error || `HTTP ${response.status}`);
  return body;
}

function query(params) {
  const search = new URLSearchParams();
  for (const [key, value] of Object.entries(params)) {
    if (value !== null && value !== undefined && value !== "") search.set(key, value);
  }
  return search.toString();
}

function el(tag, attrs, parent) {
  const node = document.createElementNS(SVG, tag);
  for (const [key, value] of Object.entries(attrs || {})) node.setAttribute(key, value);
  if (parent) parent.appendChild(node);
  return node;
}

// ---- set-up ------------------------------------------------------------------------------
async function start() {
  const url = new URLSearchParams(location.search);
  const info = await api("/api/games");
  for (const game of info.games) state.games[game.name] = game;
  const select = $("game");
  for (const name of Object.keys(state.games)) select.add(new Option(name, name));
  state.game = state.games[url.get("game")] ? url.get("game") : info.defaults.game;
  select.value = state.game;
  state.moves = url.get("moves") || "";
  state.side = ["1", "2", "both"].includes(url.get("side")) ? url.get("side") : "1";
  $("side").value = state.side;
  if (url.get("seconds")) {
    $("strength-kind").value = "seconds"; $("strength").value = url.get("seconds");
  } else if (url.get("sims")) {
    $("strength").value = url.get("sims");
  }
  await loadAgents(url.get("agent") || info.defaults.agent);
  wire();
  if (url.get("view") === "runs") showRuns(url.get("run"));
  await refresh();
}

async function loadAgents(wanted) {
  const listing = await api(`/api/agents?${query({ game: state.game })}`);
  const select = $("agent");
  select.innerHTML = "";
  for (const agent of listing.agents) select.add(new Option(agent.label, agent.id));
  if (wanted && !listing.agents.some((a) => a.id === wanted)) {
    select.add(new Option(wanted, wanted)); // a run's checkpoint linked from the Runs view
  }
  select.value = wanted && [...select.options].some((o) => o.value === wanted)
    ? wanted : listing.agents[0].id;
  state.agent = select.value;
}

function wire() {
  $("game").onchange = async () => {
    state.game = $("game").value; state.moves = ""; state.redo = []; state.evals = {};
    await loadAgents(state.agent);
    refresh();
  };
  $("agent").onchange = () => { state.agent = $("agent").value; state.evals = {}; refresh(); };
  $("side").onchange = () => { state.side = $("side").value; refresh(); };
  $("strength").onchange = () => { state.evals = {}; refresh(); };
  $("strength-kind").onchange = () => {
    $("strength").value = $("strength-kind").value === "seconds" ? "1" : "200";
    state.evals = {}; refresh();
  };
  $("analyse").onchange = () => refresh();
  $("new").onclick = () => { state.moves = ""; state.redo = []; refresh(); };
  $("undo").onclick = undo;
  $("redo").onclick = redo;
  $("pass").onclick = () => playMove(state.games[state.game].pass); // a move on no cell
  $("evaluate-game").onclick = evaluateGame;
  $("tab-play").onclick = () => showPlay();
  $("tab-runs").onclick = () => showRuns().catch((error) => say(error.message));
}

function humanMoves(player) { return state.side === "both" || state.side === String(player); }

// A move sequence as the game's notation spells it: its moves, by the longest move name at
// each point (spaces and commas between them skipped), as Game.split_moves reads it.
function splitMoves(moves) {
  const names = [...state.games[state.game].moves].sort((a, b) => b.length - a.length);
  const found = [];
  let at = 0;
  while (at < moves.length) {
    if (" ,".includes(moves[at])) { at++; continue; }
    const name = names.find((n) => moves.startsWith(n, at));
    if (!name) break; // the server names the bad move
    found.push(name);
    at += name.length;
  }
  return found;
}

function joinMoves(list) { return list.join(state.games[state.game].separator); }

function playerAfter(moves) { return splitMoves(moves).length % 2 === 0 ? 1 : 2; }

// Against the engine, undo and redo go by whole turns: back (or on) to your move.
function undo() {
  if (!state.moves) return;
  const moves = splitMoves(state.moves);
  do {
    state.redo.push(moves.pop());
    state.moves = joinMoves(moves);
  } while (moves.length && !humanMoves(playerAfter(state.moves)));
  refresh({ keepRedo: true });
}

function redo() {
  if (!state.redo.length) return;
  const moves = splitMoves(state.moves);
  do {
    moves.push(state.redo.pop());
    state.moves = joinMoves(moves);
  } while (state.redo.length && !humanMoves(playerAfter(state.moves)));
  refresh({ keepRedo: true });
}

// ---- play --------------------------------------------------------------------------------
function strength() {
  const value = $("strength").value;
  return $("strength-kind").value === "seconds" ? { seconds: value } : { simulations: value };
}

function updateUrl() {
  const params = { game: state.game, moves: state.moves, agent: state.agent,
    side: state.side === "1" ? "" : state.side };
  const budget = strength();
  if (budget.seconds) params.seconds = budget.seconds; else params.sims = budget.simulations;
  history.replaceState(null, "", `?${query(params)}`);
}

let generation = 0; // each refresh bumps it; late answers for an older position are dropped

async function refresh(options = {}) {
  const mine = ++generation;
  stopStream();
  say("");
  if (!options.keepRedo) state.redo = [];
  let position;
  try {
    position = await api(`/api/position?${query({ game: state.game, moves: state.moves })}`);
  } catch (error) {
    say(error.message);
    if (state.moves) { state.moves = ""; return refresh(); }
    return;
  }
  if (mine !== generation) return;
  state.position = position;
  state.moves = position.moves;
  const passing = state.games[state.game].pass;
  $("pass").hidden = !passing || !position.legal.some((m) => m.move === passing);
  updateUrl();
  drawBoard(position, null, null);
  drawMoveList();
  showResult(position);
  clearAnalysis();
  loadReview(mine);
  if (position.terminal) { setStatus("game over"); drawEvalGraph(); return; }
  const engineTurn = !humanMoves(position.to_move);
  const solverNeeded = state.games[state.game].solver;
  if (solverNeeded) loadSolve(mine);
  if (engineTurn || $("analyse").checked || state.side === "both") {
    analyse(mine, engineTurn);
  } else {
    setStatus("your move");
  }
  drawEvalGraph();
}

async function playMove(move) {
  if (!state.position || state.position.terminal) return;
  try {
    const position = await api("/api/move", {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ game: state.game, moves: state.moves, move }),
    });
    state.moves = position.moves;
    refresh();
  } catch (error) {
    say(error.message);
  }
}

function clickCell(cell) {
  const position = state.position;
  if (!position || position.terminal) return;
  if (!humanMoves(position.to_move)) { say("the engine is thinking"); return; }
  const game = state.games[state.game];
  const hit = game.input === "column"
    ? position.legal.find((m) => m.cell !== null && m.cell % game.cols === cell % game.cols)
    : position.legal.find((m) => m.cell === cell);
  if (!hit) { say(game.input === "column" ? "that column is full" : "that cell is taken"); return; }
  playMove(hit.move);
}

function showResult(position) {
  const players = state.games[state.game].players;
  const names = { 1: `${players[0]} (player 1)`, 2: `${players[1]} (player 2)` };
  let text = "";
  if (position.terminal) {
    text = position.winner === 0 ? "Draw" : `${names[position.winner]} wins`;
  }
  $("result").textContent = text;
  $("to-move").textContent = position.terminal ? `${position.move_list.length} moves`
    : `${names[position.to_move]} to move` + (humanMoves(position.to_move) ? " (you)" : " (engine)");
}

// ---- the board ---------------------------------------------------------------------------
function drawBoard(position, analysis, solved) {
  const game = state.games[state.game];
  const svg = $("board");
  const look = document.documentElement.style; // the game's colours (Game.appearance)
  look.setProperty("--p1", game.stone_colours[0]);
  look.setProperty("--p2", game.stone_colours[1]);
  look.setProperty("--square", game.square_colour);
  const top = game.input === "column" ? 24 : 0; // a row for the columns' solver scores
  const width = game.cols * CELL, height = game.rows * CELL + top;
  svg.setAttribute("viewBox", `0 0 ${width} ${height}`);
  svg.setAttribute("width", width); svg.setAttribute("height", height);
  svg.innerHTML = "";
  svg.dataset.moves = position.moves;
  if (game.input === "column") el("rect", { x: 0, y: top, width, height: height - top, fill: "#2b5fb8", rx: 8 }, svg);
  const legalAt = {};
  for (const m of position.legal) legalAt[m.cell] = m.move;
  const line = new Set(position.line);
  for (let cell = 0; cell < game.rows * game.cols; cell++) {
    const row = Math.floor(cell / game.cols), col = cell % game.cols;
    const cx = col * CELL + CELL / 2, cy = top + row * CELL + CELL / 2;
    const group = el("g", { class: "cell", "data-cell": cell, "data-col": col }, svg);
    group.addEventListener("click", () => clickCell(cell));
    if (game.input === "column") {
      el("circle", { cx, cy, r: CELL * 0.4, class: "hole" }, group);
    } else {
      el("rect", { x: col * CELL + 1, y: row * CELL + 1, width: CELL - 2, height: CELL - 2, class: "square" }, group);
    }
    const owner = position.board[cell];
    if (owner) {
      const classes = [`stone-${owner}`];
      if (cell === position.last) classes.push("last");
      if (line.has(cell)) classes.push("line");
      el("circle", { cx, cy, r: CELL * 0.36, class: classes.join(" "), "data-owner": owner }, group);
    }
    const move = legalAt[cell];
    if (move !== undefined) {
      const notes = [];
      if (analysis && analysis.visits) {
        const total = Object.values(analysis.visits).reduce((a, b) => a + b, 0) || 1;
        notes.push(`${Math.round(100 * (analysis.visits[move] || 0) / total)}%`);
      }
      notes.forEach((text, i) => {
        const note = el("text", { x: cx, y: cy + 18 + 12 * i, class: "note" }, group);
        note.textContent = text;
      });
      if (solved && solved.scores && solved.scores[move] !== undefined) {
        const score = solved.scores[move];
        const kind = score > 0 ? "win" : score < 0 ? "loss" : "draw";
        const y = game.input === "column" ? 17 : cy - 10;
        const text = el("text", { x: cx, y, class: `score ${kind}`, "data-score-move": move }, svg);
        text.textContent = score > 0 ? `+${score}` : `${score}`;
      }
    }
  }
}

// ---- analysis ----------------------------------------------------------------------------
function stopStream() {
  if (state.stream) { state.stream.close(); state.stream = null; }
}

function analyse(mine, engineTurn) {
  const params = { game: state.game, moves: state.moves, agent: state.agent, ...strength() };
  setStatus(engineTurn ? "engine thinking…" : "analysing…");
  const source = new EventSource(`/api/analyse/stream?${query(params)}`);
  state.stream = source;
  source.addEventListener("progress", (event) => {
    if (mine !== generation) return;
    showAnalysis(JSON.parse(event.data), false);
  });
  source.addEventListener("result", (event) => {
    source.close();
    if (mine !== generation) return;
    const record = JSON.parse(event.data);
    state.analysis = record;
    showAnalysis(record, true);
    $("agent-name").textContent = record.agent ? `(${record.agent})` : "";
    if (record.value !== undefined && record.value !== null) {
      const forFirst = record.to_move === 1 ? record.value : -record.value;
      state.evals[state.moves] = forFirst;
      drawEvalGraph();
    }
    setStatus("ready");
    document.body.dataset.analysed = state.moves; // tests wait on this
    if (engineTurn && record.best) playMove(record.best);
  });
  source.addEventListener("failure", (event) => {
    source.close();
    if (mine === generation) { say(JSON.parse(event.data).error); setStatus("error"); }
  });
  source.onerror = () => {
    if (source.readyState === EventSource.CLOSED) return;
    source.close();
    if (mine === generation) { say("the analysis stream failed"); setStatus("error"); }
  };
}

async function loadSolve(mine) {
  try {
    const solved = await api(`/api/solve?${query({ game: state.game, moves: state.moves })}`);
    if (mine !== generation) return;
    state.solve = solved;
    $("solver-note").textContent = solved.scores
      ? "Solver: exact score of each move for the side to move (positive: a win, larger " +
        "is sooner; 0: a draw; negative: a loss)."
      : "Solver: not solved within its time limit here (early Connect Four positions).";
    drawBoard(state.position, state.analysis, solved);
    fillTable(state.analysis || {});
  } catch (error) { say(error.message); }
}

async function loadReview(mine) {
  if (!state.games[state.game].solver || !state.moves) { state.review = null; return; }
  try {
    const review = await api(`/api/review?${query({ game: state.game, moves: state.moves })}`);
    if (mine !== generation) return;
    state.review = review;
    drawMoveList();
    drawEvalGraph();
  } catch (error) { say(error.message); }
}

function clearAnalysis() {
  state.analysis = null; state.solve = null;
  for (const id of ["value", "best", "pv"]) $(id).textContent = "–";
  $("sims").textContent = "0"; $("agent-name").textContent = "";
  $("solver-note").textContent = "";
  fillTable({});
  setEvalBar(null);
}

function fmt(value, digits = 2) {
  if (value === undefined || value === null) return "–";
  const text = value.toFixed(digits);
  return value > 0 ? `+${text}` : text === "-0.00" ? "0.00" : text;
}

function showAnalysis(record, final) {
  if (record.value !== undefined) {
    $("value").textContent = fmt(record.value);
    const forFirst = state.position.to_move === 1 ? record.value : -record.value;
    setEvalBar(forFirst);
  }
  if (record.best) $("best").textContent = record.best;
  $("pv").textContent = record.pv && record.pv.length ? record.pv.join(" ") : "–";
  $("sims").textContent = record.simulations !== undefined ? record.simulations
    : Object.values(record.visits || {}).reduce((a, b) => a + b, 0);
  fillTable(record);
  drawBoard(state.position, record, state.solve);
  if (final) $("moves-table").dataset.final = "1";
}

function fillTable(record) {
  const body = $("moves-table").querySelector("tbody");
  body.innerHTML = "";
  delete $("moves-table").dataset.final;
  if (!state.position || state.position.terminal) return;
  const visits = record.visits || {};
  const total = Object.values(visits).reduce((a, b) => a + b, 0) || 1;
  const prior = record.prior || record.network_policy || record.policy || {};
  const values = record.values || {};
  const scores = (state.solve && state.solve.scores) || {};
  for (const { move } of state.position.legal) {
    const row = document.createElement("tr");
    row.dataset.move = move;
    if (record.best === move) row.className = "best";
    const share = (visits[move] || 0) / total;
    const cells = [
      move,
      prior[move] !== undefined ? prior[move].toFixed(3) : "–",
      `<span class="bar" style="width:${Math.round(60 * share)}px"></span>${visits[move] || 0}`,
      fmt(values[move]),
      scores[move] !== undefined ? String(scores[move]) : "–",
    ];
    const names = ["move", "prior", "visits", "value", "score"];
    cells.forEach((html, i) => {
      const td = document.createElement("td");
      td.className = names[i];
      td.innerHTML = html;
      row.appendChild(td);
    });
    body.appendChild(row);
  }
}

function setEvalBar(forFirst) {
  const value = forFirst === null || forFirst === undefined ? 0 : forFirst;
  $("evalbar-fill").style.height = `${50 + 50 * Math.max(-1, Math.min(1, value))}%`;
  $("evalbar-text").textContent = forFirst === null || forFirst === undefined ? "" : fmt(value);
  $("evalbar").dataset.value = forFirst === null || forFirst === undefined ? "" : value;
}

function drawMoveList() {
  const list = $("movelist");
  list.innerHTML = "";
  const plies = (state.review && state.review.moves === state.moves) ? state.review.plies : [];
  const moves = splitMoves(state.moves);
  moves.forEach((move, i) => {
    const item = document.createElement("li");
    const mistake = plies[i] && plies[i].mistake;
    item.dataset.ply = i + 1;
    item.textContent = `${i + 1}. ${move}${mistake ? "?" : ""}`;
    item.title = mistake ? "a mistake: this move gave away a result (the solver)" : "";
    if (mistake) item.className = "mistake";
    if (i === moves.length - 1) item.classList.add("current");
    item.onclick = () => { // go back to this move; the rest can be redone
      state.redo = moves.slice(i + 1).reverse();
      state.moves = joinMoves(moves.slice(0, i + 1));
      refresh({ keepRedo: true });
    };
    list.appendChild(item);
  });
}

const WHOLE_STEPS = [1, 2, 5, 10, 20, 50, 100, 200, 500]; // plies and iterations: whole ticks
let evalChart = null;
function drawEvalGraph() {
  const plies = [], values = [], mistakes = [];
  const review = (state.review && state.review.plies) || [];
  const moves = splitMoves(state.moves);
  for (let ply = 0; ply <= moves.length; ply++) {
    plies.push(ply);
    const value = state.evals[joinMoves(moves.slice(0, ply))]; // keyed by line: undo-safe
    values.push(value === undefined ? null : value);
    mistakes.push(review[ply - 1] && review[ply - 1].mistake ? (value ?? 0) : null);
  }
  const data = [plies, values, mistakes];
  const width = Math.min(540, $("evalgraph").parentElement.clientWidth || 540);
  if (!evalChart) {
    evalChart = new uPlot({
      width, height: 180,
      scales: { x: { time: false }, y: { range: [-1, 1] } },
      axes: [{ label: "ply", incrs: WHOLE_STEPS }, { label: "value for player 1" }],
      series: [{ label: "ply" },
        { label: "evaluation", stroke: "#2b5fb8", width: 2, spanGaps: true },
        { label: "mistake", stroke: "#b00", width: 0, points: { size: 9, fill: "#b00" } }],
    }, data, $("evalgraph"));
  } else {
    evalChart.setData(data);
  }
}

// Every earlier position of the line, analysed one after another at the chosen strength,
// for the graph (a position loaded from a URL has only its own evaluation).
async function evaluateGame() {
  const mine = generation, moves = splitMoves(state.moves);
  const button = $("evaluate-game");
  button.disabled = true;
  try {
    for (let ply = 0; ply <= moves.length; ply++) {
      const line = joinMoves(moves.slice(0, ply));
      if (state.evals[line] !== undefined) continue;
      const record = await api("/api/analyse", {
        method: "POST", headers: { "content-type": "application/json" },
        body: JSON.stringify({ game: state.game, moves: line, agent: state.agent, ...strength() }),
      });
      if (record.value !== undefined && record.value !== null) {
        state.evals[line] = record.to_move === 1 ? record.value : -record.value;
      } else if (record.terminal) {
        state.evals[line] = record.winner === 0 ? 0 : record.winner === 1 ? 1 : -1;
      }
      if (mine !== generation) return;
      drawEvalGraph();
      setStatus(`evaluated ${ply + 1} of ${moves.length + 1} positions`);
    }
    setStatus("game evaluated");
  } catch (error) { say(error.message); } finally { button.disabled = false; }
}

// ---- runs --------------------------------------------------------------------------------
function showPlay() {
  $("view-runs").hidden = true; $("view-play").hidden = false;
  $("tab-runs").classList.remove("active"); $("tab-play").classList.add("active");
  clearInterval(state.runTimer);
}

async function showRuns(open) {
  $("view-play").hidden = true; $("view-runs").hidden = false;
  $("tab-play").classList.remove("active"); $("tab-runs").classList.add("active");
  const listing = await api("/api/runs");
  const list = $("runs");
  list.innerHTML = "";
  $("runs-note").textContent = listing.runs.length ? ""
    : "No run folders: start the server with --runs DIR (a folder of zeroplay selfplay runs).";
  for (const run of listing.runs) {
    const item = document.createElement("li");
    item.textContent = `${run.name} (${run.game}, iteration ${run.iteration})`;
    item.dataset.run = run.name;
    item.onclick = () => openRun(run.name);
    list.appendChild(item);
  }
  if (open) openRun(open);
}

const RUN_PLOTS = [
  { title: "Losses", keys: ["policy_loss", "value_loss", "held_out.policy_loss", "held_out.value_loss"] },
  { title: "Strength by generation", keys: ["evaluation.score", "ground_truth.mistake_rate",
    "ground_truth.mistake_rate_possible", "arena.score"] },
  { title: "Mistakes by stage (raw network)", keys: ["ground_truth.stages.opening",
    "ground_truth.stages.middle", "ground_truth.stages.end"] },
];
const COLOURS = ["#2b5fb8", "#d33", "#393", "#e80"];

async function openRun(name) {
  clearInterval(state.runTimer);
  for (const item of $("runs").children) item.classList.toggle("active", item.dataset.run === name);
  state.run = { name, records: [] };
  $("run-plots").innerHTML = "";
  state.runPlots = [];
  await pollRun();
  // Live: new iterations appear as the run trains.
  state.runTimer = setInterval(() => pollRun().catch((error) => say(error.message)), 3000);
}

async function pollRun() {
  const run = state.run;
  const since = run.records.length ? run.records[run.records.length - 1].iteration : 0;
  let metrics;
  try {
    metrics = await api(`/api/runs/${encodeURIComponent(run.name)}/metrics?since=${since}`);
  } catch (error) { $("run-title").textContent = error.message; return; }
  if (state.run !== run) return;
  run.records.push(...metrics.records);
  $("run-title").textContent = `${run.name}: ${metrics.game}, iteration ${metrics.iteration}`;
  const links = $("run-checkpoints");
  links.innerHTML = "Play a checkpoint: ";
  for (const file of metrics.checkpoints) {
    const link = document.createElement("a");
    link.textContent = file;
    link.href = `/?${query({ game: metrics.game, agent: `run:${run.name}/${file}` })}`;
    link.className = "checkpoint";
    links.appendChild(link);
  }
  drawRunPlots(run.records);
}

function drawRunPlots(records) {
  const iterations = records.map((r) => r.iteration);
  RUN_PLOTS.forEach((plot, index) => {
    const keys = plot.keys.filter((key) => records.some((r) => r[key] !== undefined));
    const data = [iterations, ...keys.map((key) => records.map((r) => r[key] ?? null))];
    let chart = state.runPlots[index];
    if (chart && chart.keys.join() !== keys.join()) { chart.plot.destroy(); chart = null; }
    if (!keys.length) return;
    if (!chart) {
      const holder = document.createElement("div");
      holder.className = "run-plot";
      holder.dataset.plot = plot.title;
      $("run-plots").appendChild(holder);
      const uplot = new uPlot({
        title: plot.title, width: 620, height: 220,
        scales: { x: { time: false } },
        axes: [{ label: "iteration (generation)", incrs: WHOLE_STEPS }, {}],
        series: [{ label: "iteration" }, ...keys.map((key, i) => ({
          label: key, stroke: COLOURS[i % COLOURS.length], width: 2, spanGaps: true,
          points: { show: true } }))],
      }, data, holder);
      state.runPlots[index] = { plot: uplot, keys };
      holder.dataset.points = String(iterations.length);
    } else {
      chart.plot.setData(data);
      chart.plot.root.parentElement.dataset.points = String(iterations.length);
    }
  });
}

// For the browser tests.
window.zeroplayPosition = () => state.position;
window.zeroplayEvals = () => state.evals;

start().catch((error) => { say(error.message); setStatus("error"); });
