// ACT-FLEX monitor: the trace view. A timeline of the job's spans (the OpenTelemetry export:
// the job, its steps, model calls, planning and motion) on a time axis with zoom, and below
// it every model call grouped by step, with filters by module, status and model.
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
    el("code", {}, `#${call.id}`), " ", el("b", {}, call.module), ` · ${model} · `,
    `${fmtMs(call.latency_ms || 0)}`, call.attempt > 1 ? ` · attempt ${call.attempt}` : "",
    call.tokens_in || call.tokens_out ? ` · tokens ${call.tokens_in ?? "?"}/${call.tokens_out ?? "?"}` : "",
    call.tokens_cached ? ` (${call.tokens_cached} cached)` : "",
    call.cost ? ` · ${fmtCost(call.cost)}` : "",
    // A max_tokens cut looks like broken JSON: say why the model stopped.
    call.finish_reason === "length" ? el("span", { class: "error", title: "the server cut the answer at max_tokens" }, " · cut at max_tokens")
      : call.finish_reason && call.finish_reason !== "stop" ? ` · stopped: ${call.finish_reason}` : "",
    call.response_model && call.response_model !== call.model ? el("span", { class: "muted", title: "the model the server says it served" }, ` · served ${call.response_model}`) : "",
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

// ---- the timeline: spans on a time axis ----------------------------------------------------

// What a span is, by the export's names and attributes: the colour and legend of its bar.
const SPAN_KINDS = [
  ["model", "model call", (s) => "gen_ai.operation.name" in s.attrs || "gen_ai.request.model" in s.attrs],
  ["planning", "planning", (s) => s.name.startsWith("plan ")],
  ["motion", "motion", (s) => s.name.startsWith("motion ")],
  ["step", "step", (s) => s.name.startsWith("step ")],
  ["job", "job", (s) => !s.parent],
  ["check", "check", () => true],
];

/** The OTLP/JSON document's spans, flat: name, times (s), parent, attributes, kind. */
function otelSpans(doc) {
  const spans = [];
  for (const rs of doc.resourceSpans || []) {
    for (const ss of rs.scopeSpans || []) {
      for (const sp of ss.spans || []) {
        const attrs = {};
        for (const a of sp.attributes || []) attrs[a.key] = Object.values(a.value || {})[0];
        const span = { id: sp.spanId, parent: sp.parentSpanId || null, name: sp.name, attrs,
          start: Number(sp.startTimeUnixNano) / 1e9, end: Number(sp.endTimeUnixNano) / 1e9,
          error: sp.status && sp.status.code === 2 };
        span.kind = SPAN_KINDS.find(([, , test]) => test(span))[0];
        spans.push(span);
      }
    }
  }
  return spans;
}

/** Spans in tree order (each after its parent, siblings by start), with their depth. */
function treeOrder(spans) {
  const children = new Map();
  for (const s of spans) {
    if (!children.has(s.parent)) children.set(s.parent, []);
    children.get(s.parent).push(s);
  }
  const ids = new Set(spans.map((s) => s.id));
  const out = [];
  const visit = (s, depth) => {
    out.push({ ...s, depth });
    for (const c of (children.get(s.id) || []).sort((a, b) => a.start - b.start)) visit(c, depth + 1);
  };
  for (const root of spans.filter((s) => !s.parent || !ids.has(s.parent)).sort((a, b) => a.start - b.start)) visit(root, 0);
  return out;
}

/** A tick step of 1, 2 or 5 times a power of ten giving about `n` ticks over `width` s. */
function tickStep(width, n = 6) {
  const raw = width / n;
  const p = 10 ** Math.floor(Math.log10(raw));
  return [1, 2, 5, 10].map((m) => m * p).find((v) => v >= raw);
}

const fmtS = (s) => (Math.abs(s) >= 10 ? `${s.toFixed(0)} s` : Math.abs(s) >= 1 ? `${s.toFixed(1)} s` : `${(s * 1000).toFixed(0)} ms`);

