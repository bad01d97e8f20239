"""GET /metrics: the service in the Prometheus text format (prometheus-client).

Every figure is read from the store at scrape time (app/store/tallies.py), so the workers of
every process and host are counted without a shared directory of per-process files, and a
scrape of any API instance gives the same answer. Reads need a key once keys exist, as every
read does: give Prometheus one with `authorization: {credentials: KEY}` in the scrape config.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from fastapi import APIRouter, Response
from prometheus_client import CONTENT_TYPE_LATEST, CollectorRegistry, generate_latest
from prometheus_client.core import (
    CounterMetricFamily,
    GaugeMetricFamily,
    HistogramMetricFamily,
    Metric,
)

from app.api.deps import DbDep, SettingsDep
from app.config import Settings
from app.store import queries as q
from app.store import tallies
from app.store.engines import Database

router = APIRouter(tags=["health"])

JOB_SECONDS = (0.5, 1, 2, 5, 10, 30, 60, 120, 300, 600, 1800)
STEP_SECONDS = (0.1, 0.25, 0.5, 1, 2, 5, 10, 30, 60, 300)
CALL_SECONDS = (0.005, 0.025, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30, 60)


class StoreCollector:
    """The store's tallies as metric families, read afresh at each scrape."""

    def __init__(self, db: Database, settings: Settings):
        self.db, self.settings = db, settings

    def collect(self) -> Iterator[Metric]:
        """Every family, in the order a reader scans them."""
        yield from self._jobs()
        yield from self._model_calls()
        yield from self._workers()

    def _jobs(self) -> Iterator[Metric]:
        by_status = tallies.jobs_by_status(self.db)
        jobs = GaugeMetricFamily("actflex_jobs", "Jobs in the store by status",
                                 labels=["status"])
        for status, count in sorted(by_status.items()):
            jobs.add_metric([status], count)
        yield jobs
        yield GaugeMetricFamily("actflex_queue_depth", "Jobs queued for a worker",
                                value=by_status.get("queued", 0))
        yield _histogram("actflex_job_duration_seconds", "Wall time of a job from its start "
                         "to its end, by final status", "status",
                         tallies.job_durations(self.db, JOB_SECONDS))
        yield _histogram("actflex_step_duration_seconds", "Wall time of a finished step, by "
                         "its status", "status", tallies.step_durations(self.db, STEP_SECONDS))
        yield CounterMetricFamily("actflex_safety_stops", "Safety stops that took effect",
                                  value=tallies.safety_stops(self.db))

    def _model_calls(self) -> Iterator[Metric]:
        labels = ["module", "provider", "model"]
        calls = CounterMetricFamily("actflex_model_calls", "Model-call attempts (trace rows)",
                                    labels=[*labels, "outcome"])
        retries = CounterMetricFamily("actflex_model_call_retries", "Attempts after the "
                                      "first of one call: re-asks and failed HTTP attempts",
                                      labels=labels)
        retried: dict[tuple[str, str, str], int] = {}
        for module, provider, model, ok, again, n in tallies.model_calls(self.db):
            calls.add_metric([module, provider, model, "accepted" if ok else "rejected"], n)
            if again:
                retried[(module, provider, model)] = retried.get((module, provider, model), 0) + n
        for key, n in sorted(retried.items()):
            retries.add_metric(list(key), n)
        yield calls
        yield retries
        yield _histogram("actflex_model_call_latency_seconds", "Latency of one model-call "
                         "attempt, by module", "module",
                         tallies.model_latencies(self.db, CALL_SECONDS))

    def _workers(self) -> Iterator[Metric]:
        s = self.settings
        beats, _now = q.live_workers(self.db, within_s=max(s.lease_seconds,
                                                             3 * s.heartbeat_seconds))
        last = GaugeMetricFamily("actflex_worker_heartbeat_timestamp_seconds", "A live "
                                 "worker's last heartbeat (the store's clock)",
                                 labels=["worker", "host"])
        done = CounterMetricFamily("actflex_worker_jobs", "Jobs a live worker has run",
                                   labels=["worker", "host"])
        for beat in beats:
            last.add_metric([beat.id, beat.host], beat.beat_at)
            done.add_metric([beat.id, beat.host], beat.jobs_done)
        yield GaugeMetricFamily("actflex_workers", "Live workers (by heartbeat)",
                                value=len(beats))
        yield last
        yield done


def _histogram(name: str, doc: str, label: str,
               groups: dict[Any, tallies.Distribution]) -> HistogramMetricFamily:
    """A histogram family with one labelled series per group."""
    family = HistogramMetricFamily(name, doc, labels=[label])
    for key, dist in sorted(groups.items(), key=lambda kv: str(kv[0])):
        family.add_metric([str(key)], [(_bound(b), n) for b, n in dist.buckets], dist.total)
    return family


def _bound(bound: float) -> str:
    """A bucket's upper bound as Prometheus writes it."""
    return "+Inf" if bound == float("inf") else repr(float(bound))


@router.get("/metrics", response_class=Response,
            responses={200: {"content": {CONTENT_TYPE_LATEST: {}},
                             "description": "The Prometheus text exposition format"}})
def metrics(db: DbDep, settings: SettingsDep) -> Response:
    """Jobs by status, queue depth, job and step durations, model calls (accepted, rejected,
    retried) and their latency by module, safety stops, live workers and their heartbeats."""
    registry = CollectorRegistry(auto_describe=False)
    registry.register(StoreCollector(db, settings))
    return Response(generate_latest(registry), media_type=CONTENT_TYPE_LATEST)
