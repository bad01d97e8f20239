// ACT-FLEX monitor: the job list: links, columns, filters, search, pages, and two jobs picked
// for a side-by-side comparison. Live: polled quickly while a listed job is active.
"use strict";

const JOB_PAGE = 30;
// The filters and search of the list, as GET /api/jobs takes them; `pages` how many pages
// of JOB_PAGE are shown (the "more" button adds one), `picked` the jobs ticked to compare.
const jobList = { filters: { status: "", scene: "", robot: "", q: "" }, pages: 1, picked: [] };

let jobsTimer = null;
async function refreshJobs() {
  clearTimeout(jobsTimer);
  let active = false;
  try {
    const { jobs, total, more } = await listedJobs();
    active = jobs.some((j) => !TERMINAL.includes(j.status));
    $("job-rows").replaceChildren(...jobs.map(jobRow));
    if (!jobs.length) {
      const filtered = Object.values(jobList.filters).some(Boolean);
      $("job-rows").append(el("tr", {}, el("td", { colspan: JOB_COLUMNS.length + 1, class: "muted" },
        filtered ? "no job matches these filters" : "no jobs yet")));
    }
    $("job-count").textContent = `${jobs.length} of ${total}`;
    $("job-more").hidden = !more;
    keepRevealed();
    getJSON("/health").then(showHealth).catch(() => {});
  } catch (err) {
    $("health").textContent = `server unreachable (${err.message})`;
  }
  jobsTimer = setTimeout(refreshJobs, active ? 1500 : 6000);
}

/** The shown pages of the list, followed through X-Next-Cursor; the total from X-Total-Count. */
async function listedJobs() {
  const params = new URLSearchParams({ limit: JOB_PAGE });
  for (const [k, v] of Object.entries(jobList.filters)) if (v) params.set(k, v);
  const jobs = [];
  let total = 0;
  let cursor = null;
  for (let page = 0; page < jobList.pages; page += 1) {
    if (cursor) params.set("cursor", cursor);
    const response = await api(`/jobs?${params}`);
    jobs.push(...(await response.json()));
    total = Number(response.headers.get("X-Total-Count") || jobs.length);
    cursor = response.headers.get("X-Next-Cursor");
    if (!cursor) break;
  }
  return { jobs, total, more: !!cursor };
}

const duration = (j) => (j.started_at ? (j.finished_at || Date.now() / 1000) - j.started_at : null);
const allScore = (j) => (j.result && j.result.metrics ? j.result.metrics.all : null);
const fmtDuration = (s) => (s === null ? "–" : s >= 90 ? `${(s / 60).toFixed(1)} min` : `${s.toFixed(1)} s`);

// The list's columns: heading and cell. The job's id is a link (#job=<id>): it opens with the
// keyboard, in a new tab, and can be copied.
const JOB_COLUMNS = [
  ["job", (j) => el("td", {}, el("a", { href: `#job=${j.id}`, class: "job-link", title: j.id }, el("code", {}, short(j.id))))],
  ["task", (j) => el("td", { class: "task", title: j.task }, j.task)],
  ["product", (j) => el("td", {}, j.scene)],
  ["robot", (j) => el("td", {}, j.robot)],
  ["status", (j) => statusCell(j)],
  ["steps", (j) => el("td", {}, el("progress", { max: 1, value: j.progress || 0 }), ` ${doneSteps(j)}/${j.steps_planned || "?"}`)],
  ["submitted", (j) => el("td", { title: new Date(j.created_at * 1000).toLocaleString() }, when(j.created_at))],
  ["took", (j) => el("td", { class: "num" }, fmtDuration(duration(j)))],
  ["score", (j) => el("td", { class: "num", title: "all parts, Eq. 2" }, allScore(j) === null ? "–" : num(allScore(j), 2))],
];

function jobRow(j) {
  const picked = jobList.picked.includes(j.id);
  const pick = el("input", { type: "checkbox", checked: picked, title: "pick two jobs to compare",
    "aria-label": `compare job ${short(j.id)}`, onchange: () => pickForComparison(j.id, pick.checked) });
  return el("tr", { class: `job-row${current && current.id === j.id ? " selected" : ""}`, "data-id": j.id,
    onclick: (event) => { if (!event.target.closest("a, input")) openJob(j.id, true); } },
  el("td", {}, pick), JOB_COLUMNS.map(([, cell]) => cell(j)));
}

function pickForComparison(id, on) {
  jobList.picked = on ? [...jobList.picked.filter((x) => x !== id), id].slice(-2) : jobList.picked.filter((x) => x !== id);
  for (const box of document.querySelectorAll("#job-rows input[type=checkbox]")) {
    box.checked = jobList.picked.includes(box.closest("tr").dataset.id);
  }
  $("job-compare").disabled = jobList.picked.length !== 2;
}

$("job-compare").addEventListener("click", () => { location.hash = `#compare=${jobList.picked.join(",")}`; });
$("job-more").addEventListener("click", () => { jobList.pages += 1; refreshJobs(); });

// Filters apply as they change; the search once typing pauses.
let jobSearchTimer = null;
for (const name of ["status", "scene", "robot", "q"]) {
  $(`job-filter-${name}`).addEventListener(name === "q" ? "input" : "change", () => {
    clearTimeout(jobSearchTimer);
    jobSearchTimer = setTimeout(() => {  // every filter read again: a pending search too
      for (const key of Object.keys(jobList.filters)) jobList.filters[key] = $(`job-filter-${key}`).value.trim();
      jobList.pages = 1;
      refreshJobs();
    }, name === "q" ? 250 : 0);
  });
}

/** The filters' choices: the statuses the store defines, the products and robots there are. */
function fillJobFilters(robots, scenes) {
  for (const s of ["queued", "running", "paused", "succeeded", "failed", "cancelled"]) $("job-filter-status").add(new Option(s, s));
  for (const s of scenes) $("job-filter-scene").add(new Option(s.name, s.name));
  for (const r of robots) $("job-filter-robot").add(new Option(r.name, r.name));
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

const SHORTFALL_KINDS = ["skipped", "failed", "cancelled", "not_run"];

function statusCell(job) {
  const o = job.outcome || {};
  const count = (kind) => (Array.isArray(o[kind]) ? o[kind].length : o[kind] || 0);
  const title = SHORTFALL_KINDS.filter((k) => count(k)).map((k) => `${count(k)} ${k.replace("_", " ")}`).join(", ") || null;
  return el("td", { class: `status status-${statusClass(job)}`, title }, statusText(job));
}
