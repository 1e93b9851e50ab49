"""``lagless reproduce space``: the space paper's experiments (Sec. IV), their figures, and
Table I and the prediction errors next to what the runs measured.

It runs ``catching`` at every cell of Table I (the display modes and delays the paper tried,
five trials each, or ``trials``) as a sweep (:mod:`lagless.sweep`: one task per trial, on a
local Dask cluster, its tables in ``catching_sweep/``, each cell's counts its trials'
sums), and ``contact`` for each of its cases (Figs. 6-7, five trials each); keeps each
contact run's outputs (``metrics.json``, ``run.mcap``, figures) and those of the first
catching trial at 1 s with full prediction (Fig. 5) in a folder of its own; copies
the figures that correspond to the paper's Figs. 5-7 to the top of ``out``; and writes
``summary.md``: the catch table, the RMSE of the prediction for both estimators and the local
model's error, paper against measured, and whether Table I's trend holds (the full
prediction catches at every delay; without it, catching degrades with the delay).
"""

from __future__ import annotations

import itertools
import shutil
from collections.abc import Sequence
from contextlib import nullcontext
from pathlib import Path
from typing import Any

from lagless.config import apply_overrides
from lagless.report.claims import metric_text
from lagless.report.reproduce import ProgressFactory
from lagless.results import RunResult
from lagless.scenarios import get_scenario
from lagless.sweep import SweepSpec, run_sweep
from lagless.sweep.stats import Interval, wilson_interval
from lagless.sweep.table import read_table
from lagless.systems.space.contact import CASES

__all__ = ["LONG_DELAYS", "SPACE_FIGURES", "TABLE_I", "plot_long_delays", "reproduce_space"]

TABLE_I: dict[tuple[str, float], tuple[int, int, int]] = {
    ("none", 0.0): (5, 0, 2),
    ("none", 0.5): (1, 4, 0),
    ("none", 1.0): (0, 5, 1),
    ("robot_only", 0.5): (5, 0, 4),
    ("robot_only", 1.0): (2, 3, 4),
    ("robot_only", 2.0): (0, 5, 4),
    ("full", 0.5): (5, 0, 0),
    ("full", 1.0): (5, 0, 3),
    ("full", 2.0): (5, 0, 3),
}
"""Table I of the paper: (display mode, round-trip delay [s]) → (catches, misses, hits)."""

LONG_DELAYS = (3.0, 5.0, 7.0, 10.0)
"""Round trips beyond the paper's [s] at which full prediction is tried too (an Earth-Moon
round trip is about 2.6 s, ETS-VII's was about 7 s)."""

_PAPER_RMSE = {
    0.5: (0.0074, 0.0111),
    1.0: (0.0091, 0.0162),
    2.0: (0.0344, 0.0158),
}  # [m], x and y (Sec. IV-A)
_PAPER_LOCAL_ERROR_Y = 0.0054  # [m], the push from rest, five trials (Sec. IV-B)
_MODE_NAMES = {
    "none": "no prediction",
    "robot_only": "robot prediction only",
    "full": "robot and pod prediction",
}

SPACE_FIGURES = (
    "fig5_prediction.png",
    "fig6_push.png",
    "fig6_stop_push.png",
    "fig7_side_push.png",
    "fig7_robot.png",
    "long_delay_catch_rate.png",
)
"""The figures :func:`reproduce_space` writes at the top of its output folder."""


def _cm(value: object) -> str:
    return "-" if not isinstance(value, float) else f"{100 * value:.2f}"


def _rmse_text(value: object) -> str:
    if not isinstance(value, dict):
        return "-"
    return f"{_cm(value.get('x'))} / {_cm(value.get('y'))}"


def _cell_rmse_text(cell: dict[str, Any], name: str) -> str:
    """A sweep cell's RMSE (columns ``NAME.x``, ``NAME.y``: the mean over its trials)."""
    return f"{_cm(cell.get(name + '.x'))} / {_cm(cell.get(name + '.y'))}"


def _trend(catching: dict[tuple[str, float], dict[str, Any]]) -> tuple[bool, bool]:
    """Whether the full prediction caught in every trial at every delay of Table I, and whether
    the other modes catch no more at a longer delay than at a shorter one (and fewer at the
    longest)."""
    full = all(
        int(r["catches"]) == int(r["trials"])
        for cell, r in catching.items()
        if cell[0] == "full" and cell in TABLE_I
    )
    degrade = True
    for mode in ("none", "robot_only"):
        delays = sorted(d for (m, d) in catching if m == mode)
        counts = [int(catching[(mode, d)]["catches"]) for d in delays]
        degrade = degrade and all(b <= a for a, b in itertools.pairwise(counts)) and counts[-1] < counts[0]
    return full, degrade


