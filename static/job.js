// ACT-FLEX monitor: following one job: its event stream, the controls, the job rendered.
"use strict";

// ---- following one job ---------------------------------------------------------------------

function openJob(id, scroll = false) {
  // On a narrow screen the job sits below the form and the list: bring it into view.
  const reveal = () => { if (scroll) $("job").scrollIntoView({ block: "start" }); };
  if (current && current.id === id) { reveal(); return; }
  if (current) closeStream(current);
  current = { id, lastSeq: 0, source: null, retries: 0, ended: false, traceIds: new Set(),
    stepSigs: new Map(), stepNodes: new Map(), prompts: true, promptSig: "", events: 0,
    traceDirty: true };
  history.replaceState(null, "", `#job=${id}`);
  $("job").hidden = false;
  $("compare").hidden = true;
  $("job-id").textContent = id;
  for (const box of ["steps", "trace", "timeline", "event-log", "span-timeline"]) $(box).replaceChildren();
  for (const name of TRACE_FILTERS) $(`trace-${name}`).length = 1;  // only "all" until calls arrive
  $("control-status").textContent = "";
  $("outcome").hidden = true;
  $("job-doing").hidden = true;
  $("prompt-note").hidden = true;
  $("prompts").hidden = true;
  $("event-count").textContent = "";
  for (const row of document.querySelectorAll(".job-row")) row.classList.toggle("selected", row.dataset.id === id);
  showViewer(id);
  connect();
  refreshJob();
  reveal();
  // The job list and the job's own content arrive after this: keep the job in view as
  // they do, for a moment (not for good: the person may scroll away).
  if (scroll) {
    current.reveal = true;
    setTimeout(() => { if (current) current.reveal = false; }, 3000);
  }
}

function keepRevealed() {
  if (current && current.reveal) $("job").scrollIntoView({ block: "start" });
}

// A browser that draws WebGL in software (no GPU: SwiftShader, llvmpipe) pays per pixel for each
// frame of the 3D view, and the live view is as late as a frame takes to draw: at 1450 x 520 px
// about 0.13 s on two shared cores, at a quarter of the pixels 0.07 s. Such a browser renders
// the view at most SOFTWARE_PIXELS pixels (viser's fixedDpr); with a GPU it stays sharp.
const SOFTWARE_PIXELS = 200000;
let softwareGL = null;

function drawsInSoftware() {
  if (softwareGL === null) {
    softwareGL = false;
    try {
      const gl = document.createElement("canvas").getContext("webgl");
      const info = gl && gl.getExtension("WEBGL_debug_renderer_info");
      const renderer = info ? String(gl.getParameter(info.UNMASKED_RENDERER_WEBGL)) : "";
      softwareGL = /swiftshader|llvmpipe|softpipe|software/i.test(renderer);
      const lose = gl && gl.getExtension("WEBGL_lose_context");
      if (lose) lose.loseContext();  // a probe only: give the context back at once
    } catch (e) {
      softwareGL = false;
    }
  }
  return softwareGL;
}

/** "&fixedDpr=..." for the 3D view when this browser draws in software and the view is large. */
function viewerResolution(frame) {
  if (!drawsInSoftware()) return "";
  const pixels = Math.max(1, frame.clientWidth * frame.clientHeight);
  const dpr = Math.min(window.devicePixelRatio || 1, Math.sqrt(SOFTWARE_PIXELS / pixels));
  return dpr < (window.devicePixelRatio || 1) ? `&fixedDpr=${dpr.toFixed(2)}` : "";
}

function showViewer(id) {
  const on = viewerInfo && viewerInfo.enabled;
  $("viewer").hidden = !on;
  $("viewer-link").hidden = !on;
  $("viewer-off").hidden = !!on;
  if (!on) return;
  // The websocket path picks the job.
  const base = viewerBase();
  const url = `http://${base}/?websocket=ws://${base}${viewerInfo.job_path}${id}`;
  whileLoading($("viewer-holder"), `job=${id}`, () => { $("viewer").src = embedded(url, $("viewer")); });
  $("viewer-link").href = url;
}

// Below this width the 3D view's panel starts folded (it covered two thirds of the cell).
const FOLD_PANEL_PX = 700;

/** The 3D view's URL for an embedded frame: the panel folded in a narrow frame, the
 *  resolution capped where WebGL is drawn in software. */
function embedded(url, frame) {
  const folded = frame.clientWidth && frame.clientWidth < FOLD_PANEL_PX;
  const withPanel = folded ? url.replace(/(\?websocket=[^&]*)/, "$1?panel=folded") : url;
  return withPanel + viewerResolution(frame);
}

