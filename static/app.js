// ACT-FLEX monitor: plain JS, no build step, no external assets (works offline).
// Submits jobs, keeps the job list live, and follows one job over server-sent events.
"use strict";

const $ = (id) => document.getElementById(id);
const TERMINAL = ["succeeded", "failed", "cancelled"];
// EventSource delivers only the named events we listen for: the service lists every type it
// writes (GET /api/events/types, from app/store/events.py), read once before the first stream.
let eventTypes = null;
async function listenedTypes() {
  if (!eventTypes) eventTypes = (await getJSON("/events/types")).map((e) => e.type);
  return eventTypes;
}

// The job being watched. lastSeq is the newest event seen: a reconnect resumes after it.
let current = null;
let viewerInfo = null;

// ---- small helpers ------------------------------------------------------------------------

/** Build an element: el("td", {class: "x"}, "text", child). Text is never parsed as HTML. */
function el(tag, attrs = {}, ...children) {
  const node = document.createElement(tag);
  for (const [key, value] of Object.entries(attrs || {})) {
    if (value === null || value === undefined || value === false) continue;
    if (key.startsWith("on")) node.addEventListener(key.slice(2), value);
    else if (key === "class") node.className = value;
    else node.setAttribute(key, value === true ? "" : value);
  }
  for (const child of children.flat()) {
    if (child === null || child === undefined || child === false) continue;
    node.append(child instanceof Node ? child : String(child));
  }
  return node;
}

// Once the service has keys, the first 401 opens the sign-in dialog; the key goes into an
// HttpOnly session cookie (POST /api/session), which EventSource, images and the 3D view
// send too. Every request waiting on the dialog is retried once it closes.
let signingIn = null;

function signIn() {
  if (signingIn) return signingIn;
  signingIn = new Promise((resolve) => {
    const dialog = $("login");
    $("login-error").textContent = "";
    $("login-form").onsubmit = async (event) => {
      event.preventDefault();
      const response = await fetch("/api/session", {
        method: "POST", headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ key: $("login-key").value.trim() }) });
      if (!response.ok) {
        $("login-error").textContent = "That key is unknown or revoked.";
        return;
      }
      const who = await response.json();
      $("login-key").value = "";
      dialog.close();
      showWho(who);
      signingIn = null;
      resolve();
    };
    dialog.showModal();
  });
  return signingIn;
}

/** Who is signed in, with a way out (nothing while the service is open). */
function showWho(who) {
  if (!who || who.mode !== "keys" || !who.name) { fill($("who")); return; }
  const out = el("a", { href: "#", onclick: async (event) => {
    event.preventDefault();
    await fetch("/api/session", { method: "DELETE" });
    location.reload();
  } }, "sign out");
  fill($("who"), `${who.name} (${who.role}) `, out);
}

async function api(path, options) {
  let response = await fetch(`/api${path}`, options);
  if (response.status === 401) {
    await signIn();
    response = await fetch(`/api${path}`, options);
  }
  if (!response.ok) {
    let detail = response.statusText;
    try { detail = (await response.json()).detail; } catch (_) { /* not JSON */ }
    const err = new Error(readable(detail) || `the server answered ${response.status}`);
    err.status = response.status;
    throw err;
  }
  return response;
}
const getJSON = async (path) => (await api(path)).json();

/** replaceChildren without its habit of printing null as "null". */
function fill(node, ...children) {
  node.replaceChildren(...children.flat().filter((c) => c !== null && c !== undefined && c !== false));
}

/** An error detail as a sentence: FastAPI's validation lists become "field: message; ...". */
function readable(detail) {
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    return detail.map((d) => `${(d.loc || []).filter((x) => x !== "body").join(".")}: ${d.msg}`).join("; ");
  }
  return detail ? JSON.stringify(detail) : "";
}

const num = (x, digits = 3) => (typeof x === "number" ? x.toFixed(digits) : "–");
// Counts (attempts, pixels, waypoints) print as integers, measurements with digits.
const fmt = (x, digits = 3) => (Number.isInteger(x) ? String(x) : num(x, digits));
// "symbolic" rather than "symbolic:symbolic": the model id as a person would write it.
const modelName = (provider, model) => (!model || provider === model ? provider : `${provider}:${model}`);
const vec = (v, digits = 3) => (Array.isArray(v) ? `(${v.map((c) => num(c, digits)).join(", ")})` : "–");
const short = (id) => id.slice(0, 8);
const when = (t) => (t ? new Date(t * 1000).toLocaleTimeString() : "–");