def _summary(
    catching: dict[tuple[str, float], dict[str, Any]],
    contact: dict[str, RunResult],
    seed: int,
    overrides: Sequence[str],
    arrival: tuple[float, float],
) -> str:
    full, degrade = _trend(catching)
    lines = [
        "# Reproduction: time-delayed teleoperation with moving objects (the space paper, Sec. IV)",
        "",
        f"Seed {seed}" + (f", overrides: {' '.join(overrides)}" if overrides else "") + ".",
        "Simulated operators on a simulated test-bed: the numbers compare a model of the paper's",
        "experiment with the paper's, not people with people.",
        "",
        "## Table I: catching",
        "",
        f"{next(iter(catching.values()))['trials']} trials per cell, each trial a task of the sweep in"
        " `catching_sweep/` (`results.csv` per trial, `cells.csv` per cell).",
        "",
        "| Display | Delay [s] | Paper catches / misses / hits | Measured catches / misses / hits |",
        "|---|---|---|---|",
    ]
    for (mode, delay), m in catching.items():
        if (mode, delay) not in TABLE_I:
            continue  # beyond the paper: its own section
        paper = TABLE_I.get((mode, delay))
        paper_text = "-" if paper is None else " / ".join(str(v) for v in paper)
        lines.append(
            f"| {_MODE_NAMES[mode]} | {metric_text(delay)} | {paper_text} | "
            f"{m['catches']} / {m['misses']} / {m['hits']} |"
        )
    lines += [
        "",
        "- The full prediction catches in every trial at every delay of Table I: "
        f"**{'yes' if full else 'no'}**.",
        "- Without the pod's prediction, catching degrades with the delay: "
        f"**{'yes' if degrade else 'no'}**.",
        "- Hits are first contacts that did not latch; as in the paper, such a trial was tried again.",
        "",
        *_long_delay_lines(catching, arrival),
        "## Prediction error after convergence (RMSE x / y, cm)",
        "",
        "Measured: the mean over the trials of each trial's RMSE.",
        "",
        "| Delay [s] | Paper (finite difference + Butterworth) | Measured, Butterworth | Measured, UKF |",
        "|---|---|---|---|",
    ]
    for delay, (px, py) in _PAPER_RMSE.items():
        m = catching.get(("full", delay), {})
        lines.append(
            f"| {metric_text(delay)} | {_cm(px)} / {_cm(py)} | "
            f"{_cell_rmse_text(m, 'prediction_rmse_m_butterworth')} | "
            f"{_cell_rmse_text(m, 'prediction_rmse_m_ukf')} |"
        )
    lines += [
        "",
        "## Contact (Figs. 6-7), 0.5 s round trip",
        "",
        "| Case | Local model error x / y (cm) | Paper | Local share | Contacts | Max operator force [N] |",
        "|---|---|---|---|---|---|",
    ]
    for case, run in contact.items():
        m = run.metrics
        share = m.get("model_active_share")
        local = share.get("local") if isinstance(share, dict) else None
        error = m.get("local_model_error_m")
        err_text = "-" if not isinstance(error, dict) else f"{_cm(error.get('x'))} / {_cm(error.get('y'))}"
        paper_error = f"- / {_cm(_PAPER_LOCAL_ERROR_Y)}" if case == "push" else "-"
        lines.append(
            f"| {case} | {err_text} | {paper_error} | {metric_text(local)} | {m.get('contacts')} | "
            f"{metric_text(m.get('max_operator_force_N'))} |"
        )
    rtf = [float(r["real_time_factor"]) for r in catching.values()]
    lines += [
        "",
        f"Real-time factor of the catching cells (mean over their trials): {min(rtf):.1f} to {max(rtf):.1f}.",
        "",
        "## Figures",
        "",
        "- `fig5_prediction.png`: the remote and the predicted pod, 1 s round trip, full prediction (Fig. 5)",
        "- `fig6_push.png`, `fig6_stop_push.png`: the pod pushed from rest, stopped and pushed back (Fig. 6)",
        "- `fig7_side_push.png`, `fig7_robot.png`: the side push; device, virtual and remote robot (Fig. 7)",
        "- `long_delay_catch_rate.png`: full prediction's catch rate from the paper's round trips to 10 s",
        "",
        "Every run's folder also holds its `metrics.json`, `run.mcap` and its other figures.",
        "Every catching trial's metrics are a row of `catching_sweep/results.csv`.",
        "",
    ]
    return "\n".join(lines)


def _catch_rate(cell: dict[str, Any]) -> Interval:
    """A cell's catches over its catches and misses, with the Wilson 95 % interval."""
    catches, misses = int(cell["catches"]), int(cell["misses"])
    return wilson_interval(catches, catches + misses)


