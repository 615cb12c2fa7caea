// The dashboard's page: state from the server's events, drawn as plain DOM and SVG.
"use strict";

const run = { config: null, evaluations: [], generations: [], status: null, presence: null };
const seen = new Set();
const SVG = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

function el(tag, attributes = {}, text) {
  const node = tag.startsWith("svg:") ? document.createElementNS(SVG, tag.slice(4)) : document.createElement(tag);
  for (const [k, v] of Object.entries(attributes)) node.setAttribute(k, v);
  if (text !== undefined) node.textContent = text;
  return node;
}

const fixed = (v, digits) => (v === null || v === undefined ? "-" : Number(v).toFixed(digits));

// Round ticks over [low, high]: steps of 1, 2 or 5 times a power of ten, about `count` of them.
function niceTicks(low, high, count) {
  const raw = (high - low) / Math.max(count, 1);
  const power = Math.pow(10, Math.floor(Math.log10(raw || 1)));
  const step = [1, 2, 5, 10].map((m) => m * power).find((s) => s >= raw) || raw;
  const ticks = [];
  for (let v = Math.floor(low / step) * step; v <= high + step * 1e-9; v += step) ticks.push(Number(v.toPrecision(12)));
  if (ticks[ticks.length - 1] < high) ticks.push(ticks[ticks.length - 1] + step);
  return { ticks, step, digits: Math.max(0, -Math.floor(Math.log10(step))) };
}

function populations() {
  return run.config && run.config.populations === "single" ? ["single"] : ["forward", "backward"];
}

// The fitness an evaluation gave each population's individual, as the evolution ranked it.
function fitnessIn(e, population) {
  if (population === "single") return e.outcome.combined;
  if (population === "backward") return e.outcome.backward ? e.outcome.backward.fitness : null;
  return e.outcome.forward.fitness;
}

function addEvaluation(e) {
  if (seen.has(e.seq)) return;
  seen.add(e.seq);
  run.evaluations.push(e);
  const o = e.outcome;
  const row = el("tr", { "data-seq": e.seq, "data-generation": e.generation });
  const cells = [e.seq, e.generation, e.job_id, e.worker, fixed(o.forward.fitness, 1),
    o.backward ? fixed(o.backward.fitness, 1) : "-", fixed(o.combined, 1), fixed(o.forward.xdot_mm_s, 1),
    fixed(o.forward.dy_mm, 1), fixed(o.forward.dphi_rad, 3), Number(o.forward.zddot).toExponential(2),
    fixed(o.forward.p_blind, 3)];
  for (const c of cells) row.appendChild(el("td", {}, String(c)));
  if (o.aborted) row.title = "aborted: " + o.aborted.reason;
  row.addEventListener("click", () => startReplay(e.seq));
  $("evaluations").appendChild(row);
  const box = $("evaluations-box");
  box.scrollTop = box.scrollHeight;
}

