// The campaign's page: every run's progress and best fitness from the campaign's status events.
"use strict";

const $ = (id) => document.getElementById(id);

function el(tag, attributes = {}, text) {
  const node = document.createElement(tag);
  for (const [k, v] of Object.entries(attributes)) node.setAttribute(k, v);
  if (text !== undefined) node.textContent = text;
  return node;
}

function draw(campaign) {
  $("campaign-name").textContent = campaign.campaign;
  const runs = campaign.runs;
  const done = runs.reduce((n, r) => n + r.status.evaluations, 0);
  const expected = runs.reduce((n, r) => n + r.status.expected_evaluations, 0);
  const finished = runs.filter((r) => r.status.state === "finished").length;
  $("campaign-progress").textContent =
    `${finished} of ${runs.length} runs finished, ${done} of ${expected} evaluations`;
  const state = $("campaign-state");
  state.textContent = finished === runs.length ? "finished" : "running";
  state.className = finished === runs.length ? "finished" : "running";
  const body = $("runs");
  body.replaceChildren();
  for (const { weight, campaign_leases: leases, status: s } of runs) {
    const row = el("tr", { class: s.paused ? "paused" : s.state, "data-run": s.run });
    const name = el("td", { class: "name" });
    name.appendChild(el("a", { href: `/run/${encodeURIComponent(s.run)}/` }, s.run));
    row.appendChild(name);
    row.appendChild(el("td", {}, s.paused ? "paused: " + s.paused : s.state));
    const bar = el("span", { class: "bar", title: `${s.evaluations} of ${s.expected_evaluations}` });
    bar.appendChild(el("span", { style: `width: ${(100 * s.evaluations) / Math.max(s.expected_evaluations, 1)}%` }));
    const progress = el("td");
    progress.appendChild(bar);
    row.appendChild(progress);
    row.appendChild(el("td", {}, `${s.evaluations} / ${s.expected_evaluations}`));
    row.appendChild(el("td", {}, `${s.generation + 1} / ${s.generations}`));
    row.appendChild(el("td", {}, s.best.length ? s.best.map(([p, f]) => `${p} ${f.toFixed(1)}`).join(", ") : "-"));
    row.appendChild(el("td", {}, String(s.leased.length)));
    row.appendChild(el("td", {}, String(weight)));
    row.appendChild(el("td", {}, String(leases)));
    body.appendChild(row);
  }
}

const events = new EventSource("events");
events.addEventListener("campaign", (message) => draw(JSON.parse(message.data)));
events.onerror = () => { $("campaign-state").textContent = "dashboard unreachable, reconnecting"; $("campaign-state").className = "gone"; };