// ---- the submit form ----------------------------------------------------------------------

async function loadChoices() {
  showWho(await getJSON("/session"));  // signs in first when the service needs a key
  const [robots, scenes, health] = await Promise.all([
    getJSON("/robots"), getJSON("/scenes"), getJSON("/health")]);
  for (const r of robots) $("robot").add(new Option(r.name, r.name, r.name === "panda", r.name === "panda"));
  for (const s of scenes) {
    $("scene").add(new Option(`${s.name}: ${s.title}`, s.name));
    scenesByName.set(s.name, s);
  }
  if (health.limits) limits = health.limits;
  showHealth(health);
  showDrawing();
  showLeaveOutHint();
  try {
    viewerInfo = await getJSON("/viewer");
  } catch (_) {
    viewerInfo = { enabled: false };
  }
  try {
    const models = await getJSON("/models");
    const ids = [...new Set([...(models.models || []).map((m) => m.id),
      ...Object.values(models.defaults || {})])];
    for (const [module, def] of Object.entries(models.defaults || {})) {
      const select = el("select", { name: `model.${module}` },
        el("option", { value: "" }, `default (${def})`),
        ids.map((id) => el("option", { value: id }, id)));
      $("models").append(el("label", {}, `${module} `, select));
    }
  } catch (err) {
    $("models").append(el("small", { class: "muted" }, `models unavailable: ${err.message}`));
  }
}

function showHealth(health) {
  const jobs = Object.entries(health.jobs || {}).map(([k, v]) => `${v} ${k}`).join(", ");
  $("health").textContent = `workers: ${(health.workers || []).length}${jobs ? ` · jobs: ${jobs}` : ""}`;
}

function showDrawing() {
  $("cad-preview").src = `/api/scenes/${encodeURIComponent($("scene").value)}/cad`;
}
$("scene").addEventListener("change", showDrawing);
$("cad-file").addEventListener("change", () => {
  const file = $("cad-file").files[0];
  if (file) $("cad-preview").src = URL.createObjectURL(file);
  else showDrawing();
});

// ---- checks before anything is uploaded (the server checks again) ------------------------

let limits = { max_upload_bytes: 20 * 1024 * 1024, max_image_pixels: 40e6,
  placement: { x: [-0.3, 0.3], y: [-0.3, 0.3], z: [0, 0.3] } };
const scenesByName = new Map();

/** The names "Leave out" accepts for a product: ids, names and types of its removable parts. */
function leaveOutNames(scene) {
  const spec = scenesByName.get(scene);
  if (!spec) return null;
  const names = new Set();
  for (const part of spec.parts || []) {
    if (part.rests_on && part.rests_on.length) for (const k of [part.id, part.name, part.type]) names.add(k);
  }
  return [...names].sort();
}

/** PNG or JPEG by content (the first bytes), as the server decides, not by the file name. */
async function isPngOrJpeg(file) {
  const b = new Uint8Array(await file.slice(0, 4).arrayBuffer());
  const png = b[0] === 0x89 && b[1] === 0x50 && b[2] === 0x4e && b[3] === 0x47;
  const jpeg = b[0] === 0xff && b[1] === 0xd8 && b[2] === 0xff;
  return png || jpeg;
}

async function pixelsOf(file) {
  const bitmap = await createImageBitmap(file);
  const n = bitmap.width * bitmap.height;
  bitmap.close();
  return n;
}

