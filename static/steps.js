// ACT-FLEX monitor: what a job decided and did: its plan, its scores, its step cards (the
// camera frame with its box and keypoint, the facts, the planned path).
"use strict";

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
  if (!result || !result.metrics) {
    const status = current.data && current.data.status;
    // A job cancelled while parked had no worker to score its cell.
    $("scores").className = "muted";
    $("scores").replaceChildren(TERMINAL.includes(status) ? `not scored: the job was ${status} with no worker holding its cell` : "when the job has finished");
    return;
  }
  const labels = { cells: "cells only", cells_and_case: "cells + case", all: "all parts" };
  const na = result.not_applicable || {};
  $("scores").className = "";
  // Per part, the step that moved it (the result's moved_by, from the scene frames), so FB's
  // cell_1..cell_4 each name their step; a part no step moved says so, and a skipped part's
  // r is a distance, not a success.
  const byIndex = new Map(steps.map((st) => [st.index, st]));
  const movedBy = result.moved_by || {};
  const note = (part) => {
    const st = byIndex.get(movedBy[part]);
    if (!st) return part in movedBy ? "" : "not moved by any step";
    const how = st.status === "succeeded" ? "" : ` (${st.status.replace("_", " ")})`;
    return `step ${st.index + 1}: ${st.label || st.text}${how}`;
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
      el("tr", {}, el("th", {}, "part"), el("th", {}, "distance to goal (m)"), el("th", {}, "r = exp(-d)"), el("th", {}, "moved by")),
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
    (step.reason && step.reason !== step.status) || step.error ? el("p", { class: step.status === "failed" ? "error" : "note" },
      `${step.status.replace("_", " ")}: ${(step.reason || "").replaceAll("_", " ")}${step.error ? ` — ${step.error}` : ""}`) : null,
    el("div", { class: "step-body" }, frameCanvas(step), stepFacts(step)));
  const old = current.stepNodes.get(step.index);
  if (old) old.replaceWith(card); else $("steps").append(card);
  current.stepNodes.set(step.index, card);
}

function frameCanvas(step) {
  const canvas = el("canvas", { width: 640, height: 480, title: "camera frame: bbox and keypoint (click to enlarge)",
    tabindex: 0, role: "button", "aria-label": `enlarge the camera frame of step ${step.index + 1}` });
  const enlarge = () => { if (step.frame_sha256) showFrame(canvas.toDataURL("image/png"), `Step ${step.index + 1}: ${step.text}`); };
  canvas.addEventListener("click", enlarge);
  canvas.addEventListener("keydown", (e) => { if (e.key === "Enter" || e.key === " ") { e.preventDefault(); enlarge(); } });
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
  const change = o && o.tool_change;  // a tool changer's swap before this step's action
  if (o && o.tool) row("tool", o.tool === "parallel_jaw" ? "the jaws" : "the cup", change
    ? el("small", { class: "muted" }, ` · changed from the ${change.from === "parallel_jaw" ? "jaws" : "cup"} first (${num(change.seconds, 1)} s): ${change.why || ""}`)
    : null);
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


/** A camera frame at full size in a dialog (Escape or a click closes it). */
function showFrame(src, caption) {
  const dialog = $("frame-dialog");
  $("frame-dialog-img").src = src;
  $("frame-dialog-caption").textContent = caption;
  dialog.showModal();
}
$("frame-dialog").addEventListener("click", () => $("frame-dialog").close());
