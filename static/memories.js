// ACT-FLEX monitor, the memories page (#memories): the episodic memory jobs left behind
// (GET /api/memories, newest first, ?q= to search), each row with the job it came from and a
// way to forget it (DELETE /api/memories/{id}). Uses app.js's helpers: $, el, fill, api,
// getJSON, short, vec.
"use strict";

const MEMORY_LIMIT = 200;  // the newest this many; a search narrows the rest down
const SEARCH_DELAY_MS = 300;  // typing pauses this long before the search is sent
// The list being waited for: an answer for an older search is dropped.
let memoryToken = 0;
let searchTimer = null;

// ---- which page ------------------------------------------------------------------------------

/** Show the memories when the address is #memories. Runs after robots.js's route (a later
 *  listener), which knows only jobs and robots, so this one has the last word. */
function routeMemories() {
  const on = location.hash === "#memories";
  $("memories-view").hidden = !on;
  $("nav-memories").classList.toggle("current", on);
  if (!on) return;
  $("jobs-view").hidden = true;
  $("robots-view").hidden = true;
  $("nav-jobs").classList.remove("current");
  $("nav-robots").classList.remove("current");
  loadMemories();
}
window.addEventListener("hashchange", routeMemories);

// ---- the list --------------------------------------------------------------------------------

function setMemoryStatus(text, error = false) {
  fill($("memory-status"), text ? el("p", { class: error ? "error" : "muted" }, text) : null);
}

async function loadMemories() {
  const token = ++memoryToken;
  const q = $("memory-search").value.trim();
  const query = `limit=${MEMORY_LIMIT}${q ? `&q=${encodeURIComponent(q)}` : ""}`;
  try {
    const rows = await getJSON(`/memories?${query}`);
    if (token !== memoryToken) return;
    renderMemories(rows, q);
  } catch (err) {
    if (token !== memoryToken) return;
    fill($("memory-list"));
    setMemoryStatus(`Memories unavailable: ${err.message}`, true);
  }
}

function renderMemories(rows, q) {
  if (!rows.length) {
    fill($("memory-list"), el("p", { id: "memory-empty", class: "empty muted" }, q
      ? `No memories match "${q}".`
      : "No memories yet: every finished step of a job run with memory on leaves one here."));
    setMemoryStatus("");
    return;
  }
  const more = rows.length >= MEMORY_LIMIT ? ` (the newest ${MEMORY_LIMIT}; search to find older ones)` : "";
  setMemoryStatus(`${rows.length} ${rows.length === 1 ? "memory" : "memories"}${q ? ` matching "${q}"` : ""}${more}`);
  const heads = ["when", "robot", "product", "part", "step", "status", "grip offset", "failed grips",
    "answer", "job", ""];
  fill($("memory-list"), el("table", { id: "memory-table", class: "memories" },
    el("thead", {}, el("tr", {}, heads.map((h) => el("th", {}, h)))),
    el("tbody", {}, rows.map((m) => memoryRow(m, heads)))));
}

/** One experience as a row; each cell carries its column's name for the stacked narrow layout. */
function memoryRow(m, heads) {
  const part = [m.part_color, m.part_name].filter(Boolean).join(" ");
  const cells = [
    new Date(m.created_at * 1000).toLocaleString(),
    m.robot,
    (m.signature || []).length ? m.signature.map((s) => el("span", { class: "chip" }, s)) : m.product,
    [part, m.part_type && m.part_type !== m.part_name ? el("small", { class: "muted" }, ` ${m.part_type}`) : null],
    [el("small", { class: "muted" }, `step ${m.step_index + 1} `), m.step_text],
    [el("span", { class: `status-${m.status}` }, m.status.replace("_", " ")),
      m.reason ? el("small", { class: "muted" }, ` · ${m.reason.replaceAll("_", " ")}`) : null],
    m.grip_offset ? el("span", { title: m.grip_offset_m ? `${vec(m.grip_offset_m)} m from the top face's centre` : null },
      vec(m.grip_offset, 2)) : el("span", { class: "muted" }, "none sealed"),
    failedGrips(m.failed_grips || []),
    m.answer || el("span", { class: "muted" }, "–"),
    el("a", { class: "job-link", href: `#job=${m.job_id}`, title: `job ${m.job_id}` }, el("code", {}, short(m.job_id))),
    el("button", { type: "button", class: "secondary forget", onclick: () => forget(m, part) }, "Delete"),
  ];
  return el("tr", { class: "memory-row", "data-id": m.id },
    cells.map((c, i) => el("td", { "data-label": heads[i] }, c)));
}

/** "2: grip failed ×2" with each grip's reason and message on hover. */
function failedGrips(grips) {
  if (!grips.length) return el("span", { class: "muted" }, "0");
  const counts = new Map();
  for (const g of grips) {
    const why = (g.reason || "failed").replaceAll("_", " ");
    counts.set(why, (counts.get(why) || 0) + 1);
  }
  const reasons = [...counts].map(([why, n]) => (n > 1 ? `${why} ×${n}` : why)).join(", ");
  const details = grips.map((g) => [g.reason, g.message].filter(Boolean).join(": ")).join("\n");
  return el("span", { class: "failed-grips", title: details || null }, `${grips.length}: ${reasons}`);
}

async function forget(m, part) {
  if (!confirm(`Delete the memory of ${part || "this part"} (job ${short(m.job_id)}, step ${m.step_index + 1})? `
    + "Later jobs will no longer recall it.")) return;
  try {
    await api(`/memories/${m.id}`, { method: "DELETE" });
  } catch (err) {
    setMemoryStatus(`Not deleted: ${err.message}`, true);
    return;
  }
  await loadMemories();
  // After the list's own count, so the person sees what happened.
  $("memory-status").prepend(el("p", { class: "muted" }, `Deleted the memory of ${part || "the part"}.`));
}

$("memory-search").addEventListener("input", () => {
  clearTimeout(searchTimer);
  searchTimer = setTimeout(loadMemories, SEARCH_DELAY_MS);
});
$("memory-form").addEventListener("submit", (event) => {
  event.preventDefault();  // Enter searches at once
  clearTimeout(searchTimer);
  loadMemories();
});

routeMemories();
