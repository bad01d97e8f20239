// ACT-FLEX monitor: plain JS, no build step. Lists jobs, submits one, follows a job over SSE.
const $ = (id) => document.getElementById(id);
let current = null;   // {id, source, lastSeq}

async function api(path, options) {
  const response = await fetch(`/api${path}`, options);
  if (!response.ok) throw new Error(`${response.status}: ${(await response.json()).detail}`);
  return response;
}

async function loadChoices() {
  const [robots, scenes] = await Promise.all([api("/robots"), api("/scenes")]);
  for (const r of await robots.json()) $("robot").add(new Option(r.name, r.name));
  for (const s of await scenes.json()) $("scene").add(new Option(`${s.name}: ${s.title}`, s.name));
  const health = await (await api("/health")).json();
  $("health").textContent = `workers: ${health.workers.length}`;
}

$("job-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const form = new FormData(event.target);
  if (!form.get("cad_image") || form.get("cad_image").size === 0) {
    const drawing = await (await api(`/scenes/${form.get("scene")}/cad`)).blob();
    form.set("cad_image", drawing, `${form.get("scene")}.png`);
  }
  for (const key of ["placement", "models"]) if (!form.get(key)) form.delete(key);
  try {
    const job = await (await api("/jobs", { method: "POST", body: form })).json();
    $("submit-status").textContent = `queued ${job.id.slice(0, 8)}`;
    await refreshJobs();
    openJob(job.id);
  } catch (err) {
    $("submit-status").textContent = err.message;
  }
});

async function refreshJobs() {
  const jobs = await (await api("/jobs?limit=30")).json();
  $("job-rows").replaceChildren(...jobs.map((j) => {
    const row = document.createElement("tr");
    row.className = "job-row";
    row.dataset.id = j.id;
    row.innerHTML = `<td><code>${j.id.slice(0, 8)}</code></td><td>${j.robot}</td><td>${j.scene}</td>
      <td class="status-${j.status}">${j.status}</td>
      <td><progress max="${j.steps_planned || 1}" value="${j.steps_done}"></progress></td>`;
    row.onclick = () => openJob(j.id);
    return row;
  }));
}

function openJob(id) {
  if (current && current.source) current.source.close();
  current = { id, lastSeq: 0 };
  $("job").hidden = false;
  $("job-id").textContent = id;
  renderJob();
  const source = new EventSource(`/api/jobs/${id}/events`);
  current.source = source;
  source.onmessage = source.onerror = null;
  // Every named event triggers a re-render; the browser resumes with Last-Event-ID itself.
  const onEvent = (e) => { current.lastSeq = Number(e.lastEventId) || current.lastSeq; schedule(); };
  for (const type of ["job.queued", "job.running", "job.succeeded", "job.failed", "job.cancelled",
    "job.reclaimed", "plan.decoded", "step.started", "step.entity", "step.frame", "step.keypoint",
    "step.action", "step.succeeded", "step.failed", "model_call"]) source.addEventListener(type, onEvent);
  source.addEventListener("end", () => { source.close(); renderJob(); refreshJobs(); });
}

let pending = null;
function schedule() { if (!pending) pending = setTimeout(() => { pending = null; renderJob(); refreshJobs(); }, 200); }

async function renderJob() {
  const id = current.id;
  const [job, trace] = await Promise.all([
    api(`/jobs/${id}`).then((r) => r.json()), api(`/jobs/${id}/trace`).then((r) => r.json())]);
  if (current.id !== id) return;
  $("job-status").textContent = job.status;
  $("job-status").className = `status-${job.status}`;
  $("job-error").textContent = job.error ? `${job.reason}: ${job.error}` : "";
  const metrics = job.result && job.result.metrics;
  $("metrics").innerHTML = metrics ? `<table><tr>${Object.keys(metrics).map((k) => `<th>${k}</th>`).join("")}</tr>
    <tr>${Object.values(metrics).map((v) => `<td>${v.toFixed(3)}</td>`).join("")}</tr></table>` : "";
  $("plan").replaceChildren(...((job.plan && job.plan.disassembly_steps) || []).map((s) => {
    const li = document.createElement("li"); li.textContent = s; return li; }));
  $("steps").replaceChildren(...(job.steps || []).map(stepView));
  $("trace").replaceChildren(...trace.map(traceView));
}

function stepView(step) {
  const box = document.createElement("div");
  box.className = "step";
  const canvas = document.createElement("canvas");
  canvas.width = 640; canvas.height = 480;
  if (step.frame_sha256) {
    const img = new Image();
    img.onload = () => {
      const g = canvas.getContext("2d");
      g.drawImage(img, 0, 0);
      const kp = step.keypoint;
      if (kp && kp.bbox_2d) {
        const [u0, v0, u1, v1] = kp.bbox_2d;
        g.strokeStyle = "#f0f"; g.lineWidth = 2; g.strokeRect(u0, v0, u1 - u0, v1 - v0);
      }
      if (kp) {
        const [u, v] = kp.refined_2d || kp.point_2d;
        g.fillStyle = "#f0f"; g.beginPath(); g.arc(u, v, 6, 0, 7); g.fill();
      }
    };
    img.src = `/api/blobs/${step.frame_sha256}`;
  }
  const text = document.createElement("pre");
  const p = step.point_3d ? step.point_3d.map((c) => c.toFixed(3)).join(", ") : "–";
  const segments = (step.outcome && step.outcome.segments) || [];
  text.textContent = [`${step.index + 1}. ${step.text}: ${step.status}`,
    step.reason ? `reason: ${step.reason} ${step.error || ""}` : "",
    `component: ${step.component || "–"}   3D point (base): ${p}`,
    step.action ? `action: ${step.action.type} ${step.action.description}` : "",
    ...segments.map((s) => `  ${s.name}: ${s.planner || ""} ${fmt(s.planning_time_s)} s plan, ${fmt(s.duration_s)} s motion`),
  ].filter(Boolean).join("\n");
  box.append(canvas, text);
  return box;
}

const fmt = (x) => (typeof x === "number" ? x.toFixed(3) : "–");

function traceView(call) {
  const d = document.createElement("details");
  const summary = document.createElement("summary");
  summary.textContent = `#${call.id} step ${call.step_index ?? "–"} · ${call.module} · ${call.provider}:${call.model} · ${call.latency_ms.toFixed(1)} ms · attempt ${call.attempt}${call.ok ? "" : " · REJECTED"}`;
  const body = document.createElement("pre");
  body.textContent = `template: ${call.template} v${call.template_version}\nimages: ${(call.image_hashes || []).join(", ")}\n\n--- prompt ---\n${call.prompt}\n\n--- response ---\n${call.raw_response}\n\n--- parsed ---\n${JSON.stringify(call.parsed, null, 2)}${call.validation_errors ? `\n\n--- errors ---\n${call.validation_errors.join("\n")}` : ""}`;
  const link = document.createElement("a");
  link.href = `/api/traces/${call.id}`; link.textContent = "raw JSON";
  d.append(summary, link, body);
  return d;
}

loadChoices().then(refreshJobs);
setInterval(refreshJobs, 5000);