/** Draw the timeline of `doc` (the job's OTel export) in the view window `job.spanView`. */
function renderSpans(doc) {
  const job = current;
  job.spanDoc = doc;
  const rows = treeOrder(otelSpans(doc));
  const box = $("span-timeline");
  if (!rows.length) { fill(box, el("p", { class: "muted" }, "no spans yet")); return; }
  const t0 = Math.min(...rows.map((r) => r.start));
  const t1 = Math.max(...rows.map((r) => r.end), t0 + 1e-3);
  const view = job.spanView || { from: 0, to: t1 - t0 };
  const width = Math.max(1e-3, view.to - view.from);
  const pct = (t) => (100 * (t - t0 - view.from)) / width;
  const step = tickStep(width);
  const ticks = [];
  for (let t = Math.ceil(view.from / step) * step; t <= view.to + 1e-9; t += step) {
    ticks.push(el("span", { class: "tick", style: `left:${pct(t + t0)}%` }, fmtS(t)));
  }
  const used = new Set(rows.map((r) => r.kind));
  fill(box,
    el("div", { class: "span-legend" }, SPAN_KINDS.filter(([k]) => used.has(k)).map(([k, words]) =>
      el("span", { class: `span-key span-${k}` }, words)),
    el("span", { class: "muted" }, ` · ${fmtS(view.from)} – ${fmtS(view.to)} of ${fmtS(t1 - t0)} (wall clock)`)),
    el("div", { class: "span-row span-axis" }, el("span", { class: "span-name" }, "time from the job's start"),
      el("span", { class: "span-track" }, ticks)),
    rows.map((r) => {
      const left = Math.max(0, pct(r.start));
      const right = Math.min(100, pct(r.end));
      const dur = r.end - r.start;
      const bar = right >= 0 && left <= 100
        ? el("i", { class: `span-bar span-${r.kind}${r.error ? " span-error" : ""}`,
          style: `left:${left}%;width:${Math.max(0.3, right - left)}%` }) : null;
      return el("div", { class: "span-row", title: `${r.name}: ${fmtS(dur)} from ${fmtS(r.start - t0)}`,
        onclick: () => zoomSpans({ from: r.start - t0, to: Math.max(r.end - t0, r.start - t0 + 1e-3) }) },
      el("span", { class: "span-name", style: `padding-left:${r.depth * 0.9}em` }, r.name),
      el("span", { class: "span-track" }, bar, el("small", { class: "span-dur" }, fmtS(dur))));
    }));
  job.spanExtent = t1 - t0;
}

/** Show `view` ({from, to} in seconds from the job's start), or everything when null. */
function zoomSpans(view) {
  const job = current;
  if (!job || !job.spanDoc) return;
  const full = job.spanExtent || 1;
  if (view) {
    const pad = 0.05 * (view.to - view.from);
    view = { from: Math.max(0, view.from - pad), to: Math.min(full, view.to + pad) };
  }
  job.spanView = view;
  renderSpans(job.spanDoc);
}

/** Zoom by `factor` about the middle of the window (2: in, 0.5: out). */
function zoomBy(factor) {
  const job = current;
  if (!job || !job.spanDoc) return;
  const full = job.spanExtent || 1;
  const v = job.spanView || { from: 0, to: full };
  const mid = (v.from + v.to) / 2;
  const half = Math.min(full, (v.to - v.from) / factor) / 2;
  job.spanView = { from: Math.max(0, mid - half), to: Math.min(full, mid + half) };
  renderSpans(job.spanDoc);
}
$("span-zoom-in").addEventListener("click", () => zoomBy(2));
$("span-zoom-out").addEventListener("click", () => zoomBy(0.5));
$("span-zoom-fit").addEventListener("click", () => zoomSpans(null));

// ---- a job's model calls in sums ----------------------------------------------------------

const fmtCost = (c) => (c >= 0.01 ? `$${c.toFixed(2)}` : `$${c.toPrecision(2)}`);

/** The job's model calls by module: the result's totals once it ended, else summed from the
 *  trace rows so far (checks that ask no model left out). */
function renderCallTotals(job, trace) {
  const totals = (job.result && job.result.model_calls) || sumCalls(trace || []);
  const rows = Object.entries(totals.by_module || {});
  if (!rows.length) { fill($("call-totals"), el("p", { class: "muted" }, "no model calls yet")); return; }
  const cell = (v, f = String) => el("td", { class: "num" }, v === null || v === undefined ? "–" : f(v));
  const line = (name, u, cls) => el("tr", { class: cls }, el("td", {}, name), cell(u.calls), cell(u.tokens_in),
    cell(u.tokens_out), cell(u.tokens_cached), cell(u.cost, fmtCost), cell(u.latency_ms, fmtMs));
  fill($("call-totals"), el("div", { class: "wide" }, el("table", { class: "calls" },
    el("tr", {}, ["module", "calls", "tokens in", "out", "cached", "cost", "latency"].map((h) => el("th", {}, h))),
    rows.map(([m, u]) => line(m, u)), line("all", totals, "total"))),
  job.result && job.result.model_calls ? null : el("p", { class: "muted" }, "so far, from the trace"));
}

function sumCalls(trace) {
  const keys = ["tokens_in", "tokens_out", "tokens_cached", "cost", "latency_ms"];
  const add = (u, c) => {
    u.calls += 1;
    for (const k of keys) if (c[k] !== null && c[k] !== undefined) u[k] = (u[k] || 0) + c[k];
  };
  const total = { calls: 0, by_module: {} };
  for (const c of modelCallsOf(trace)) {
    add(total, c);
    add(total.by_module[c.module] = total.by_module[c.module] || { calls: 0 }, c);
  }
  return total;
}
