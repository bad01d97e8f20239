// ACT-FLEX monitor: the submit form and the checks it makes before anything is uploaded.
"use strict";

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
  fillJobFilters(robots, scenes);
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

