"""``lagless reproduce xu``: the point-cloud MMT paper's experiment (Sec. V), its figures,
and every number it reports next to what the run measured.

It runs ``xu_exploration`` (with its wave-variable comparator, Table IV), keeps the run's
usual outputs in ``out/xu_exploration``, copies the figures that correspond to the paper's
Figs. 12-14 to the top of ``out``, times the default depth codec on 160 x 120 8-bit depth
maps (Table III; real frames where the recordings are present, else the scenario's own
kind of map), and writes ``summary.md``.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Sequence
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from lagless.codecs import default_codec, encode
from lagless.config import apply_overrides
from lagless.datasets import MissingData
from lagless.report.claims import metric_text
from lagless.report.reproduce import ProgressFactory
from lagless.results import RunResult
from lagless.scenarios import get_scenario

__all__ = ["XU_FIGURES", "reproduce_xu"]

XU_FIGURES = (
    "fig12_positions.png",
    "fig12_forces.png",
    "fig13_properties.png",
    "fig14_packet_rate.png",
)
"""The figures :func:`reproduce_xu` writes at the top of its output folder."""
_SOURCES = ("positions", "forces", "properties", "packet_rate")

# The paper's numbers (Sec. V-B, Tables II-IV).
_TABLE_II = {
    ("stiffness_estimates", "book"): (1410.0, 140.0),
    ("stiffness_estimates", "plank"): (870.0, 180.0),
    ("friction_estimates", "book"): (0.108, 0.014),
    ("friction_estimates", "plank"): (0.214, 0.018),
}
_TABLE_III_BYTES = (3360.0, 3850.0, 2740.0)  # mean, max, min frame size [B]
_TABLE_III_MS = (1.7, 3.0, 1.0)  # mean, max, min compression time [ms]
_PAPER_MAX_BITRATE = 770e3  # [bit/s] at 25 Hz
_PAPER_CONTACT_RATE = 103.0  # [1/s]
_PAPER_WAVE_RATE = 245.0  # [1/s], LCWV with a Weber deadband (Table IV)


def _codec_times(frames: list[np.ndarray]) -> tuple[float, float, float, str]:
    """Mean, max and min time [ms] to encode each frame with the default codec, and what
    the frames were."""
    codec = default_codec()
    encode(frames[0], codec)  # warm-up
    times = []
    for frame in frames:
        start = time.perf_counter()
        encode(frame, codec)
        times.append((time.perf_counter() - start) * 1e3)
    return float(np.mean(times)), float(np.max(times)), float(np.min(times)), codec


def _paper_maps() -> tuple[list[np.ndarray], str]:
    try:
        from lagless.codecs.frames import paper_frames

        frames = list(paper_frames())
        if frames:
            return frames, "real depth frames, reduced to 160 x 120 8-bit maps"
    except MissingData:
        pass
    rng = np.random.default_rng(0)  # a sloped plane with noise, as a stand-in
    u, v = np.meshgrid(np.arange(160), np.arange(120))
    frames = [
        np.clip(80 + 0.3 * u + 0.2 * v + rng.normal(0, 1.5, u.shape), 1, 255).astype(np.uint8)
        for _ in range(10)
    ]
    return frames, "synthetic sloped-plane 160 x 120 8-bit maps (the recordings are absent)"


def _num(value: object) -> str:
    """A number as a table shows it: four significant digits, no exponent below 10^5."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return metric_text(value)  # type: ignore[arg-type]
    return f"{value:.4g}" if abs(value) < 1e5 else f"{value:.3e}"


def _p(value: object) -> str:
    """A p-value as a table shows it (one below the smallest double as such)."""
    if not isinstance(value, float):
        return "n/a"
    return "< 1e-300" if value < 1e-300 else f"{value:.2g}"


def _row(name: str, paper: str, measured: str) -> str:
    return f"| {name} | {paper} | {measured} |"


