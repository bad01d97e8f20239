// ACT-FLEX monitor: start-up, once every script of the page is loaded.
"use strict";

// A #job=<id> link (the memories page has them) opens that job; on the next turn, once the
// later hashchange listeners have shown the jobs page, so the job can be scrolled to.
window.addEventListener("hashchange", () => {
  const match = location.hash.match(/^#job=([0-9a-f]+)/);
  if (match) setTimeout(() => openJob(match[1], true));
});

// A running job's clock and progress move between its events (frames are not events): read
// it every second while it runs; a job still going otherwise every 5 s, a safety net for
// event types this page does not know yet.
let ticks = 0;
setInterval(() => {
  ticks += 1;
  if (!current || current.ended) return;
  if ((current.data && current.data.status === "running") || ticks % 5 === 0) refreshJob();
}, 1000);

loadChoices().catch((err) => { $("health").textContent = err.message; }).finally(() => {
  refreshJobs();
  const match = location.hash.match(/job=([0-9a-f]+)/);
  if (match) openJob(match[1], true);
  const pair = location.hash.match(/^#compare=([0-9a-f]+),([0-9a-f]+)/);
  if (pair) openComparison([pair[1], pair[2]]);
});
