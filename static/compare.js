// ACT-FLEX monitor: two jobs side by side (#compare=<id>,<id>): what they were asked, how they
// ended, their scores, plans, steps and model calls, one row per fact.
"use strict";

async function openComparison(ids) {
  $("job").hidden = true;
  $("compare").hidden = false;
  fill($("compare-body"), el("p", { class: "muted" }, "loading both jobs…"));
  try {
    const jobs = await Promise.all(ids.map((id) => getJSON(`/jobs/${id}`)));
    const traces = await Promise.all(ids.map((id) => getJSON(`/jobs/${id}/trace`)));
    fill($("compare-body"), comparisonTable(jobs, traces), stepsSideBySide(jobs));
  } catch (err) {
    fill($("compare-body"), el("p", { class: "error" }, `cannot compare: ${err.message}`));
  }
  $("compare").scrollIntoView({ block: "start" });
}

function closeComparison() {
  $("compare").hidden = true;
  if (current) $("job").hidden = false;
}

/** Model calls per module ("perception 2 · action 2"), their latency and tokens. */
function callSummary(trace) {
  const calls = modelCallsOf(trace);
  const per = new Map();
  for (const c of calls) per.set(c.module, (per.get(c.module) || 0) + 1);
  const ms = calls.reduce((s, c) => s + (c.latency_ms || 0), 0);
  const tokens = calls.reduce((s, c) => s + (c.tokens_in || 0) + (c.tokens_out || 0), 0);
  return { count: calls.length, rejected: calls.filter((c) => !c.ok).length, ms, tokens,
    modules: [...per].map(([m, n]) => `${m} ${n}`).join(" · ") };
}

// Trace rows of checks that ask no model (the plan against the camera and the drawing).
const CHECK_MODULES = ["reconcile", "goal_check"];
const modelCallsOf = (trace) => trace.filter((c) => !CHECK_MODULES.includes(c.module));

function comparisonTable(jobs, traces) {
  const calls = traces.map(callSummary);
  const metric = (j, k) => (j.result && j.result.metrics && k in j.result.metrics ? num(j.result.metrics[k]) : "–");
  const facts = [
    ["job", (j) => el("a", { href: `#job=${j.id}` }, el("code", {}, short(j.id)))],
    ["status", (j) => el("span", { class: `status-${statusClass(j)}` }, statusText(j))],
    ["task", (j) => j.task], ["product", (j) => j.scene], ["robot", (j) => j.robot],
    ["placement", (j) => JSON.stringify(j.placement || {})],
    ["models", (j) => Object.entries(j.models || {}).map(([k, v]) => `${k}: ${v}`).join(", ") || "defaults"],
    ["steps done", (j) => `${doneSteps(j)} of ${j.steps_planned}`],
    ["took (wall)", (j) => fmtDuration(duration(j))],
    ["simulated", (j) => `${num(j.sim_time, 1)} s`],
    ["score: cells", (j) => metric(j, "cells")], ["score: cells + case", (j) => metric(j, "cells_and_case")],
    ["score: all parts", (j) => metric(j, "all")],
    ["model calls", (j, i) => `${calls[i].count}${calls[i].rejected ? ` (${calls[i].rejected} rejected)` : ""}`],
    ["calls by module", (j, i) => calls[i].modules || "–"],
    ["model time", (j, i) => fmtMs(calls[i].ms)], ["tokens", (j, i) => String(calls[i].tokens)],
  ];
  return el("div", { class: "wide" }, el("table", { class: "compare" },
    el("tr", {}, el("th", {}, ""), jobs.map((j) => el("th", {}, `job ${short(j.id)}`))),
    facts.map(([name, cell]) => {
      const values = jobs.map((j, i) => cell(j, i));
      const same = values.every((v) => String(v.textContent ?? v) === String(values[0].textContent ?? values[0]));
      return el("tr", { class: same ? "same" : "differs" }, el("th", {}, name), values.map((v) => el("td", {}, v)));
    })));
}

function stepsSideBySide(jobs) {
  const n = Math.max(...jobs.map((j) => (j.steps || []).length));
  const rows = [];
  for (let i = 0; i < n; i += 1) {
    rows.push(el("tr", {}, el("th", {}, `step ${i + 1}`), jobs.map((j) => {
      const s = (j.steps || [])[i];
      if (!s) return el("td", { class: "muted" }, "–");
      return el("td", {}, `${s.label || s.text} `, el("span", { class: `status-${s.status}` }, s.status.replace("_", " ")),
        s.reason && s.reason !== s.status ? el("small", { class: "muted" }, ` · ${s.reason.replaceAll("_", " ")}`) : null,
        s.outcome ? el("small", { class: "muted" }, ` · ${num(s.outcome.sim_time, 1)} s`) : null);
    })));
  }
  return el("div", { class: "wide" }, el("h3", {}, "Steps"), el("table", { class: "compare" }, rows));
}

$("compare-close").addEventListener("click", () => { history.replaceState(null, "", current ? `#job=${current.id}` : "#"); closeComparison(); });
window.addEventListener("hashchange", () => {
  const match = location.hash.match(/^#compare=([0-9a-f]+),([0-9a-f]+)/);
  if (match) openComparison([match[1], match[2]]);
  else if (!$("compare").hidden) closeComparison();
});