def _summary(run: RunResult, codec_ms: tuple[float, float, float, str], maps: str, seed: int) -> str:
    m = run.metrics
    lines = [
        "# Reproduction: point-cloud model-mediated teleoperation (Xu et al., Sec. V)",
        "",
        f"Seed {seed}. Scenario `xu_exploration` at its defaults: T_f = T_b = "
        f"{metric_text(float(run.config['delay']) / 2)} s, the Fig. 11 path over the book and the plank.",
        "",
        "## The paper's numbers against the run's",
        "",
        "| Quantity | Paper | Measured |",
        "|---|---|---|",
    ]
    for (metric, obj), (mean, std) in _TABLE_II.items():
        values = m.get(metric)
        got = values if isinstance(values, dict) else {}
        label = f"{'k' if metric.startswith('stiffness') else 'µ'} of the {obj} (Table II), mean ± std"
        mean_text, std_text = _num(got.get(f"{obj}_mean")), _num(got.get(f"{obj}_std"))
        measured = f"{mean_text} ± {std_text} (true {_num(got.get(f'{obj}_true'))})"
        lines.append(_row(label, f"{mean:g} ± {std:g}", measured))
    for metric, symbol in (("stiffness_difference_tests", "k"), ("friction_difference_tests", "µ")):
        tests = m.get(metric)
        got = tests if isinstance(tests, dict) else {}
        lines.append(
            _row(
                f"{symbol} differs between book and plank (Sec. V-B): t-test p, rank-sum p",
                "< 0.01, < 0.01",
                f"{_p(got.get('t_test_p'))}, {_p(got.get('rank_sum_p'))} over every tick; "
                f"{_p(got.get('t_test_p_thinned'))}, {_p(got.get('rank_sum_p_thinned'))} "
                "over samples 0.1 s apart",
            )
        )
    mean_b, max_b, min_b = _TABLE_III_BYTES
    lines.append(
        _row(
            "geometry frame size, mean / max / min (Table III)",
            f"{mean_b / 1e3:g} / {max_b / 1e3:g} / {min_b / 1e3:g} kB",
            f"{_num(float(m.get('depth_bytes_per_frame', 0.0)) / 1e3)} / "  # type: ignore[arg-type]
            f"{_num(float(m.get('depth_bytes_per_frame_max', 0.0)) / 1e3)} / "  # type: ignore[arg-type]
            f"{_num(float(m.get('depth_bytes_per_frame_min', 0.0)) / 1e3)} kB (16-bit maps, 0.1 mm steps)",  # type: ignore[arg-type]
        )
    )
    mean_t, max_t, min_t = _TABLE_III_MS
    lines.append(
        _row(
            "compression time, mean / max / min (Table III)",
            f"{mean_t:g} / {max_t:g} / {min_t:g} ms (GPU)",
            f"{codec_ms[0]:.2f} / {codec_ms[1]:.2f} / {codec_ms[2]:.2f} ms ({codec_ms[3]}, {maps}, CPU)",
        )
    )
    peak = float(m.get("depth_bytes_per_frame_max", 0.0)) * 8 * 25  # type: ignore[arg-type]
    lines.append(
        _row(
            "geometry bit rate at 25 Hz, worst case",
            f"{_PAPER_MAX_BITRATE / 1e3:g} kbit/s",
            f"{peak / 1e3:.0f} kbit/s",
        )
    )
    rate = float(m.get("packet_rate_contact_hz", 0.0))  # type: ignore[arg-type]
    lines.append(
        _row("backward packet rate in contact (Fig. 14)", f"{_PAPER_CONTACT_RATE:g} /s", f"{rate:.1f} /s")
    )
    lines.append(_row("reduction against 1 kHz", "about 90 %", f"{100 * (1 - rate / 1000):.1f} %"))
    lines.append(
        _row(
            "LCWV with a Weber deadband (Table IV)",
            f"{_PAPER_WAVE_RATE:g} /s (30 ms round trip)",
            f"{_num(m.get('packet_rate_contact_wave_hz'))} /s (same path and link)",
        )
    )
    lines.append(
        _row(
            "transparency: subjects who could not tell master from slave force",
            "9 of 10",
            f"not measured (no subjects); contact samples with the forces within a 10 % JND: "
            f"{_num(m.get('force_error_within_jnd_fraction'))} (with a stable model, "
            f"{_num(m.get('stable_model_share'))} of them: "
            f"{_num(m.get('force_error_within_jnd_fraction_stable_model'))})",
        )
    )
    lines += [
        "",
        "The compression time measures this machine's CPU; the paper's was on a GPU.",
        "",
        "## Figures",
        "",
        *(f"- `{name}`" for name in XU_FIGURES),
        "",
        "The run's folder `xu_exploration/` also holds its `metrics.json` and `run.mcap`.",
        "",
    ]
    return "\n".join(lines)


def reproduce_xu(
    out: Path,
    seed: int = 0,
    on_progress_factory: ProgressFactory | None = None,
    overrides: Sequence[str] = (),
) -> Path:
    """Run the experiment, write its outputs, figures and ``summary.md`` into ``out``;
    returns the summary's path (see the module docstring)."""
    out = Path(out)
    scenario = get_scenario("xu_exploration")
    config = apply_overrides(scenario.default_config(), overrides)
    factory: ProgressFactory = on_progress_factory or (lambda _description: nullcontext(None))
    with factory(scenario.name) as update:
        run = scenario.run(config, seed=seed, on_progress=update)
    saved = run.save(out / scenario.name)
    for source, target in zip(_SOURCES, XU_FIGURES, strict=True):
        shutil.copyfile(saved[source], out / target)
    maps, what = _paper_maps()
    summary = out / "summary.md"
    summary.write_text(_summary(run, _codec_times(maps), what, seed))
    return summary