function drawFitness() {
  const svg = $("fitness-chart");
  svg.replaceChildren();
  const names = populations();
  const width = 640 / names.length, height = 300, left = 46, bottom = 26, top = 18;
  const generations = run.status ? run.status.generations : (run.config ? run.config.generations : 10);
  names.forEach((population, p) => {
    const values = run.evaluations.map((e) => fitnessIn(e, population)).filter((v) => v !== null);
    const lines = run.generations.filter((s) => s.population === population).sort((a, b) => a.generation - b.generation);
    lines.forEach((s) => values.push(s.best_fitness, s.mean_fitness));
    const { ticks, digits } = niceTicks(Math.min(...values, 0), Math.max(...values, 1), 5);
    const low = ticks[0], high = ticks[ticks.length - 1];
    const x0 = p * width + left, x1 = (p + 1) * width - 8;
    const x = (g) => x0 + ((g + 0.5) / Math.max(generations, 1)) * (x1 - x0);
    const y = (v) => top + (1 - (v - low) / (high - low)) * (height - top - bottom);
    svg.appendChild(el("svg:text", { x: x0, y: 12 }, population + " population: F(P) per generation"));
    for (const v of ticks) {
      svg.appendChild(el("svg:line", { x1: x0 - 3, y1: y(v), x2: x1, y2: y(v), stroke: "#eee" }));
      svg.appendChild(el("svg:text", { x: x0 - 5, y: y(v) + 4, "text-anchor": "end" }, v.toFixed(digits)));
    }
    svg.appendChild(el("svg:line", { x1: x0, y1: y(low), x2: x1, y2: y(low), stroke: "#888" }));
    svg.appendChild(el("svg:line", { x1: x0, y1: top, x2: x0, y2: y(low), stroke: "#888" }));
    // A generation label every 1, 2, 5, 10... generations, however many there are.
    const every = Math.max(1, Math.round(niceTicks(0, generations, 10).step));
    for (let g = 0; g < generations; g += every) {
      svg.appendChild(el("svg:text", { x: x(g), y: height - 8, "text-anchor": "middle" }, String(g)));
    }
    const line = (pick, color) => {
      if (lines.length === 0) return;
      const points = lines.map((s) => `${x(s.generation)},${y(pick(s))}`).join(" ");
      svg.appendChild(el("svg:polyline", { points, fill: "none", stroke: color, "stroke-width": 2 }));
    };
    line((s) => s.best_fitness, "#2ca02c");
    line((s) => s.mean_fitness, "#9467bd");
    const dots = p ? "#d62728" : "#1f77b4";
    const inGeneration = {};
    for (const e of run.evaluations) {
      const v = fitnessIn(e, population);
      if (v === null) continue;
      const k = (inGeneration[e.generation] = (inGeneration[e.generation] || 0) + 1);
      const dx = ((k % 9) - 4) * 3;
      const dot = el("svg:circle", { cx: x(e.generation) + dx, cy: y(v), r: 3.5, fill: dots,
        "fill-opacity": 0.75, class: "point", "data-seq": e.seq });
      dot.appendChild(el("svg:title", {}, `#${e.seq} ${e.job_id}: ${v.toFixed(1)}`));
      svg.appendChild(dot);
    }
    // The legend: what the two lines and the dots are.
    const legend = [["line", "#2ca02c", "best of the generation"], ["line", "#9467bd", "mean of the generation"],
      ["dot", dots, "one evaluation"]];
    legend.forEach(([kind, color, label], i) => {
      const ly = top + 8 + i * 14, lx = x1 - 140;
      if (kind === "line") svg.appendChild(el("svg:line", { x1: lx, y1: ly, x2: lx + 16, y2: ly, stroke: color, "stroke-width": 2 }));
      else svg.appendChild(el("svg:circle", { cx: lx + 8, cy: ly, r: 3.5, fill: color, "fill-opacity": 0.75 }));
      svg.appendChild(el("svg:text", { x: lx + 22, y: ly + 4, class: "legend" }, label));
    });
  });
}

function drawStatus() {
  const s = run.status, presence = run.presence;
  const state = $("run-state");
  if (s) {
    $("run-name").textContent = s.run;
    $("progress").textContent = `generation ${s.generation + 1} of ${s.generations}, ` +
      `${s.evaluations} of ${s.expected_evaluations} evaluations` +
      (s.best.length ? "; best " + s.best.map(([n, f]) => `${n} ${f.toFixed(1)}`).join(", ") : "");
    $("optimizer").textContent = optimizerLine(s.optimizer);
  }
  let text = "waiting for the coordinator", cls = "";
  if (s && s.state === "finished") { text = "finished"; cls = "finished"; }
  else if (presence && !presence.coordinator && s) { text = "coordinator gone"; cls = "gone"; }
  else if (s && s.paused) { text = "paused: " + s.paused; cls = "gone"; }
  else if (s) { text = "running"; cls = "running"; }
  state.textContent = text;
  state.className = cls;
  for (const row of $("evaluations").children) {
    row.classList.toggle("current", s !== null && Number(row.dataset.generation) === s.generation);
  }
}

// The optimizer and what it is at: "cmaes: forward sigma 0.028, backward sigma 0.031".
function optimizerLine(optimizer) {
  if (!optimizer) return "";
  const values = optimizer.state.map((v) => `${v.population} ${v.name} ${v.value.toPrecision(3)}`);
  return optimizer.method + (values.length ? ": " + values.join(", ") : "");
}

