// ACT-FLEX monitor, the robots page (#robots, #robot=<name>): every robot, its dry-run report
// (GET /api/robots/{name}/validation), and a form that dry-runs or uploads a new one
// (POST /api/robots). Uses app.js's helpers: $, el, fill, api, getJSON, viewerInfo, and
// robot_workspace.js's workspaceFigure and servedTable.
"use strict";

// The report being waited for: an answer for an older request is dropped.
let reportToken = 0;
let reportTimer = null;

// ---- which page: the jobs or the robots ---------------------------------------------------

/** Show the page the address names: #robots or #robot=<name>, else the jobs. */
function route() {
  const robots = location.hash.startsWith("#robot");
  $("jobs-view").hidden = robots;
  $("robots-view").hidden = !robots;
  $("nav-jobs").classList.toggle("current", !robots);
  $("nav-robots").classList.toggle("current", robots);
  if (!robots) return;
  loadRobots();
  const match = location.hash.match(/^#robot=([a-z0-9_]+)/);
  if (match) openRobot(match[1]);
}
window.addEventListener("hashchange", route);

// ---- the list ------------------------------------------------------------------------------

async function loadRobots() {
  try {
    const robots = await getJSON("/robots");
    const selected = (location.hash.match(/^#robot=([a-z0-9_]+)/) || [])[1];
    fill($("robot-rows"), robots.map((r) => el("tr", {
      class: `robot-row${r.name === selected ? " selected" : ""}`, "data-name": r.name,
      onclick: () => { location.hash = `robot=${r.name}`; } },
    el("td", {}, el("a", { href: `#robot=${r.name}` }, r.name)),
    el("td", { class: "num" }, `${r.reach} m`),
    el("td", {}, r.tool ? `${r.tool.kind}: ${r.tool.holds}` : ""),
    el("td", {}, el("code", {}, r.urdf)))));
  } catch (err) {
    fill($("robot-rows"), el("tr", {}, el("td", { colspan: 4, class: "error" }, `robots unavailable: ${err.message}`)));
  }
}

// ---- one robot's report --------------------------------------------------------------------

async function openRobot(name) {
  const token = ++reportToken;
  for (const row of document.querySelectorAll(".robot-row")) row.classList.toggle("selected", row.dataset.name === name);
  const quick = $("robot-quick").checked;
  showRunning(name, quick);
  revealReport();
  try {
    const body = await getJSON(`/robots/${encodeURIComponent(name)}/validation${quick ? "?quick=true" : ""}`);
    if (token === reportToken) renderReport(body, { quick, exists: true });
  } catch (err) {
    if (token === reportToken) showReportError(`The dry run of ${name} could not run`, err);
  }
}
$("robot-quick").addEventListener("change", () => {
  const match = location.hash.match(/^#robot=([a-z0-9_]+)/);
  if (match) openRobot(match[1]);
});

/** On a narrow screen the report sits below the list and the form: bring it into view. */
function revealReport() {
  const box = $("robot-report");
  if (box.getBoundingClientRect().top > window.innerHeight * 0.8) box.scrollIntoView({ block: "start" });
}

/** "running the dry run… 4 s" until the answer comes: it takes seconds. */
function showRunning(name, quick) {
  clearInterval(reportTimer);
  const started = Date.now();
  const clock = el("span", { class: "muted" }, "");
  fill($("robot-report"), el("h2", {}, `Robot ${name}`),
    el("p", { class: "running" }, "running the dry run… ", clock),
    el("p", { class: "muted" }, quick ? "one placement per product: a few seconds"
      : "picks at every corner of the placement grid: 10-20 seconds (the first time; then it is kept)"));
  reportTimer = setInterval(() => { clock.textContent = `${Math.round((Date.now() - started) / 1000)} s`; }, 500);
}

function showReportError(title, err) {
  clearInterval(reportTimer);
  fill($("robot-report"), el("h2", {}, title), errorInWords(err));
}

/** An answer's error as sentences: the failed checks of a 422 one per line. */
function errorInWords(err) {
  const why = { 409: "The name is taken", 413: "Too large", 422: "Refused", 404: "Not found" }[err.status];
  const lines = String(err.message).split(" | ");
  return el("div", { class: "error" },
    el("p", {}, why ? `${why}: ` : "", lines[0]),
    lines.length > 1 ? el("ul", {}, lines.slice(1).map((line) => el("li", {}, line))) : null);
}

/** The report: verdict, one row per check, the two renders, the 3D view and the template. */
function renderReport(body, { quick = false, exists = false, stored = null } = {}) {
  clearInterval(reportTimer);
  const report = body.validation;
  const failed = report.checks.filter((c) => !c.ok);
  const verdict = failed.length
    ? `fails ${failed.length} of ${report.checks.length} checks` : `passes all ${report.checks.length} checks`;
  const about = [`dry run ${report.seconds} s`, quick ? "quick: one placement per product" : "every corner of the grid",
    stored === true ? "stored" : stored === false ? "not stored" : null].filter(Boolean).join(" · ");
  fill($("robot-report"),
    el("h2", {}, `Robot ${body.name} `,
      el("span", { id: "robot-verdict", class: `badge status-${failed.length ? "failed" : "succeeded"}` }, verdict)),
    el("p", { class: "muted" }, about),
    el("h3", {}, "Checks"),
    el("div", { class: "wide" }, checksTable(report.checks)),
    derivedViews(report.derived || {}),
    el("h3", {}, "At home"),
    renders(report.views || {}),
    exists ? robotViewer(body.name) : null,
    el("h3", {}, "Template ", el("small", { class: "muted" }, "each field and what it means")),
    el("div", { class: "wide" }, templateTable(body.template, body.fields || {})));
}

function checksTable(checks) {
  return el("table", { id: "checks", class: "checks" },
    el("thead", {}, el("tr", {}, ["check", "result", "what was found", "suggestion"].map((h) => el("th", {}, h)))),
    el("tbody", {}, checks.map((c) => {
      // A passing check with a suggestion is a note: it works, but something could be better.
      const kind = !c.ok ? "failed" : c.suggestion ? "note" : "passed";
      return el("tr", { class: `check ${kind}` }, el("td", {}, el("code", {}, c.name)),
        el("td", { class: "result" }, kind), el("td", {}, c.detail),
        el("td", {}, c.suggestion ? el("span", { class: "suggestion" }, c.suggestion) : ""));
    })));
}

/** What the dry run derived, drawn (robot_workspace.js): the workspace, the placements served. */
function derivedViews(derived) {
  const figure = workspaceFigure(derived.workspace);
  const table = servedTable(derived.placements_served);
  return el("div", {}, figure ? el("h3", {}, "Tool-down workspace") : null, figure,
    table ? el("h3", {}, "Placements served ", el("small", { class: "muted" }, "each product at each placement picked")) : null,
    table ? el("div", { class: "wide" }, table) : null);
}

function renders(views) {
  const figure = (id, src, caption) => (src ? el("figure", {},
    el("img", { id, src, alt: caption }), el("figcaption", {}, caption)) : null);
  return el("div", { class: "views" },
    figure("view-camera", views.camera, "the arm at home as the work camera sees it"),
    figure("view-overview", views.overview, "the cell from a corner, the arm at home"));
}

/** The robot at home in the 3D view (its own websocket path, no job), when the view is on. */
function robotViewer(name) {
  const box = el("div", {}, el("h3", {}, "3D view"));
  viewerSettings().then((info) => {
    if (!info.enabled) { box.append(el("p", { class: "muted" }, "The 3D view is off (ACTFLEX_VISER_PORT=0).")); return; }
    const base = viewerBase();
    const url = `http://${base}/?websocket=ws://${base}${info.robot_path}${encodeURIComponent(name)}`;
    const frame = el("iframe", { id: "robot-viewer", title: `3D view of ${name} at home in its cell` });
    box.firstChild.append(" ", el("a", { href: url, target: "_blank", rel: "noopener" }, "open in a new tab"),
      el("small", { class: "muted" }, " drag to orbit"));
    const holder = el("div", { class: "viewer-holder" }, frame);
    box.append(holder);
    whileLoading(holder, `robot=${encodeURIComponent(name)}`, () => { frame.src = embedded(url, frame); });
  });
  return box;
}

async function viewerSettings() {
  if (!viewerInfo) {
    try { viewerInfo = await getJSON("/viewer"); } catch (_) { viewerInfo = { enabled: false }; }
  }
  return viewerInfo;
}

function templateTable(template, fields) {
  const shown = (v) => (typeof v === "string" ? v : JSON.stringify(v));
  return el("table", { id: "template-fields", class: "fields" },
    el("thead", {}, el("tr", {}, el("th", {}, "field"), el("th", {}, "value"), el("th", {}, "what it means"))),
    el("tbody", {}, Object.entries(template).map(([key, value]) => el("tr", {},
      el("td", {}, el("code", {}, key)), el("td", { class: "value" }, value === null ? "–" : shown(value)),
      el("td", { class: "muted" }, fields[key] || "")))));
}

// ---- the upload form -------------------------------------------------------------------------

function setFormStatus(text, error = false) {
  fill($("robot-form-status"), text instanceof Node ? text : el("p", { class: error ? "error" : "muted" }, text));
}

/** The paths the URDF gives its files (filename="..."), read here so meshes can be sent under
 *  them: a browser knows only a file's own name. */
async function urdfFilenames(urdf) {
  if (!urdf) return [];
  const text = await urdf.text();
  return [...text.matchAll(/filename\s*=\s*["']([^"']+)["']/g)].map((m) => m[1].trim());
}

/** A mesh's name as the URDF gives it (meshes/link0.obj for link0.obj), else its own name. */
function meshName(file, named) {
  const matches = [...new Set(named.filter((n) => n === file.name || n.endsWith(`/${file.name}`)))];
  return matches.length === 1 ? matches[0] : file.name;
}

async function robotForm(f) {
  const form = new FormData();
  form.set("template", f.template.files[0]);
  if (f.package.files[0]) form.set("package", f.package.files[0]);
  const urdf = f.urdf.files[0];
  if (urdf) form.set("urdf", urdf);
  const named = await urdfFilenames(urdf);
  for (const mesh of f.meshes.files) form.append("meshes", mesh, meshName(mesh, named));
  return form;
}

$("robot-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  const f = event.target;
  const dry = !event.submitter || event.submitter.value === "dry";
  if (!f.template.files[0]) { setFormStatus("Choose the robot's template first.", true); return; }
  const buttons = f.querySelectorAll("button");
  for (const b of buttons) b.disabled = true;
  const token = ++reportToken;
  setFormStatus(dry ? "dry run…" : "uploading: the dry run comes first…");
  showRunning(f.template.files[0].name, false);
  revealReport();
  try {
    const response = await api(`/robots${dry ? "?dry_run=true" : ""}`, { method: "POST", body: await robotForm(f) });
    const body = await response.json();
    if (token !== reportToken) return;
    renderReport(body, { exists: body.stored, stored: body.stored });
    setFormStatus(body.stored ? `${body.name} is stored: jobs can use it now.`
      : `Dry run of ${body.name}: nothing was stored.`);
    if (body.stored) loadRobots();
  } catch (err) {
    if (token !== reportToken) return;
    showReportError(dry ? "The dry run could not run" : "Not uploaded", err);
    setFormStatus(err.status === 422 && !dry ? "Not stored: a dry run shows the whole report." : "Nothing was stored.", true);
  } finally {
    for (const b of buttons) b.disabled = false;
  }
});

route();
