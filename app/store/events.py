"""Every type of event the store writes to a job's log, defined once.

The event stream (`GET /api/jobs/{id}/events`) names each event by its type, and a browser's
EventSource delivers only the types it listens for: the monitor reads this list from
`GET /api/events/types`, and `queries.add_event` refuses a type that is not here, so a new
event is added in one place and reaches every client.
"""

from __future__ import annotations

EVENT_TYPES: dict[str, str] = {
    "job.queued": "submitted (or re-run) and waiting for a worker",
    "job.running": "a worker claimed it",
    "job.succeeded": "ended with every step run (some may have been skipped)",
    "job.failed": "ended by an error, with its reason",
    "job.cancelled": "ended on request; lists the steps it never ran",
    "job.reclaimed": "its worker's lease expired and another worker took it over",
    "job.requeued": "its worker shut down; back in the queue",
    "job.cancel_requested": "a cancel was asked for",
    "job.pause_requested": "a pause was asked for (it parks at the step's end)",
    "job.stop_requested": "a safety stop was asked for",
    "job.halted": "the safety stop took effect, with its latency and what the job was doing",
    "job.paused": "parked: paused by a person, a safety stop, or a question to a person",
    "job.resumed": "back in the queue after a pause or an answer",
    "job.preparing": "a worker is getting the job ready before its next motion (what: "
                     "building or restoring the cell, decoding the drawing)",
    "job.final_look": "after the last step, what the camera still sees of the parts the "
                      "plan removed (left_in_place; empty: the task is done)",
    "plan.decoded": "the drawing was decoded into steps",
    "plan.amended": "the camera saw more parts of a planned colour than steps for them: "
                    "steps were added (what was seen, why, added_steps)",
    "plan.reordered": "a rehearsal moved a step ahead, or memory gave an order that worked "
                      "(why): the remaining steps' new order",
    "plan.warning": "the task names nothing the drawing or the product shows",
    "step.started": "a step began",
    "step.entity": "the step's part was named",
    "step.knowledge": "library passages were retrieved for the step",
    "step.frame": "a camera frame was taken",
    "step.keypoint": "the part was located (pixel and 3D point)",
    "step.rehearsal": "the pick was rehearsed against the belief: believed, predicted, decided",
    "step.action": "the action to run was chosen",
    "step.outcome": "the robot ran the action",
    "step.verified": "the result was checked from new images",
    "step.waiting": "the part is missing: a question to a person follows",
    "step.stopped": "a safety stop caught the step",
    "step.succeeded": "the step ended well",
    "step.failed": "the step ended with an error",
    "step.skipped": "the step was skipped (a rule, a person or the step policy)",
    "step.cancelled": "the job was cancelled while the step was under way",
    "model_call": "a module asked its model (one trace row)",
    "prompt.opened": "a question to a person",
    "prompt.answered": "a person answered",
    "prompt.expired": "nobody answered in time",
    "scene.part_placed": "the simulated cell put a missing part back, as a person would",
    "memory.stored": "a finished step was kept as an experience for later jobs (episodic memory)",
    "arm.returned_home": "a resumed job's arm went home before its step started over",
}
