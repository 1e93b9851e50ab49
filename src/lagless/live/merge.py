"""Both sides' outputs of a live run as one run: ``lagless merge DIR DIR [--out DIR]``.

Each side of a live run writes its own half (its series, its metrics, its figures), since
the two sides may run on two machines and share nothing but packets. Once both folders are
in one place, :func:`merge_sides` puts them together as the simulated run would have made
them: the series of both halves on one time base, the metrics that need both (for
``direct`` the position and force tracking errors, for ``xu_exploration`` the force
agreement within the JND), the scenario's figures, and both sides' own metrics.

The time base: each side records one sample per tick from tick 0, the instant both agreed
on at the start (:mod:`lagless.live.start`), so sample k of either side is the same instant
(to the clock offset the handshake measured and how late each loop started, both in the
side's metrics). A side that stopped earlier shortens the merged run to its length.

Both folders must hold a ``run.mcap`` of the same scenario, seed and config, one from each
side; anything else is refused in one line. A metric that both sides report with different
values (their loop's lateness, the link as each saw it) is kept once per side, as
``local_NAME`` and ``remote_NAME``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from lagless.config import apply_overrides
from lagless.errors import ConfigError, DecodeError
from lagless.link.session_config import differing_parameters, flat_parameters
from lagless.live.registry import get_servable
from lagless.results import MetricValue, RunResult

__all__ = ["SideOutput", "load_side", "merge_sides"]

_RESERVED = ("/config", "/metrics")


@dataclass
class SideOutput:
    """One side's half of a live run, read back from its folder."""

    scenario: str
    seed: int
    config: dict[str, Any]  # the scenario's config, as a nested dict (without "live")
    live: dict[str, Any]  # the side's own part: side, endpoint, session, ...
    time: np.ndarray  # (N,) [s]
    series: dict[str, np.ndarray]
    metrics: dict[str, Any]

    @property
    def side(self) -> str:
        return str(self.live.get("side", "?"))


def _column(values: list[Any]) -> np.ndarray:
    """A series from its JSON values: booleans and whole numbers keep their kind, anything
    with a null (a NaN when written) or a fraction is float, null → NaN."""
    flat = np.asarray(values, dtype=object).ravel()
    if flat.size and all(type(v) is bool for v in flat):
        return np.asarray(values, dtype=bool)
    if flat.size and all(type(v) is int for v in flat):
        return np.asarray(values, dtype=np.int64)
    return np.asarray(values, dtype=np.float64)  # None → nan


def load_side(folder: str | Path) -> SideOutput:
    """The half of a live run written in ``folder`` by ``lagless serve ... --out folder``."""
    from lagless.report.mcap_log import read_mcap

    path = Path(folder) / "run.mcap"
    if not path.is_file():
        raise ConfigError(f"{folder}: no run.mcap here (the folder of a side's --out is needed)")
    channels = read_mcap(path)
    head = channels.get("/config", [])
    if not head or not isinstance(head[0].get("config"), dict):
        raise DecodeError(f"{path}: no /config message; not a run written by lagless")
    setup = head[0]
    config = dict(setup["config"])
    live = config.pop("live", None)
    if not isinstance(live, dict) or live.get("side") not in ("remote", "local"):
        raise ConfigError(f"{path}: not one side of a live run (its config has no live side)")
    series: dict[str, np.ndarray] = {}
    time: np.ndarray | None = None
    for topic, messages in channels.items():
        if topic in _RESERVED or not messages:
            continue
        t = np.asarray([m["t"] for m in messages], dtype=np.float64)
        if time is None:
            time = t
        elif t.shape != time.shape or not np.allclose(t, time):
            raise DecodeError(f"{path}: topic {topic} has other sample times than the rest")
        for name in messages[0]:
            if name != "t":
                series[name] = _column([m.get(name) for m in messages])
    if time is None:
        raise DecodeError(f"{path}: no samples")
    metrics = channels.get("/metrics", [{}])[-1] if channels.get("/metrics") else {}
    scenario, seed = str(setup["scenario"]), int(setup["seed"])
    return SideOutput(scenario, seed, config, live, time, series, metrics)


def _merged_metrics(local: dict[str, Any], remote: dict[str, Any]) -> dict[str, MetricValue]:
    out: dict[str, MetricValue] = {}
    for name in dict.fromkeys([*local, *remote]):
        if name in local and name in remote and local[name] != remote[name]:
            out[f"local_{name}"] = local[name]
            out[f"remote_{name}"] = remote[name]
        else:
            out[name] = local[name] if name in local else remote[name]
    return out


def merge_sides(first: str | Path, second: str | Path) -> RunResult:
    """The run of which ``first`` and ``second`` are the two sides' folders (either order)."""
    a, b = load_side(first), load_side(second)
    if a.side == b.side:
        raise ConfigError(f"both folders hold the {a.side} side; one of each side is needed")
    local, remote = (a, b) if a.side == "local" else (b, a)
    if (local.scenario, local.seed) != (remote.scenario, remote.seed):
        raise ConfigError(
            f"the sides are of different runs: {local.scenario!r} seed {local.seed} (local) "
            f"against {remote.scenario!r} seed {remote.seed} (remote)"
        )
    differ = differing_parameters(local.config, remote.config)
    if differ:
        ours, theirs = flat_parameters(local.config), flat_parameters(remote.config)
        named = [f"{k}={ours.get(k)} (local) / {theirs.get(k)} (remote)" for k in differ[:4]]
        raise ConfigError(f"the sides ran with different configs: {', '.join(named)}")
    if local.live.get("session") != remote.live.get("session"):
        raise ConfigError(
            f"the sides are of different sessions: {local.live.get('session')!r} (local) "
            f"against {remote.live.get('session')!r} (remote)"
        )
    from lagless.scenarios import get_scenario

    entry = get_servable(local.scenario)
    settings = [f"{name}={value}" for name, value in flat_parameters(local.config).items()]
    config = apply_overrides(get_scenario(local.scenario).default_config(), settings)
    n = min(local.time.size, remote.time.size)
    if not np.allclose(local.time[:n], remote.time[:n]):
        raise ConfigError("the sides' sample times differ: not the ticks of one live run")
    t = local.time[:n]
    series = {name: values[:n] for side in (local, remote) for name, values in side.series.items()}
    metrics = _merged_metrics(local.metrics, remote.metrics)
    metrics.update(entry.joint_metrics(config, series))
    metrics["merged_samples"] = n
    result = entry.result(config, local.seed, t, series, metrics)
    result.config = {**result.config, "live": {"local": local.live, "remote": remote.live}}
    return result
