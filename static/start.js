// ACT-FLEX monitor: start-up, once every script of the page is loaded.
"use strict";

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
  const pair = location.hash.match(/^#compare=([0-9a-f]+),([0-9a-f]+)/);
  if (pair) openComparison([pair[1], pair[2]]);
});