function drawFarm() {
  const presence = run.presence || { clients: [], robots: [], coordinator: false };
  const finished = run.status && run.status.state === "finished";
  $("coordinator").textContent = "coordinator: " +
    (presence.coordinator ? "serving" : finished ? "gone, its run finished" : "not seen");
  const doing = {};
  for (const lease of (run.status && run.status.leased) || []) (doing[lease.worker] ||= []).push(lease.job_id);
  const names = new Set([...presence.clients, ...Object.keys(doing)]);
  const list = $("workers");
  list.replaceChildren();
  for (const name of [...names].sort()) {
    const alive = presence.clients.includes(name);
    const what = doing[name] ? "evaluating " + doing[name].join(", ") : "waiting for a job";
    list.appendChild(el("li", { class: alive ? "" : "dead", "data-worker": name }, `${name}: ${what}`));
  }
  $("robots").textContent = `robots: ${presence.robots.length ? presence.robots.join(", ") : "none seen"}`;
}

// A parameter set's genes, in the order of the genes' names (Table 1, then the lift phases, then T).
function genesOf(gait) {
  return [gait.x_f, gait.y_f, gait.z_f, gait.x_h, gait.y_h, gait.z_h, gait.h_f, gait.h_h, gait.tilt_f, gait.tilt_h,
    gait.gp_f, gait.gp_h, ...gait.lift_phase, gait.step_frames];
}

// Each gene to 0.2 % of its range: finer than any mutation (at most 6 %), without noise digits.
const geneDigits = ([low, high]) => Math.max(0, Math.ceil(-Math.log10((high - low) * 0.002)));

let genes = null;
fetch("genes").then((r) => r.json()).then((g) => { genes = g; scheduleRedraw(); }).catch(() => {});

function drawBest() {
  const box = $("best");
  box.replaceChildren();
  const sets = [];
  for (const population of populations()) {
    let best = null;
    for (const e of run.evaluations) {
      const v = fitnessIn(e, population);
      if (v !== null && (best === null || v > best.v)) best = { v, e };
    }
    if (!best || !best.e.job) continue;
    const gait = population === "backward" ? best.e.job.backward_gait : best.e.job.forward_gait;
    sets.push({ population, fitness: best.v, seq: best.e.seq, genes: genesOf(gait) });
  }
  if (!genes || sets.length === 0) return;
  const known = run.config && run.config.known_gait ? genesOf(run.config.known_gait) : genes.known;
  const table = el("table", { id: "genes" });
  const head = el("tr");
  head.appendChild(el("th", {}, "gene"));
  head.appendChild(el("th", {}, "known"));
  for (const s of sets) {
    head.appendChild(el("th", { title: `evaluation #${s.seq}` }, `best ${s.population} (F ${s.fitness.toFixed(1)})`));
  }
  table.appendChild(head);
  genes.names.forEach((name, i) => {
    const digits = geneDigits(genes.bounds[i]);
    const range = genes.bounds[i][1] - genes.bounds[i][0];
    const row = el("tr");
    row.appendChild(el("th", { title: `bounds ${genes.bounds[i][0]} to ${genes.bounds[i][1]}` }, name));
    row.appendChild(el("td", {}, known[i].toFixed(digits)));
    for (const s of sets) {
      const change = (100 * (s.genes[i] - known[i])) / range;
      const cell = el("td", { title: `${change >= 0 ? "+" : ""}${change.toFixed(1)} % of the range from the known set` },
        s.genes[i].toFixed(digits));
      if (Math.abs(change) >= 1) cell.className = change > 0 ? "up" : "down";
      row.appendChild(cell);
    }
    table.appendChild(row);
  });
  box.appendChild(table);
  box.appendChild(el("div", { class: "note" },
    "T in motor frames of 8 ms; shaded: moved by 1 % of the gene's range or more from the known set (hover for how far)"));
}

let redraw = null;
function scheduleRedraw() {
  if (redraw) return;
  redraw = requestAnimationFrame(() => { redraw = null; drawFitness(); drawStatus(); drawFarm(); drawBest(); });
}

