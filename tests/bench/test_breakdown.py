"""`python -m app.bench.breakdown`: it runs, and every function it times is really called (a
timer on a name nobody looks up any more would read 0 and hide where the time goes)."""

from __future__ import annotations

from app.bench import breakdown


def test_every_timed_function_is_called_in_a_job(capsys):
    rows = breakdown.main(["SB", "panda", "1"])
    labels = {label for _owner, _name, label in breakdown.TIMED}
    assert {label for label, (_ms, calls) in rows.items() if calls > 0} == labels
    assert "SB on panda, mean of 1 jobs" in capsys.readouterr().out
