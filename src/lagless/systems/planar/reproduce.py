"""``lagless reproduce willaert``: the vision-augmented paper's experiments, figures and claims.

It runs ``willaert_estimator`` (the paper's Fig. 3) and ``willaert_bilateral`` (Fig. 4),
keeps each run's usual outputs in a folder of its own, puts the two figures at the top of
the output folder, and writes ``summary.md``: the paper's qualitative claims next to what
the runs measured, each marked pass or fail from the metrics (:mod:`.claims`).
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping, Sequence
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from lagless.config import apply_overrides
from lagless.report.claims import Claim, metric_text
from lagless.report.reproduce import ProgressFactory
from lagless.results import RunResult
from lagless.scenarios import get_scenario
from lagless.systems.planar.claims import FELT_LEAD_KEY, FELT_VISION_KEY, felt_before_contact, willaert_claims

__all__ = ["WILLAERT_FIGURES", "reproduce_willaert"]


WILLAERT_FIGURES = ("fig3_estimator_normals.png", "fig4_bilateral.png")
"""The figures :func:`reproduce_willaert` writes at the top of its output folder."""


_KEY_METRICS = (
    "angle_rms_error_deg_force",
    "angle_rms_error_deg_vision",
    "angle_rms_error_deg_trajectory",
    "reliable_share_vision",
    "reliable_share_trajectory",
    "n_source_sequence",
    "stable",
    "normal_rms_error_deg",
    "source_share",
    "max_model_penetration_m",
    "energy_generated_J",
    "contact_time_s",
    "real_time_factor",
)


def _stack_pngs(sources: Sequence[Path], path: Path) -> Path:
    """The PNGs ``sources`` stacked top to bottom, pixel for pixel, into ``path`` (narrower
    ones padded with white on the right)."""
    from matplotlib import image

    pictures = []
    for source in sources:
        picture = np.asarray(image.imread(source), dtype=np.float32)
        if picture.shape[2] == 3:
            picture = np.concatenate([picture, np.ones((*picture.shape[:2], 1), np.float32)], axis=2)
        pictures.append(picture)
    width = max(p.shape[1] for p in pictures)
    padded = [np.pad(p, ((0, 0), (0, width - p.shape[1]), (0, 0)), constant_values=1.0) for p in pictures]
    image.imsave(path, np.concatenate(padded, axis=0), format="png")
    return path


def _mark(holds: bool | None) -> str:
    return "not measured" if holds is None else ("pass" if holds else "**FAIL**")


def _summary(
    claims: Sequence[Claim],
    runs: Mapping[str, RunResult],
    extra: Mapping[str, float],
    seed: int,
    overrides: Sequence[str],
    figures: Sequence[str],
) -> str:
    held = sum(c.holds is True for c in claims)
    measured = sum(c.holds is not None for c in claims)
    settings = "their defaults" + (f", with {', '.join(f'`{o}`' for o in overrides)}" if overrides else "")
    lines = [
        "# Reproduction: vision-augmented multi-DOF model-mediated teleoperation (Willaert et al., Sec. VI)",
        "",
        f"Seed {seed}. Scenarios `willaert_estimator` (Fig. 3) and `willaert_bilateral` (Fig. 4), "
        f"run at {settings}.",
        "",
        f"**{held} of {measured} measured claims hold** ({len(claims) - measured} not measured). "
        "Each mark is computed from the runs, not written by hand.",
        "",
        "## Claims",
        "",
        "| # | Figure | The paper's claim (paraphrased) | Measured | Result |",
        "|---|---|---|---|---|",
    ]
    for k, c in enumerate(claims, 1):
        lines.append(f"| {k} | {c.figure} | {c.claim} | {c.measured} | {_mark(c.holds)} |")
    names = list(runs)
    lines += [
        "",
        "## Key numbers",
        "",
        "| Quantity | " + " | ".join(f"`{n}`" for n in names) + " |",
        "|---|" + "---|" * len(names),
        "| round-trip delay [s] | "
        + " | ".join(metric_text(runs[n].config.get("delay")) for n in names)
        + " |",
        "| duration [s] | " + " | ".join(metric_text(runs[n].config.get("duration")) for n in names) + " |",
    ]
    for key in _KEY_METRICS:
        lines.append(
            f"| `{key}` | " + " | ".join(metric_text(runs[n].metrics.get(key)) for n in names) + " |"
        )
    lines += [
        "",
        f"The sixth claim is measured from the bilateral run's recorded series, not from its "
        f"metrics: the operator felt the model ({FELT_LEAD_KEY} = {metric_text(extra[FELT_LEAD_KEY])} s) "
        f"while the camera placed the plane ({FELT_VISION_KEY} = {metric_text(extra[FELT_VISION_KEY])}). "
        "The real-time factor measures this machine and varies between runs.",
        "",
        "## Figures",
        "",
    ]
    lines += [f"- {line}" for line in figures]
    lines += [
        "",
        "Each run's folder also holds its `metrics.json` and `run.mcap` (all recorded series).",
        "",
    ]
    return "\n".join(lines)


def reproduce_willaert(
    out: Path,
    seed: int = 0,
    on_progress_factory: ProgressFactory | None = None,
    overrides: Sequence[str] = (),
) -> Path:
    """Run the paper's two experiments, write their outputs and figures into ``out`` and
    the claim check into ``out/summary.md``; returns the summary's path.

    seed: the seed of both runs
    on_progress_factory: shows each run's progress (for example
        :func:`lagless.progress.progress_bar`); None shows nothing
    overrides: ``NAME=VALUE`` settings applied to both scenarios' configs (for example
        ``["duration=2"]``); a bad one raises :class:`~lagless.errors.ConfigError` before
        anything runs
    """
    out = Path(out)
    factory: ProgressFactory = on_progress_factory or (lambda _description: nullcontext(None))
    names = ("willaert_estimator", "willaert_bilateral")
    scenarios = [get_scenario(name) for name in names]
    configs = [apply_overrides(s.default_config(), overrides) for s in scenarios]
    runs: dict[str, RunResult] = {}
    saved: dict[str, dict[str, Path]] = {}
    for scenario, config in zip(scenarios, configs, strict=True):
        with factory(scenario.name) as update:
            result = scenario.run(config, seed=seed, on_progress=update)
        runs[scenario.name] = result
        saved[scenario.name] = result.save(out / scenario.name)

    fig3, fig4 = (out / name for name in WILLAERT_FIGURES)
    shutil.copyfile(saved["willaert_estimator"]["normal"], fig3)
    bilateral = saved["willaert_bilateral"]
    _stack_pngs((bilateral["trajectory"], bilateral["sources"]), fig4)

    b = runs["willaert_bilateral"]
    lead, share = felt_before_contact(b.time, b.series, float(b.config.get("delay", 0.0)) / 2.0)
    extra = {FELT_LEAD_KEY: lead, FELT_VISION_KEY: share}
    claims = willaert_claims(runs["willaert_estimator"].metrics, {**b.metrics, **extra})
    figures = [
        f"`{fig3.name}` (Fig. 3): the estimator's `normal` figure, the normal angle of each source "
        "(where reliable) against the truth",
        f"`{fig4.name}` (Fig. 4): the bilateral run's `trajectory` figure above its `sources` "
        "timeline of where n and p came from",
    ]
    for name, paths in saved.items():
        pngs = [f"`{name}/{p.name}`" for kind, p in paths.items() if kind not in ("metrics", "mcap")]
        figures.append(f"every figure of `{name}`: {', '.join(pngs)}")
    summary = out / "summary.md"
    summary.write_text(_summary(claims, runs, extra, seed, overrides, figures))
    return summary
