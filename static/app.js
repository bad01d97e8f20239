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