/** Problems with the form, in words; an empty list when it can be sent. */
async function formProblems(f) {
  const problems = [];
  const file = f.cad_image.files[0];
  if (file) {
    const mb = (b) => `${(b / 1024 / 1024).toFixed(1)} MiB`;
    if (!(await isPngOrJpeg(file))) {
      problems.push(`the drawing must be a PNG or JPEG image (${file.name} is not one)`);
    } else if (file.size > limits.max_upload_bytes) {
      problems.push(`the drawing is ${mb(file.size)}; at most ${mb(limits.max_upload_bytes)} can be uploaded`);
    } else {
      try {
        const pixels = await pixelsOf(file);
        if (pixels > limits.max_image_pixels) {
          problems.push(`the drawing has ${(pixels / 1e6).toFixed(1)} million pixels; at most ${(limits.max_image_pixels / 1e6).toFixed(0)} million`);
        }
      } catch (_) {
        problems.push(`${file.name} cannot be read as an image`);
      }
    }
  }
  if (!f.task.value.trim()) problems.push("the task must not be empty");
  for (const [axis, input] of [["x", f.px], ["y", f.py], ["z", f.pz]]) {
    const [lo, hi] = limits.placement[axis];
    const v = Number(input.value || 0);
    if (!Number.isFinite(v) || v < lo || v > hi) problems.push(`placement ${axis} must be within ${lo} .. ${hi} m (is ${input.value})`);
  }
  if (!Number.isFinite(Number(f.pyaw.value || 0))) problems.push("yaw must be a number");
  const valid = leaveOutNames(f.scene.value);
  const unknown = missingNames(f).filter((m) => valid && !valid.includes(m));
  if (unknown.length) problems.push(`"Leave out" names no removable part of ${f.scene.value}: ${unknown.join(", ")}; valid: ${valid.join(", ")}`);
  return problems;
}

const missingNames = (f) => f.missing.value.split(",").map((x) => x.trim()).filter(Boolean);

function showLeaveOutHint() {
  const valid = leaveOutNames($("scene").value);
  $("missing-hint").textContent = valid ? `valid: ${valid.join(", ")}` : "";
}
$("scene").addEventListener("change", showLeaveOutHint);

function setSubmitStatus(text, error = false) {
  $("submit-status").textContent = text;
  $("submit-status").className = error ? "error" : "muted";
}

$("job-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const f = event.target;
  const form = new FormData();
  $("start").disabled = true;
  setSubmitStatus("checking…");
  try {
    const problems = await formProblems(f);
    if (problems.length) { setSubmitStatus(`Not sent: ${problems.join("; ")}.`, true); return; }
    setSubmitStatus("submitting…");
    let drawing = f.cad_image.files[0];
    if (!drawing) {  // no file given: upload the product's own exploded-view drawing
      const blob = await (await api(`/scenes/${encodeURIComponent(f.scene.value)}/cad`)).blob();
      drawing = new File([blob], `${f.scene.value}.png`, { type: "image/png" });
    }
    form.set("cad_image", drawing);
    form.set("task", f.task.value);
    form.set("robot", f.robot.value);
    form.set("scene", f.scene.value);
    const placement = { x: +f.px.value || 0, y: +f.py.value || 0, z: +f.pz.value || 0, yaw: +f.pyaw.value || 0 };
    form.set("placement", JSON.stringify(placement));
    const models = {};
    for (const select of f.querySelectorAll("select[name^='model.']")) {
      if (select.value) models[select.name.slice(6)] = select.value;
    }
    if (Object.keys(models).length) form.set("models", JSON.stringify(models));
    const missing = missingNames(f);
    if (missing.length) form.set("scene_options", JSON.stringify({ missing }));
    const job = await (await api("/jobs", { method: "POST", body: form })).json();
    setSubmitStatus(`queued ${short(job.id)}`);
    f.missing.value = "";  // one job's missing parts are not the next one's
    openJob(job.id, true);
    refreshJobs();
  } catch (err) {
    setSubmitStatus(`Not started: ${err.message}`, true);
  } finally {
    $("start").disabled = false;
  }
});

// ---- the job list (live: polled quickly while any job is active) --------------------------

let jobsTimer = null;
async function refreshJobs() {
  clearTimeout(jobsTimer);
  let active = false;
  try {
    const jobs = await getJSON("/jobs?limit=30");
    active = jobs.some((j) => !TERMINAL.includes(j.status));
    const rows = jobs.map((j) => {
      const row = el("tr", { class: `job-row${current && current.id === j.id ? " selected" : ""}`,
        "data-id": j.id, onclick: () => openJob(j.id, true) },
      el("td", {}, el("code", {}, short(j.id))), el("td", {}, j.robot), el("td", {}, j.scene),
      statusCell(j),
      el("td", {}, el("progress", { max: j.steps_planned || 1, value: doneSteps(j) }),
        ` ${doneSteps(j)}/${j.steps_planned || "?"}`));
      return row;
    });
    $("job-rows").replaceChildren(...rows);
    keepRevealed();
    if (!jobs.length) $("job-rows").append(el("tr", {}, el("td", { colspan: 5, class: "muted" }, "no jobs yet")));
    getJSON("/health").then(showHealth).catch(() => {});
  } catch (err) {
    $("health").textContent = `server unreachable (${err.message})`;
  }
  jobsTimer = setTimeout(refreshJobs, active ? 1500 : 6000);
}