/** HOST:PORT of the 3D view: another port on the host this page came from. */
function viewerBase() {
  const host = location.hostname.includes(":") ? `[${location.hostname}]` : location.hostname;
  return `${host}:${viewerInfo.port}`;
}

function setConn(text, cls) {
  $("conn").textContent = text;
  $("conn").className = `conn ${cls}`;
}

function closeStream(job) {
  if (job.source) job.source.close();
  job.source = null;
  clearTimeout(job.reconnectTimer);
}

/** Open the event stream after the last event seen (so a reconnect misses nothing). */
async function connect() {
  const job = current;
  let types;
  try {
    types = await listenedTypes();
  } catch (err) {
    if (current !== job) return;
    setConn(`error: ${err.message}; retrying`, "retry");
    clearTimeout(job.reconnectTimer);
    job.reconnectTimer = setTimeout(() => { if (current === job) connect(); }, 2000);
    return;
  }
  if (current !== job) return;  // another job was opened meanwhile
  closeStream(job);
  const source = new EventSource(`/api/jobs/${job.id}/events?after=${job.lastSeq}`);
  job.source = source;
  source.onopen = () => { job.retries = 0; setConn("live", "live"); };
  const onEvent = (e) => {
    if (current !== job) return;
    const seq = Number(e.lastEventId);
    if (seq && seq <= job.lastSeq) return;  // already seen (a replay after reconnecting)
    job.lastSeq = seq || job.lastSeq;
    let data = {};
    try { data = JSON.parse(e.data); } catch (_) { /* keep-alive or malformed */ }
    logEvent(e.type, data);
    showDoing(job, e.type, data.data || {});
    if (e.type === "model_call") job.traceDirty = true;
    scheduleRefresh();
  };
  for (const type of types) source.addEventListener(type, onEvent);
  source.addEventListener("end", () => {
    job.ended = true;
    closeStream(job);
    setConn(`ended · ${job.lastSeq} events`, "ended");
    job.traceDirty = true;
    refreshJob();
    refreshJobs();
  });
  source.onerror = () => {
    if (current !== job || job.ended) return;
    // The browser retries by itself (sending Last-Event-ID) unless the stream is closed for
    // good (e.g. the server answered with an error while restarting): then we reopen it.
    if (source.readyState === EventSource.CLOSED) {
      job.retries += 1;
      const delay = Math.min(10000, 500 * 2 ** Math.min(job.retries, 5));
      setConn(`reconnecting in ${(delay / 1000).toFixed(1)} s (after event ${job.lastSeq})`, "retry");
      job.reconnectTimer = setTimeout(() => { if (current === job) connect(); }, delay);
    } else {
      setConn(`reconnecting (after event ${job.lastSeq})`, "retry");
    }
  };
}

function logEvent(type, payload) {
  const data = payload.data || {};
  const bits = [];
  if (data.step !== undefined && data.step !== null) bits.push(`step ${data.step + 1}`);
  for (const key of ["status", "module", "reason", "text"]) if (data[key]) bits.push(`${data[key]}`);
  if (type === "job.halted" && data.latency_ms !== null && data.latency_ms !== undefined) {
    bits.push(`${Math.round(data.latency_ms)} ms after the request, during ${data.phase}`);
  }
  current.events += 1;
  $("event-count").textContent = `(${current.events}, last #${current.lastSeq})`;
  $("event-log").prepend(el("li", {}, el("code", {}, `#${payload.seq ?? "?"}`), ` ${type} `,
    el("span", { class: "muted" }, bits.join(" · "))));
  while ($("event-log").children.length > 200) $("event-log").lastChild.remove();
}

let refreshTimer = null;
function scheduleRefresh() {
  if (!refreshTimer) refreshTimer = setTimeout(() => { refreshTimer = null; refreshJob(); }, 250);
}

async function refreshJob() {
  const job = current;
  if (!job) return;
  try {
    const data = await getJSON(`/jobs/${job.id}`);
    if (current !== job) return;
    renderJob(data);
    if (job.traceDirty) {
      job.traceDirty = false;
      const [trace, spans] = await Promise.all([getJSON(`/jobs/${job.id}/trace`),
        getJSON(`/jobs/${job.id}/trace?format=otel`)]);
      if (current === job) { renderTrace(trace); renderSpans(spans); renderCallTotals(data, trace); }
    }
    await refreshPrompts(job, data);
  } catch (err) {
    if (current === job) setConn(`error: ${err.message}`, "retry");
  }
}

// ---- goal control: pause, resume, safety stop, cancel -------------------------------------

const CONTROL_STATES = { pause: ["queued", "running"], resume: ["paused"], stop: ["queued", "running", "paused"],
  cancel: ["queued", "running", "paused"] };
