"""The live table of ``lagless bench --live``: the machine's floor row and the table itself
(the live runs are the slow part; tests/test_live.py runs them)."""

from __future__ import annotations

from rich.console import Console

from lagless.bench.live import empty_loop, print_live


def test_the_empty_loop_measures_a_lateness_for_every_tick() -> None:
    floor = empty_loop(0.05)
    assert 0.0 <= floor["lateness_p50_ms"] <= floor["lateness_p99_ms"] <= floor["lateness_max_ms"]
    assert 0.0 <= floor["missed_share"] <= 1.0
    assert floor["ticks"] == 50  # every tick of the 0.05 s at 1 kHz was paced and measured


def test_the_table_shows_every_run() -> None:
    row = {"lateness_p50_ms": 0.01, "lateness_p99_ms": 0.2, "lateness_max_ms": 3.0, "missed_share": 0.002}
    rows = {
        "seconds": 60.0,
        "empty_loop": row,
        "local": row,
        "remote": row,
        "normal_priority": {"local": row, "remote": row},
        "xu_exploration": {"local": row, "remote": row},
        "xu_perception_in_loop": {"local": row, "remote": row},
        "target": {"text": "local p99 < 0.5 ms, < 0.1 % missed", "met": False},
        "robot_target": {"text": "xu_exploration's robot loop < 1 % missed", "met": True},
        "transport": {"p50_us": 260.0, "p99_us": 640.0, "sent": 3000, "received": 3000},
    }
    console = Console(record=True, width=200)
    print_live(console, rows)
    text = console.export_text()
    assert "the machine's floor" in text and "--priority normal" in text and "xu_exploration" in text
    assert "robot loop < 1 % missed, met: yes" in text
    assert text.count("0.20 %") == 9 and "perception=loop (baseline)" in text
