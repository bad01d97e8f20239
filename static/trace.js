// ACT-FLEX monitor: the trace view. Model calls grouped by step, each with a latency bar on
// one shared time axis (a waterfall), and filters by module, status and model.
// Entries are built once and moved, never rebuilt, so an opened entry stays open.
"use strict";

const TRACE_FILTERS = ["module", "status", "model"];

/** Render the job's trace (all calls so far) into #trace. */
function renderTrace(trace) {
  const job = current;
  job.traceCalls = trace;
  job.traceNodes = job.traceNodes || new Map();
  for (const call of trace) {
    if (!job.traceNodes.has(call.id)) job.traceNodes.set(call.id, traceEntry(call));
  }
  updateFilterOptions(trace);
  const labels = new Map(((job.data && job.data.steps) || []).map((s) => [s.index, s.label || s.text]));
  const groups = new Map();  // "job" first, then steps in order
  for (const call of trace) {
    const key = call.step_index === null || call.step_index === undefined ? "job" : call.step_index;
    if (!groups.has(key)) groups.set(key, []);
    groups.get(key).push(call);
  }
  const span = timeSpan(trace);
  const sections = [...groups.entries()].map(([key, calls]) => {
    const total = calls.reduce((sum, c) => sum + (c.latency_ms || 0), 0);
    const title = key === "job" ? "Job: reading the drawing" : `Step ${key + 1}: ${labels.get(key) || ""}`;
    const section = traceGroup(job, key);
    fill(section.querySelector(".trace-group-head"), 
      el("b", {}, title), el("span", { class: "muted" }, ` · ${calls.length} call${calls.length === 1 ? "" : "s"} · ${fmtMs(total)}`),
      calls.some((c) => !c.ok) ? el("span", { class: "error" }, ` · ${calls.filter((c) => !c.ok).length} rejected`) : null);
    const body = section.querySelector(".trace-group-body");
    for (const call of calls) {
      const node = job.traceNodes.get(call.id);
      placeBar(node, call, span);
      body.append(node);  // moves it; keeps it open if it was
    }
    return section;
  });
  $("trace").replaceChildren(...sections);
  applyTraceFilters();
}

function traceGroup(job, key) {
  job.traceGroups = job.traceGroups || new Map();
  if (!job.traceGroups.has(key)) {
    job.traceGroups.set(key, el("details", { class: "trace-group", open: true, "data-group": key },
      el("summary", { class: "trace-group-head" }), el("div", { class: "trace-group-body" })));
  }
  return job.traceGroups.get(key);
}

const fmtMs = (ms) => (ms >= 1000 ? `${(ms / 1000).toFixed(2)} s` : `${ms.toFixed(ms < 10 ? 1 : 0)} ms`);

/** The trace's time axis: from the first call's start to the last call's end (Unix s). */
function timeSpan(trace) {
  let t0 = Infinity;
  let t1 = -Infinity;
  for (const c of trace) {
    t0 = Math.min(t0, c.created_at - (c.latency_ms || 0) / 1000);
    t1 = Math.max(t1, c.created_at);
  }
  return { t0, t1: Math.max(t1, t0 + 1e-3) };
}

/** Position the call's bar: it started latency before it was stored and lasted latency. */
function placeBar(node, call, span) {
  const bar = node.querySelector(".bar > i");
  const width = span.t1 - span.t0;
  const start = call.created_at - (call.latency_ms || 0) / 1000;
  bar.style.left = `${(100 * (start - span.t0)) / width}%`;
  bar.style.width = `${Math.max(0.4, (100 * (call.latency_ms || 0)) / 1000 / width)}%`;
}

function updateFilterOptions(trace) {
  const values = {
    module: [...new Set(trace.map((c) => c.module))],
    status: ["ok", "rejected"],
    model: [...new Set(trace.map((c) => modelName(c.provider, c.model)))],
  };
  for (const name of TRACE_FILTERS) {
    const select = $(`trace-${name}`);
    const have = [...select.options].map((o) => o.value);
    for (const v of values[name]) if (!have.includes(v)) select.add(new Option(v, v));
  }
}

function applyTraceFilters() {
  const want = Object.fromEntries(TRACE_FILTERS.map((n) => [n, $(`trace-${n}`).value]));
  let shown = 0;
  for (const section of $("trace").children) {
    let visible = 0;
    for (const node of section.querySelectorAll(".trace-entry")) {
      const ok = TRACE_FILTERS.every((n) => !want[n] || node.dataset[n] === want[n]);
      node.hidden = !ok;
      visible += ok ? 1 : 0;
    }
    section.hidden = visible === 0;
    shown += visible;
  }
  const total = (current.traceCalls || []).length;
  $("trace-count").textContent = shown === total ? `${total} calls` : `${shown} of ${total} calls`;
}
for (const name of TRACE_FILTERS) $(`trace-${name}`).addEventListener("change", applyTraceFilters);

function traceEntry(call) {
  const model = modelName(call.provider, call.model);
  const summary = el("summary", {},
    el("span", { class: "bar", title: `${fmtMs(call.latency_ms || 0)}` }, el("i")),
    el("code", {}, `#${call.id}`), " ", el("b", {}, call.module), ` · ${model} · `,
    `${fmtMs(call.latency_ms || 0)}`, call.attempt > 1 ? ` · attempt ${call.attempt}` : "",
    call.tokens_in || call.tokens_out ? ` · tokens ${call.tokens_in ?? "?"}/${call.tokens_out ?? "?"}` : "",
    call.repairs && call.repairs.length ? ` · ${call.repairs.length} repaired` : "",
    call.ok ? "" : el("span", { class: "error" }, " · REJECTED"),
    // A worker that died left this row; a later claim of the job redid its step.
    call.superseded ? el("span", { class: "muted", title: `made by claim ${call.claim} of the job, whose worker was lost; replay ignores it` }, ` · superseded (claim ${call.claim})`) : "");
  const d = el("details", { class: `trace-entry${call.ok ? "" : " rejected"}${call.superseded ? " superseded" : ""}`, "data-id": call.id,
    "data-module": call.module, "data-status": call.ok ? "ok" : "rejected", "data-model": model }, summary);
  d.addEventListener("toggle", () => {  // build the (large) body only when opened
    if (!d.open || d.dataset.filled) return;
    d.dataset.filled = "1";
    const block = (title, text) => [el("h5", {}, title), el("pre", {}, text ?? "–")];
    d.append(el("div", { class: "trace-body" },
      el("p", {}, el("a", { href: `/api/traces/${call.id}`, target: "_blank", rel: "noopener" }, `GET /api/traces/${call.id}`),
        ` · template ${call.template} v${call.template_version} · attempt ${call.attempt} · ${new Date(call.created_at * 1000).toLocaleTimeString()}`,
        call.options && Object.keys(call.options).length ? ` · options ${JSON.stringify(call.options)}` : ""),
      (call.image_hashes || []).length ? el("p", {}, "images: ", call.image_hashes.map((h) =>
        el("a", { href: `/api/blobs/${h}`, target: "_blank", rel: "noopener" },
          el("img", { class: "thumb", src: `/api/blobs/${h}`, alt: h.slice(0, 12), loading: "lazy" })))) : null,
      block("prompt", call.prompt),
      block("raw response", call.raw_response),
      block("parsed JSON", JSON.stringify(call.parsed, null, 2)),
      call.repairs && call.repairs.length ? block("repairs made before checking", call.repairs.join("\n")) : null,
      call.validation_errors && call.validation_errors.length ? block("validation errors", call.validation_errors.join("\n")) : null));
  });
  return d;
}