/** Whether a safety stop was asked of this running job and it has not parked yet. */
const stopping = (job) => job.status === "running" && (job.requests || []).includes("stop");

/** A job's status in words: "stopping" from the stop request until the job parks, else its
 *  outcome's label ("succeeded (partial)" when steps were skipped or failed). */
function statusText(job) {
  return stopping(job) ? "stopping" : (job.outcome && job.outcome.label) || job.status;
}

/** The colour class of a job's status; a stopping job already wears its parked colour. */
function statusClass(job) {
  if (stopping(job)) return "paused";
  return job.outcome && job.outcome.partial ? "partial" : job.status;
}

const doneSteps = (job) => (TERMINAL.includes(job.status) && job.outcome
  ? job.outcome.steps_succeeded : job.steps_done);

function statusCell(job) {
  const o = job.outcome || {};
  const short = (kind) => (Array.isArray(o[kind]) ? o[kind].length : o[kind] || 0);
  const title = o.partial ? ["skipped", "failed", "not_run"].filter((k) => short(k))
    .map((k) => `${short(k)} ${k.replace("_", " ")}`).join(", ") : null;
  return el("td", { class: `status status-${statusClass(job)}`, title }, statusText(job));
}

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
  $("job-id").textContent = id;
  for (const box of ["steps", "trace", "timeline", "event-log"]) $(box).replaceChildren();
  for (const name of TRACE_FILTERS) $(`trace-${name}`).length = 1;  // only "all" until calls arrive
  $("control-status").textContent = "";
  $("outcome").hidden = true;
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
  $("viewer").src = url + viewerResolution($("viewer"));
  $("viewer-link").href = url;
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
      const trace = await getJSON(`/jobs/${job.id}/trace`);
      if (current === job) renderTrace(trace);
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
    el("br"), `models: ${models || "defaults"} · attempt ${job.attempts} · `,
    `created ${when(job.created_at)}, started ${when(job.started_at)}, finished ${when(job.finished_at)}`,
    ` · ${num(job.sim_time, 1)} s simulated`);
  renderReason(job);
  renderOutcome(job);
  $("job-progress").max = job.steps_planned || 1;
  // An ended job's bar counts the steps it did, not the ones it went past (skipped, failed).
  $("job-progress").value = doneSteps(job);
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
  for (const [kind, verb] of [["skipped", "skipped"], ["failed", "failed"], ["not_run", "not run"]]) {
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

function renderPlan(plan, labels) {
  if (!plan) {
    const ended = current.data && TERMINAL.includes(current.data.status);
    $("plan").replaceChildren(ended ? `not decoded: the job ${current.data.status} first` : "not decoded yet");
    return;
  }
  const list = (title, items) => (items && items.length
    ? [el("h4", {}, title), el("ul", {}, items.map((s) => el("li", {}, s)))] : []);
  $("plan").className = "";
  fill($("plan"), 
    ...(plan.warnings || []).map((w) => el("p", { class: "warning" }, `Warning: ${w}`)),
    el("p", {}, el("b", {}, plan.title || "Plan")),
    el("p", {}, "components: ", (plan.components || []).map((c, i) =>
      el("span", { class: "chip" }, c, plan.colors && plan.colors[i] ? ` (${plan.colors[i]})` : ""))),
    ...list("Checklist", plan.pre_disassembly_checklist),
    el("h4", {}, "Disassembly steps"),
    el("ol", {}, (plan.disassembly_steps || []).map((s, i) => {
      const label = labels.get(i);
      const added = (plan.added_from_camera || []).includes(i);
      return el("li", {}, s, label && label !== s && /\d$/.test(label) ? el("span", { class: "muted" }, ` · ${label}`) : null,
        added ? el("span", { class: "chip added" }, "added from the camera") : null);
    })),
    ...list("Safety notes", plan.safety_notes));
}

function renderScores(result, steps) {
  if (!result || !result.metrics) { $("scores").className = "muted"; $("scores").replaceChildren("when the job has finished"); return; }
  const labels = { cells: "cells only", cells_and_case: "cells + case", all: "all parts" };
  const na = result.not_applicable || {};
  $("scores").className = "";
  // Per part, whether its step removed it: a skipped part's r is a distance, not a success.
  const stepOf = new Map(steps.filter((st) => st.action).map((st) => [st.action.object_id, st]));
  const note = (part) => {
    const st = stepOf.get(part);
    return st && st.status !== "succeeded" ? `not removed (${st.status.replace("_", " ")})` : "";
  };
  const parts = Object.keys(result.distances || {});
  const left = result.left_out || [];
  fill($("scores"), 
    el("table", { class: "scores" },
      el("tr", {}, el("th", {}, "metric (Eq. 2)"), el("th", {}, "score")),
      Object.entries(result.metrics).map(([k, v]) => el("tr", {}, el("td", {}, labels[k] || k),
        na[k] ? el("td", { class: "num muted", title: na[k] }, "n/a") : el("td", { class: "num" }, num(v))))),
    Object.keys(na).length ? el("p", { class: "muted" }, Object.entries(na).map(([k, why]) => `${labels[k] || k}: n/a, ${why}`).join("; ")) : null,
    parts.length ? el("div", { class: "wide" }, el("table", { class: "scores" },
      el("tr", {}, el("th", {}, "part"), el("th", {}, "distance to goal (m)"), el("th", {}, "r = exp(-d)"), el("th", {}, "")),
      parts.map((p) => el("tr", {}, el("td", {}, p), el("td", { class: "num" }, num(result.distances[p])),
        el("td", { class: "num" }, num((result.r || {})[p])), el("td", { class: "muted" }, note(p)))))) : null,
    left.length ? el("p", { class: "muted" }, `left out of the cell (not scored): ${left.join(", ")}`) : null);
}

function renderTimeline(steps) {
  $("timeline").replaceChildren(...steps.map((s) => el("li", {
    class: `status-${s.status}`, title: s.reason ? `${s.reason}: ${s.error || ""}` : s.status,
    onclick: () => { const n = current.stepNodes.get(s.index); if (n) n.scrollIntoView({ behavior: "smooth" }); },
  }, el("b", {}, `${s.index + 1}`), ` ${s.label || s.component || s.text}`, el("small", {}, ` ${s.status.replace("_", " ")}`),
  s.reason ? el("small", { class: s.status === "failed" ? "error" : "muted" }, ` · ${s.reason.replaceAll("_", " ")}`) : null)));
}

/** Render one step card, only when something in it changed (keeps open panels open). */
function renderStep(step) {
  const sig = JSON.stringify(step);
  if (current.stepSigs.get(step.index) === sig) return;
  current.stepSigs.set(step.index, sig);
  const card = el("article", { class: `step status-border-${step.status}`, id: `step-${step.index}` },
    el("header", {}, el("b", {}, `Step ${step.index + 1}: ${step.text}`),
      step.label && step.label !== step.text ? el("span", { class: "chip" }, step.label) : null, " ",
      el("span", { class: `badge status-${step.status}` }, step.status.replace("_", " ")),
      step.outcome ? el("span", { class: "muted" }, ` · ${num(step.outcome.sim_time, 1)} s simulated`) : null,
      step.started_at && step.finished_at ? el("span", { class: "muted" }, ` · ${num(step.finished_at - step.started_at, 2)} s wall`) : null),
    step.reason || step.error ? el("p", { class: step.status === "failed" ? "error" : "note" },
      `${step.status.replace("_", " ")}: ${(step.reason || "").replaceAll("_", " ")}${step.error ? ` — ${step.error}` : ""}`) : null,
    el("div", { class: "step-body" }, frameCanvas(step), stepFacts(step)));
  const old = current.stepNodes.get(step.index);
  if (old) old.replaceWith(card); else $("steps").append(card);
  current.stepNodes.set(step.index, card);
}

function frameCanvas(step) {
  const canvas = el("canvas", { width: 640, height: 480, title: "camera frame: bbox and keypoint" });
  const g = canvas.getContext("2d");
  g.fillStyle = "#eee"; g.fillRect(0, 0, 640, 480);
  g.fillStyle = "#888"; g.font = "20px sans-serif"; g.fillText(step.frame_sha256 ? "loading frame…" : "no camera frame yet", 20, 40);
  if (!step.frame_sha256) return canvas;
  const img = new Image();
  img.onload = () => {
    canvas.width = img.naturalWidth; canvas.height = img.naturalHeight;
    g.drawImage(img, 0, 0);
    const kp = step.keypoint;
    if (!kp) return;
    g.lineWidth = 2; g.strokeStyle = "#f0f"; g.fillStyle = "#f0f"; g.font = "bold 15px sans-serif";
    if (kp.bbox_2d) {
      const [u0, v0, u1, v1] = kp.bbox_2d;
      g.strokeRect(u0, v0, u1 - u0, v1 - v0);
      g.fillText(kp.label || step.component || "", u0 + 3, Math.max(15, v0 - 5));
    }
    if (kp.point_2d) {  // the module's keypoint: a ring
      const [u, v] = kp.point_2d;
      g.beginPath(); g.arc(u, v, 8, 0, 2 * Math.PI); g.stroke();
    }
    const [u, v] = kp.refined_2d || kp.point_2d || [];
    if (u !== undefined) {  // after the HSV refinement: a dot
      g.fillStyle = "#0ff"; g.beginPath(); g.arc(u, v, 4, 0, 2 * Math.PI); g.fill();
    }
  };
  img.src = `/api/blobs/${step.frame_sha256}`;
  return canvas;
}

function stepFacts(step) {
  const rows = [];
  const row = (k, ...v) => rows.push(el("tr", {}, el("th", {}, k), el("td", {}, ...v)));
  const e = step.entity;
  row("component", e ? `${e.name}${e.color ? ` · ${e.color}` : ""}${e.type ? ` · ${e.type}` : ""}${e.action ? ` · ${e.action}` : ""}` : "–");
  const kp = step.keypoint;
  row("keypoint (px)", kp ? `${vec(kp.point_2d, 1)}${kp.refined_2d ? ` → refined ${vec(kp.refined_2d, 1)}` : ""}` : "–");
  row("3D point (base, m)", vec(step.point_3d));
  const a = step.action;
  row("action", a ? el("span", {}, el("b", {}, a.type), ` ${a.object_id}: ${vec(a.move_from)} → ${vec(a.move_to)}`, el("br"),
    el("small", { class: "muted" }, a.description)) : "–");
  if (step.knowledge && step.knowledge.length) {
    row("knowledge", el("ul", { class: "plain" }, step.knowledge.map((k) =>
      el("li", {}, `${k.title || `doc ${k.doc_id}`} (chunk ${k.chunk_id}, score ${num(k.score, 2)})`))));
  }
  if (step.verification && step.verification.length) {
    row("verification", el("ul", { class: "plain" }, step.verification.map((v) => el("li", {},
      Object.entries(v).map(([k, x]) => `${k}: ${typeof x === "number" ? fmt(x) : JSON.stringify(x)}`).join(" · ")))));
  }
  const o = step.outcome;
  if (o) row("outcome", o.ok ? "ok" : `failed: ${o.reason || ""}`, o.message && !o.ok ? ` — ${o.message}` : "");
  const table = el("table", { class: "facts" }, rows);
  const segments = (o && o.segments) || [];
  if (!segments.length) return el("div", {}, table);
  const total = (key) => segments.reduce((s, x) => s + (x[key] || 0), 0);
  const path = el("table", { class: "path" },
    el("caption", {}, "planned path"),
    el("tr", {}, ["segment", "planner", "planning (s)", "path (rad)", "waypoints", "motion (s)"].map((h) => el("th", {}, h))),
    segments.map((s) => el("tr", {}, el("td", {}, s.name), el("td", {}, s.planner || "–"),
      el("td", { class: "num" }, num(s.planning_time_s)), el("td", { class: "num" }, num(s.path_length_rad, 2)),
      el("td", { class: "num" }, s.waypoints ?? "–"), el("td", { class: "num" }, num(s.duration_s, 2)))),
    el("tr", { class: "total" }, el("td", {}, "total"), el("td", {}), el("td", { class: "num" }, num(total("planning_time_s"))),
      el("td", { class: "num" }, num(total("path_length_rad"), 2)), el("td", { class: "num" }, total("waypoints")),
      el("td", { class: "num" }, num(total("duration_s"), 2))));
  return el("div", {}, table, el("div", { class: "wide" }, path));
}

// ---- human prompts (GET /api/jobs/{id}/prompts, when the server has it) -------------------

async function refreshPrompts(job, data) {
  if (!job.prompts) return;
  let prompts;
  try {
    const response = await fetch(`/api/jobs/${job.id}/prompts`);
    if (response.status !== 200) {  // no such endpoint on this server: no banner, stop asking
      if (response.status === 404 || response.status === 405) job.prompts = false;
      return;
    }
    const body = await response.json();
    prompts = Array.isArray(body) ? body : (body.prompts || []);
  } catch (_) {
    return;
  }
  if (current !== job) return;
  const open = prompts.filter((p) => (p.status ? p.status === "open" : !(p.answer || p.choice || p.answered_at)));
  const sig = JSON.stringify(open.map((p) => p.id));
  if (sig === job.promptSig) return;
  job.promptSig = sig;
  $("prompts").hidden = open.length === 0;
  if (open.length) $("prompt-note").hidden = true;  // a new question replaces the old answer
  $("prompts").replaceChildren(...open.map((p) => promptBanner(job, p, data)));
}

// What happens after each answer, said at once (the banner goes when the job moves on).
const ANSWERED = {
  placed: "answered placed: the robot looks for the part again",
  skip: "answered skip: the job goes on without this step",
  abort: "answered abort: the job is cancelled",
};

function promptBanner(job, prompt, data) {
  const choices = prompt.choices || prompt.options || ["placed", "skip", "abort"];
  const out = el("output", {});
  // In the simulated cell nobody can put a part back by hand: the server does it on request.
  const simulate = el("input", { type: "checkbox", checked: true });
  const buttons = choices.map((choice) => el("button", { type: "button", onclick: async () => {
    for (const b of buttons) b.disabled = true;
    try {
      await api(`/jobs/${job.id}/prompts/${prompt.id}`, { method: "POST",
        headers: { "Content-Type": "application/json" },
        body: JSON.stringify({ choice, simulate: choice === "placed" && simulate.checked }) });
      out.textContent = ANSWERED[choice] || `answered: ${choice}`;
      // The banner goes once the job moves on; the note stays until the next question.
      $("prompt-note").textContent = `${out.textContent} (step ${(prompt.step_index ?? 0) + 1})`;
      $("prompt-note").hidden = false;
      job.promptSig = "";
      scheduleRefresh();
    } catch (err) {
      out.textContent = err.message;
      for (const b of buttons) b.disabled = false;
    }
  } }, choice));
  const frame = prompt.frame_sha256 || prompt.image_sha256;
  const step = prompt.step_index ?? prompt.step;
  const part = prompt.part && typeof prompt.part === "object"
    ? [prompt.part.color, prompt.part.name].filter(Boolean).join(" ") : prompt.part;
  const expires = prompt.expires_at ? `expires at ${when(prompt.expires_at)}` : "";
  return el("div", { class: "prompt", "data-id": prompt.id },
    el("p", { class: /^still missing/i.test(prompt.question || "") ? "again" : null },
      el("b", {}, "The robot asks: "), prompt.question || prompt.text || prompt.message || "(no question)"),
    el("p", { class: "muted" }, [part ? `part: ${part}` : "", step !== undefined && step !== null ? `step ${step + 1}` : "",
      prompt.kind || "", data && data.status ? `job ${data.status}` : "", expires].filter(Boolean).join(" · ")),
    frame ? el("img", { class: "thumb", src: `/api/blobs/${frame}`, alt: "what the camera saw" }) : null,
    el("div", { class: "choices" }, buttons,
      choices.includes("placed") ? el("label", { class: "muted" }, simulate, " simulated cell: put the part back for me") : null,
      out));
}

// ---- start ---------------------------------------------------------------------------------

// A #job=<id> link (the memories page has them) opens that job; on the next turn, once the
// later hashchange listeners have shown the jobs page, so the job can be scrolled to.
window.addEventListener("hashchange", () => {
  const match = location.hash.match(/^#job=([0-9a-f]+)/);
  if (match) setTimeout(() => openJob(match[1], true));
});

// A safety net for event types this page does not know yet: re-read a job still going.
setInterval(() => { if (current && !current.ended) refreshJob(); }, 5000);

loadChoices().catch((err) => { $("health").textContent = err.message; }).finally(() => {
  refreshJobs();
  const match = location.hash.match(/job=([0-9a-f]+)/);
  if (match) openJob(match[1], true);
});