// Relative addresses: the same page serves a run at / and a run of a campaign at /run/RUN/.
const events = new EventSource("events");
const on = (name, take) => events.addEventListener(name, (message) => { take(JSON.parse(message.data)); scheduleRedraw(); });
on("config", (m) => { run.config = m; delete run.config.type; });
on("evaluation", (m) => addEvaluation(m));
on("generation", (m) => {
  if (!run.generations.some((s) => s.generation === m.generation && s.population === m.population)) run.generations.push(m);
});
on("status", (m) => { run.status = m; });
on("presence", (m) => { run.presence = m; });
events.onerror = () => { $("run-state").textContent = "dashboard unreachable, reconnecting"; $("run-state").className = "gone"; };

// Replay: the job is run again on the server, then played here frame by frame.
let playing = null;
async function startReplay(seq) {
  if (playing) clearInterval(playing.timer);
  $("replay-title").textContent = `of evaluation #${seq}`;
  $("replay-status").textContent = "running the job again";
  $("replay-again").disabled = true;
  let replay;
  try {
    const response = await fetch(`api/replay/${seq}`);
    if (!response.ok) throw new Error(await response.text());
    replay = await response.json();
  } catch (error) {
    $("replay-status").textContent = "cannot replay: " + error.message;
    return;
  }
  play(replay);
  $("replay-again").onclick = () => play(replay);
  $("replay-again").disabled = false;
}

function play(replay) {
  if (playing) clearInterval(playing.timer);
  const svg = $("replay-course");
  svg.replaceChildren();
  const frames = replay.frames;
  const all = frames.flatMap((f) => [f.path, f.truth]);
  const xs = all.map((p) => p[0]), ys = all.map((p) => p[1]);
  const [minX, maxX, minY, maxY] = [Math.min(...xs), Math.max(...xs), Math.min(...ys), Math.max(...ys)];
  const scale = Math.min(620 / (maxX - minX + 1), 240 / (maxY - minY + 1));
  const px = (p) => `${10 + (p[0] - minX) * scale},${250 - (p[1] - minY) * scale}`;
  const path = (points, color, width) => svg.appendChild(el("svg:polyline",
    { points: points.map(px).join(" "), fill: "none", stroke: color, "stroke-width": width }));
  path(frames.map((f) => f.path), "#aaa", 3);
  const truth = path([], "#1f77b4", 2), estimate = path([], "#ff7f0e", 1);
  const robot = svg.appendChild(el("svg:circle", { r: 5, fill: "#1f77b4" }));
  let k = 0, image = -1;
  playing = { timer: setInterval(() => {
    if (k >= frames.length) {
      clearInterval(playing.timer);
      $("replay-status").textContent = `done: F = ${replay.outcome.combined.toFixed(1)}`;
      return;
    }
    const f = frames[k];
    truth.setAttribute("points", frames.slice(0, k + 1).map((g) => px(g.truth)).join(" "));
    estimate.setAttribute("points", frames.slice(0, k + 1).filter((g) => g.estimate).map((g) => px(g.estimate)).join(" "));
    const [cx, cy] = px(f.truth).split(",");
    robot.setAttribute("cx", cx); robot.setAttribute("cy", cy);
    let latest = image;
    while (latest + 1 < replay.image_times.length && replay.image_times[latest + 1] <= f.t + 1e-9) latest++;
    if (latest !== image && latest >= 0) { image = latest; $("replay-image").src = `api/replay/${replay.seq}/image/${image}`; }
    $("replay-frame").textContent = `frame ${k + 1} / ${frames.length}, ${f.part.toLowerCase()} part, t = ${f.t.toFixed(2)} s`;
    $("replay-frame").dataset.frame = k + 1;
    $("replay-status").textContent = "playing";
    k += 1;
  }, 1000 / 30) };
}

// `?replay=SEQ` in the address replays that evaluation at once: a link to share a replay.
const wanted = Number(new URLSearchParams(location.search).get("replay"));
if (location.pathname.startsWith("/run/")) $("campaign-link").hidden = false;
if (wanted > 0) startReplay(wanted);