// What a request waits for before it takes effect, said at once when the button is pressed.
const PENDING_TEXT = {
  pause: "pause requested: waits for the current step to end",
  stop: "safety stop requested: the arm halts at once, the job then parks",
  cancel: "cancel requested: waits for the current step to end",
};
const DONE_TEXT = { pause: "paused", resume: "resumed: queued for a worker", stop: "stopped",
  cancel: "cancelled" };
// Once a resumed job runs again the note says so, instead of still "queued for a worker".
const RUNNING_AGAIN = "resumed: a worker took it up";

for (const button of document.querySelectorAll("#controls button")) {
  button.addEventListener("click", async () => {
    const job = current;
    const action = button.dataset.action;
    job.ack = { action, text: PENDING_TEXT[action] || `${action}…` };
    showControlStatus(job, job.data);
    if (action === "stop" && job.data && job.data.status === "running") {
      // "stopping" the moment the button is pressed, not once the answer is back.
      $("job-status").textContent = "stopping";
      $("job-status").className = "badge status-paused";
    }
    try {
      const data = await (await api(`/jobs/${job.id}/${action}`, { method: "POST" })).json();
      // A queued job pauses or cancels at once; a running one reports the pending request.
      if (action === "resume" || !(data.requests || []).includes(action)) {
        job.ack = { action, text: DONE_TEXT[action], done: true };
      }
      if (current === job) renderJob(data);
    } catch (err) {
      job.ack = { action, text: `${action} refused: ${err.message}`, error: true };
      showControlStatus(job, job.data);
    }
    scheduleRefresh();
  });
}

/** The controls' note: pending requests from the server, else the last button's answer.
 *  Cleared once the job has ended (a pause the job never reached says nothing then). */
function showControlStatus(job, data) {
  const out = $("control-status");
  const pending = (data && data.requests) || [];
  let text = "";
  let error = false;
  if (data && TERMINAL.includes(data.status)) {
    job.ack = null;
  } else if (pending.length) {
    text = pending.map((r) => PENDING_TEXT[r] || `${r} requested`).join(" · ");
  } else if (job.ack) {
    // The job has acted on the request (it is no longer running): say what it did.
    if (!job.ack.done && !job.ack.error && data && data.status !== "running") {
      job.ack = { action: job.ack.action, text: DONE_TEXT[job.ack.action], done: true };
    }
    if (job.ack.action === "resume" && job.ack.done && data && data.status === "running") {
      job.ack.text = RUNNING_AGAIN;
    }
    text = job.ack.text;
    error = !!job.ack.error;
  }
  out.textContent = text;
  out.className = error ? "error" : "note";
}

// ---- rendering the job ---------------------------------------------------------------------

function renderJob(job) {
  current.data = job;
  for (const button of document.querySelectorAll("#controls button")) {
    button.disabled = !CONTROL_STATES[button.dataset.action].includes(job.status);
  }
  const requests = job.requests || [];
  // A requested cancel or pause shows on the badge until the worker acts on it (a stop says
  // "stopping" instead of the status).
  const pending = stopping(job) ? "" : requests.includes("cancel") ? " · cancelling"
    : requests.includes("pause") ? " · pausing" : "";
  $("job-status").textContent = `${statusText(job)}${pending}`;
  $("job-status").className = `badge status-${statusClass(job)}`;
  showControlStatus(current, job);
  const placement = job.placement ? Object.entries(job.placement).map(([k, v]) => `${k} ${v}`).join(", ") : "default";
  const models = job.models ? Object.entries(job.models).map(([k, v]) => `${k}: ${v}`).join(", ") : "";
  $("job-meta").replaceChildren(
    el("b", {}, job.task), ` · ${job.scene} on ${job.robot} · placement ${placement}`,
    el("br"), `models: ${models || "defaults"} · `,
    el("span", { title: "how many times a worker took the job up (a resume is one more)" },
      `${job.attempts} worker run${job.attempts === 1 ? "" : "s"}`), " · ",
    `created ${when(job.created_at)}, started ${when(job.started_at)}, finished ${when(job.finished_at)}`,
    " · ", el("span", { id: "job-sim-time" }, `${num(job.sim_time, 1)} s simulated`));
  for (const node of document.querySelectorAll("#prompts .prompt-job-status")) {
    node.textContent = statusText(job);  // the banner says what the badge says, always
    node.className = `prompt-job-status status-${statusClass(job)}`;
  }
  renderReason(job);
  // What the job was accepted despite (a placement outside its robot's proved envelope).
  const warnings = job.warnings || [];
  $("job-warnings").hidden = !warnings.length;
  fill($("job-warnings"), warnings.map((w) => el("p", { class: "warning" }, `Warning: ${w}`)));
  renderOutcome(job);
  // The API's progress counts the stages of the step under way; an ended job's bar counts the
  // steps it did, not the ones it went past (skipped, failed).
  $("job-progress").max = 1;
  $("job-progress").value = TERMINAL.includes(job.status) && job.steps_planned
    ? doneSteps(job) / job.steps_planned : job.progress || 0;
  if (TERMINAL.includes(job.status)) showDoing(current, "job.ended", {});
  const labels = new Map((job.steps || []).map((st) => [st.index, st.label]));
  renderPlan(job.plan, labels);
  renderScores(job.result, job.steps || []);
  renderTimeline(job.steps || []);
  for (const step of job.steps || []) renderStep(step);
  keepRevealed();
}

