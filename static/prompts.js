// ACT-FLEX monitor: questions to a person, as a banner over the job.
"use strict";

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
  // The job as last drawn, not as it was when this fetch began: the badge may have moved on
  // (paused by the question) while the prompts were on their way.
  $("prompts").replaceChildren(...open.map((p) => promptBanner(job, p, job.data || data)));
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
      prompt.kind || "", expires].filter(Boolean).join(" · "),
    // Drawn here and kept in step with the badge by renderJob (not once per question).
    data ? [" · job ", el("span", { class: `prompt-job-status status-${statusClass(data)}` }, statusText(data))] : null),
    frame ? el("button", { type: "button", class: "thumb-button", title: "enlarge what the camera saw",
      onclick: () => showFrame(`/api/blobs/${frame}`, prompt.question || "what the camera saw") },
    el("img", { class: "thumb", src: `/api/blobs/${frame}`, alt: "what the camera saw" })) : null,
    el("div", { class: "choices" }, buttons,
      choices.includes("placed") ? el("label", { class: "muted" }, simulate, " simulated cell: put the part back for me") : null,
      out));
}

