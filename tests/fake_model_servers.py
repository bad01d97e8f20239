"""The fake model servers live in `app.bench.fake_models` (benchmarks use them too)."""

from app.bench.fake_models import FakeModelServer, Faults, infer_module, solve  # noqa: F401