/** Why the job is where it is: an error in red only when it failed; a pause or a cancel is
 *  information, in neutral colours. */
function renderReason(job) {
  const text = job.reason ? `${job.reason.replaceAll("_", " ")}${job.error ? `: ${job.error}` : ""}` : (job.error || "");
  const failed = job.status === "failed";
  // "cancelled: cancelled" says nothing twice: a reason that is the status itself is dropped.
  if (job.reason === job.status && !job.error) { $("job-error").hidden = true; return; }
  $("job-error").hidden = !text;
  $("job-error").className = failed ? "error" : "note";
  $("job-error").textContent = failed ? `failed: ${text}` : `${job.status}: ${text}`;
}

/** A partial success lists what was not done and why. */
function renderOutcome(job) {
  const o = job.outcome || {};
  const items = [];
  for (const [kind, verb] of [["skipped", "skipped"], ["failed", "failed"], ["cancelled", "cancelled"], ["not_run", "not run"]]) {
    for (const x of Array.isArray(o[kind]) ? o[kind] : []) {
      items.push(el("li", {}, `step ${x.step + 1} (${x.label}) ${verb}`,
        x.reason ? el("span", { class: "muted" }, ` · ${x.reason.replaceAll("_", " ")}${x.error ? ` — ${x.error}` : ""}`) : null));
    }
  }
  // The final look after the last step: what the camera still sees on the product.
  for (const x of Array.isArray(o.left_in_place) ? o.left_in_place : []) {
    items.push(el("li", {}, `left in place: ${x.words}`));
  }
  const show = (o.partial || (TERMINAL.includes(job.status) && job.status !== "succeeded")) && items.length;
  $("outcome").hidden = !show;
  if (show) {
    fill($("outcome"), el("b", {}, o.partial
      ? `Partial: ${o.steps_succeeded} of ${o.steps_total} steps done` : `${o.steps_succeeded} of ${o.steps_total} steps done`),
    el("ul", { class: "plain" }, items));
  }
}


// What the worker does before the job's next motion (job.preparing events), shown until the
// next step starts or the job parks or ends: a resume or an answer never waits in silence.
const DOING_ENDS = ["step.started", "job.paused", "job.ended", "job.succeeded", "job.failed", "job.cancelled"];

function showDoing(job, type, data) {
  if (current !== job) return;
  if (type === "job.preparing") job.doing = `${data.what}…`;
  else if (type === "job.resumed" || type === "prompt.answered") job.doing = "queued for a worker…";
  else if (type === "job.running") job.doing = "a worker took it up…";
  else if (DOING_ENDS.includes(type)) job.doing = "";
  else return;
  $("job-doing").textContent = job.doing;
  $("job-doing").hidden = !job.doing;
}

/** Open an embedded 3D view with `open()` and say "loading" over it until the view's server
 *  says one more tab has drawn what `query` names (job=<id> or robot=<name>), for at most
 *  LOADING_MAX_S. */
const LOADING_MAX_S = 30;
async function whileLoading(holder, query, open) {
  holder.querySelectorAll(".viewer-loading").forEach((n) => n.remove());
  const note = el("p", { class: "viewer-loading", role: "status" }, "loading the 3D view…");
  holder.append(note);
  holder.classList.add("loading");  // the frame stays out of sight until it has drawn
  const tabs = async () => { try { return (await getJSON(`/viewer/tabs?${query}`)).tabs; } catch (_) { return 0; } };
  const before = await tabs();
  open();
  const deadline = Date.now() + LOADING_MAX_S * 1000;
  while (note.isConnected && Date.now() < deadline) {
    await new Promise((r) => setTimeout(r, 300));
    if ((await tabs()) > before) { note.remove(); holder.classList.remove("loading"); return; }
  }
  holder.classList.remove("loading");
  if (note.isConnected) note.textContent = "the 3D view has not drawn yet; open it in a new tab to see why";
}