def _long_delay_lines(
    catching: dict[tuple[str, float], dict[str, Any]], arrival: tuple[float, float]
) -> list[str]:
    """The summary's section on full prediction at every round trip, the paper's and beyond."""
    early, late = arrival
    lines = [
        "## Beyond the paper: full prediction at long round trips",
        "",
        "| Delay [s] | Catches / misses / hits | Catch rate (Wilson 95 %) |",
        "|---|---|---|",
    ]
    for (mode, delay), m in sorted(catching.items(), key=lambda item: item[0][1]):
        if mode == "full":
            rate = _catch_rate(m)
            lines.append(
                f"| {metric_text(delay)} | {m['catches']} / {m['misses']} / {m['hits']} | "
                f"{rate.value:.2f} ({rate.low:.2f} to {rate.high:.2f}) |"
            )
    lines += [
        "",
        f"The pod meets the gripper {early:.1f} s to {late:.1f} s after its push (its travel over its",
        "speed). The operator's side learns of the push half a round trip after it, and its first",
        "command that knows of it reaches the robot a whole round trip after it: beyond that",
        "window no prediction can help, and a catch is the pod's luck in coming to where the robot",
        "waits. `long_delay_catch_rate.png` shows the rate against the round trip with the window.",
        "",
    ]
    return lines


def plot_long_delays(
    catching: dict[tuple[str, float], dict[str, Any]], arrival: tuple[float, float], path: Path
) -> Path:
    """Full prediction's catch rate against the round trip [s], with Wilson 95 % intervals,
    the paper's (Table I) beside it, and the band of round trips as long as the pod's travel
    from the push to the gripper (``arrival``, earliest and latest [s])."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = sorted((delay, m) for (mode, delay), m in catching.items() if mode == "full")
    fig, ax = plt.subplots(figsize=(8.0, 4.5))
    ax.axvspan(*arrival, color="0.85", label="round trip as long as the pod's travel to the gripper")
    delays = [delay for delay, _ in cells]
    rates = [_catch_rate(m) for _, m in cells]
    ax.errorbar(
        delays,
        [r.value for r in rates],
        yerr=[[r.value - r.low for r in rates], [r.high - r.value for r in rates]],
        marker="o",
        capsize=3,
        label="measured (Wilson 95 % interval)",
    )
    paper = sorted((d, c / (c + m)) for (mode, d), (c, m, _) in TABLE_I.items() if mode == "full")
    ax.plot([d for d, _ in paper], [r for _, r in paper], "s", color="black", label="the paper (Table I)")
    ax.set_xlabel("round-trip delay [s]")
    ax.set_ylabel("catch rate, full prediction [-]")
    ax.set_ylim(-0.05, 1.05)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
    ax.set_title("Catching with full prediction, the paper's round trips and beyond")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def reproduce_space(
    out: Path,
    seed: int = 0,
    on_progress_factory: ProgressFactory | None = None,
    overrides: Sequence[str] = (),
    trials: int = 5,
    workers: int | None = None,
) -> Path:
    """Run the experiments, write their outputs, figures and ``summary.md`` into ``out``;
    returns the summary's path (see the module docstring). ``overrides`` apply to every run;
    ``trials`` per cell of Table I, swept on ``workers`` local processes (default: one per CPU)."""
    out = Path(out)
    factory: ProgressFactory = on_progress_factory or (lambda _description: nullcontext(None))
    cells_run = [*TABLE_I, *(("full", delay) for delay in LONG_DELAYS)]
    spec = SweepSpec(
        "catching",
        {
            "mode": tuple(dict.fromkeys(m for m, _ in cells_run)),
            "delay": tuple(dict.fromkeys(f"{d:g}" for _, d in cells_run)),
        },
        tuple((mode, f"{delay:g}") for mode, delay in cells_run),
        (*overrides, f"trials={trials}"),
        (seed,),
    )
    run_sweep(spec, out / "catching_sweep", workers=workers, progress=on_progress_factory is not None)
    cells = read_table(out / "catching_sweep" / "cells.parquet")
    catching = {(str(c["mode"]), float(c["delay"])): c for c in cells}
    catching_scenario = get_scenario("catching")
    shown = apply_overrides(
        catching_scenario.default_config(), [*overrides, "mode=full", "delay=1", "trials=1"]
    )
    with factory("catching, full, 1 s, trial 1") as update:
        catching_scenario.run(shown, seed=seed, on_progress=update).save(out / "catching_full_1s")
    contact_scenario = get_scenario("contact")
    contact: dict[str, RunResult] = {}
    for case in CASES:
        config = apply_overrides(contact_scenario.default_config(), [*overrides, f"case={case}"])
        with factory(f"contact, {case}") as update:
            run = contact_scenario.run(config, seed=seed, on_progress=update)
        run.save(out / f"contact_{case}")
        contact[case] = run
    shutil.copyfile(out / "catching_full_1s" / "prediction.png", out / "fig5_prediction.png")
    shutil.copyfile(out / "contact_push" / "prediction.png", out / "fig6_push.png")
    shutil.copyfile(out / "contact_stop_push" / "prediction.png", out / "fig6_stop_push.png")
    shutil.copyfile(out / "contact_side_push" / "prediction.png", out / "fig7_side_push.png")
    shutil.copyfile(out / "contact_side_push" / "robot.png", out / "fig7_robot.png")
    arrival = (shown.travel / shown.speed_max, shown.travel / shown.speed_min)
    plot_long_delays(catching, arrival, out / "long_delay_catch_rate.png")
    summary = out / "summary.md"
    summary.write_text(_summary(catching, contact, seed, overrides, arrival))
    return summary
