"""The ``lagless`` command line: list, params, run, sweep, report, demo, bench, reproduce, merge,
serve.

Every error from bad input ends the program with exit status 2 and one line on stderr,
``lagless: error: ...``, and no traceback; a live side whose run ended but whose result
failed keeps its recording and exits with status 3. On a terminal tables are boxed; into a pipe or
a file they are plain TAB-separated lines (:mod:`lagless.tables`), and no line is wrapped.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from rich.console import Console
from rich.table import Table

from lagless.config import apply_overrides, describe
from lagless.errors import ConfigError, LaglessError, ResultError
from lagless.progress import progress_bar
from lagless.results import RunResult, check_writable, jsonable
from lagless.scenarios import get_scenario, scenarios
from lagless.tables import print_table

__all__ = ["main"]

_PAPERS = ("willaert", "xu", "space")
"""The papers ``lagless reproduce`` knows: the keys of :data:`lagless.scenarios.papers.PAPERS`
(named here so that building the parser does not import the plotting code)."""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, without the usage text."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"lagless: error: {message} (see lagless --help)\n")


def _nonnegative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value >= 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def _whole_number(low: int, high: int | None = None) -> Callable[[str], int]:
    """A parser of whole numbers in ``low``..``high`` (no upper bound: None)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < low or (high is not None and value > high):
            span = f">= {low}" if high is None else f"in {low}..{high}"
            raise argparse.ArgumentTypeError(f"must be {span}, got {text!r}")
        return value

    return parse


_positive = _whole_number(1)
_seed = _whole_number(0)
_port = _whole_number(1, 65535)


def _build_parser() -> _Parser:
    parser = _Parser(prog="lagless", description="Model-mediated teleoperation under delay.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    ls = sub.add_parser("list", help="list the scenarios")
    ls.add_argument("--json", action="store_true", help="print them as JSON on stdout")

    p = sub.add_parser("params", help="list a scenario's parameters, defaults and units")
    p.add_argument("scenario")
    p.add_argument("--json", action="store_true", help="print them as JSON on stdout")

    r = sub.add_parser("run", help="run a scenario")
    r.add_argument("scenario")
    r.add_argument("--delay", type=_nonnegative, help="round-trip delay [s]")
    r.add_argument("--duration", type=_nonnegative, help="simulated duration [s]")
    r.add_argument(
        "--mode", help="display mode, for scenarios that have one (catching: none, robot_only, full)"
    )
    r.add_argument("--trials", type=_positive, help="number of trials, for scenarios that run several")
    r.add_argument("--seed", type=_seed, default=0, help="seed of every random draw (default 0)")
    r.add_argument("--out", type=Path, help="write metrics.json, run.json, run.mcap and figures here")
    r.add_argument("--json", action="store_true", help="print the metrics as JSON on stdout")
    r.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="set a parameter")

    sw = sub.add_parser("sweep", help="run a scenario over a grid of parameters and seeds, on Dask")
    sw.add_argument("scenario")
    sw.add_argument(
        "--grid", action="append", default=[], metavar="KEY=V1,V2,...", help="sweep a parameter over values"
    )
    sw.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="set a parameter")
    sw.add_argument("--seeds", default="0", help="seeds: A-B ranges and comma lists, e.g. 0-19 (default 0)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786")
    sw.add_argument("--workers", type=_positive, help="worker processes of the local cluster (default: CPUs)")
    sw.add_argument("--out", type=Path, help="output folder (default runs/sweep/SCENARIO)")

    rep = sub.add_parser("report", help="draw a sweep's figures and print its summary")
    rep.add_argument("folder", type=Path, metavar="DIR", help="a sweep's --out folder")

    d = sub.add_parser(
        "demo", help="every coupling of direct on the same wall at 0.5 s and 1 s delay, side by side"
    )
    d.add_argument("--out", type=Path, default=Path("runs/demo"), help="output folder (default runs/demo)")

    b = sub.add_parser("bench", help="real-time factor and per-component cost")
    b.add_argument("--duration", type=_nonnegative, default=5.0, help="simulated seconds per run (default 5)")
    b.add_argument("--repeat", type=int, default=5, help="runs to take the median of (default 5)")
    b.add_argument("--json", action="store_true", help="print the results as JSON on stdout")
    b.add_argument(
        "--live", action="store_true", help="instead: the live run's loop lateness and transport latency"
    )
    b.add_argument(
        "--live-seconds", type=_nonnegative, default=60.0, help="length of the live run (default 60)"
    )
    b.add_argument(
        "--console", action="store_true", help="instead: the console's input latency and page update rate"
    )
    b.add_argument(
        "--console-seconds", type=_nonnegative, default=10.0, help="length of each console run (default 10)"
    )
    b.add_argument(
        "--sweep", action="store_true", help="instead: sweep throughput on 1 and 2 workers, Dask's overhead"
    )

    mg = sub.add_parser("merge", help="put the two sides' outputs of a live run together")
    mg.add_argument("folders", nargs=2, type=Path, metavar="DIR", help="each side's --out folder")
    mg.add_argument("--out", type=Path, help="output folder (default: merged, beside the first DIR)")
    mg.add_argument("--json", action="store_true", help="print the metrics as JSON on stdout")

    rp = sub.add_parser("reproduce", help="rerun a paper's experiments and check its claims")
    rp.add_argument("paper", choices=_PAPERS, help="the paper: " + ", ".join(_PAPERS))
    rp.add_argument("--out", type=Path, help="output folder (default runs/reproduce/PAPER)")
    rp.add_argument("--seed", type=_seed, default=0, help="seed of every random draw (default 0)")
    rp.add_argument(
        "--trials", type=_positive, help="space: trials per cell of Table I, run as a sweep (default 5)"
    )

    c = sub.add_parser("console", help="drive a scenario yourself, from the browser")
    c.add_argument("scenario")
    c.add_argument("--delay", type=_nonnegative, help="round-trip delay [s]")
    c.add_argument("--duration", type=_nonnegative, default=600.0, help="how long it runs [s] (default 600)")
    c.add_argument("--port", type=_port, default=8080, help="the page's port on 127.0.0.1 (default 8080)")
    c.add_argument(
        "--device", choices=("browser",), default="browser", help="the input device (default: browser)"
    )
    c.add_argument(
        "--mode", help="display mode, for scenarios that have one (catching: none, robot_only, full)"
    )
    c.add_argument("--seed", type=_seed, default=0, help="seed of every random draw (default 0)")
    c.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="set a parameter")
    c.add_argument(
        "--out", type=Path, help="save each run in DIR/run-K (default runs/console/SCENARIO-DATE-TIME)"
    )

    rl = sub.add_parser("replay", help="re-run a saved console run with its recorded input")
    rl.add_argument("folder", type=Path, metavar="DIR", help="a console run's folder (with console.json)")
    rl.add_argument("--out", type=Path, help="also save the replayed run here")
    rl.add_argument("--json", action="store_true", help="print the comparison as JSON on stdout")

    from lagless.live.cli import add_serve_parser

    add_serve_parser(sub, seconds=_nonnegative, seed=_seed, port=_port)
    return parser


def _cmd_console(console: Console, args: argparse.Namespace) -> None:
    from lagless.console.app import run_console
    from lagless.live.stop import stop_on_signals

    _configure(args)  # a bad setting is refused here, in one line, before the page is served
    stamp = time.strftime("%Y%m%d-%H%M%S")
    out = args.out if args.out is not None else Path("runs/console") / f"{args.scenario}-{stamp}"

    def ready(page: Any) -> None:
        console.print(
            f"lagless console: open http://127.0.0.1:{page.port} and drag the handle; runs go to {out} "
            "(Ctrl-C ends)",
            highlight=False,
        )

    with stop_on_signals() as stop:
        runs = run_console(
            args.scenario,
            _overrides(args),
            port=args.port,
            seed=args.seed,
            stop=stop,
            on_ready=ready,
            out=out,
            runs=None,
        )
    for run in runs:
        console.print(
            f"{run.folder}: {run.ticks} ticks ({run.ended}), page updated {run.page_rate_hz:.0f} times a "
            f"second, missed {100 * run.missed_share:.2f} % of ticks",
            highlight=False,
        )


def _cmd_replay(console: Console, args: argparse.Namespace) -> int:
    from lagless.console.replay import replay

    done = replay(args.folder)
    if args.out is not None:
        done.result.save(args.out)
    if args.json:
        print(json.dumps({"same": done.same, "compared": done.compared, "differ": done.differ}, indent=2))
    elif done.same:
        console.print(
            f"replayed {args.folder}: all {done.compared} metrics the same, bit for bit", highlight=False
        )
    else:
        console.print(f"replayed {args.folder}: {len(done.differ)} metrics differ:", highlight=False)
        for name, (saved, now) in done.differ.items():
            console.print(f"  {name}: saved {saved!r}, replayed {now!r}", highlight=False)
    return 0 if done.same else 1


def _console(*, stderr: bool = False) -> Console:
    """A console on stdout or stderr; off a terminal it wraps no line (a script reads whole lines)."""
    console = Console(stderr=stderr)
    console.soft_wrap = not console.is_terminal
    return console


def _configure(args: argparse.Namespace) -> tuple[Any, Any]:
    scenario = get_scenario(args.scenario)
    return scenario, apply_overrides(scenario.default_config(), _overrides(args))


def _overrides(args: argparse.Namespace) -> list[str]:
    """The command's settings as ``--set`` takes them: its ``--set``s, then its own options."""
    overrides = list(args.set)
    if args.delay is not None:
        overrides.append(f"delay={args.delay}")
    if args.duration is not None:
        overrides.append(f"duration={args.duration}")
    for name in ("mode", "trials"):
        if getattr(args, name, None) is not None:
            overrides.append(f"{name}={getattr(args, name)}")
    return overrides


def _metrics_table(result: RunResult) -> Table:
    table = Table(title=f"{result.scenario} (seed {result.seed})")
    table.add_column("metric")
    table.add_column("value", justify="right")
    for name, value in result.metrics.items():
        table.add_row(name, f"{value:.6g}" if isinstance(value, float) else str(value))
    return table


def _cmd_list(console: Console, as_json: bool) -> None:
    found = scenarios()
    if as_json:
        rows = [{"name": name, "description": s.description} for name, s in found.items()]
        print(json.dumps(rows, indent=2))
        return
    table = Table(title="scenarios")
    table.add_column("name")
    table.add_column("description")
    for name, scenario in found.items():
        table.add_row(name, scenario.description)
    print_table(console, table, bare=True)


def _cmd_params(console: Console, name: str, as_json: bool) -> None:
    scenario = get_scenario(name)
    infos = describe(scenario.default_config())
    if as_json:
        rows = [
            dict(name=i.name, default=jsonable(i.default), unit=i.unit, valid=i.valid, meaning=i.help)
            for i in infos
        ]
        print(json.dumps(rows, indent=2))
        return
    table = Table(title=f"parameters of {name} (set with --set NAME=VALUE)")
    for column in ("name", "default", "unit", "valid", "meaning"):
        table.add_column(column)
    for info in infos:
        table.add_row(
            info.name,
            f"{info.default:g}" if isinstance(info.default, float) else str(info.default),
            info.unit,
            info.valid,
            info.help,
        )
    print_table(console, table)


def _cmd_run(console: Console, args: argparse.Namespace) -> None:
    scenario, config = _configure(args)
    if args.out is not None:
        check_writable(args.out)
    with progress_bar(f"{scenario.name}") as update:
        result = scenario.run(config, seed=args.seed, on_progress=update)
    if args.out is not None:
        paths = result.save(args.out)
        # With --json, stdout carries only the JSON.
        notes = _console(stderr=True) if args.json else console
        notes.print(f"wrote {', '.join(str(p) for p in paths.values())}", highlight=False)
    if args.json:
        print(json.dumps(jsonable(result.metrics), indent=2))
    else:
        print_table(console, _metrics_table(result))


def _cmd_sweep(console: Console, args: argparse.Namespace) -> None:
    from lagless.sweep import SweepSpec, parse_grid, parse_seeds, run_sweep

    if args.workers is not None and args.scheduler is not None:
        raise ConfigError("--workers sizes the local cluster; a --scheduler's cluster has its own workers")
    spec = SweepSpec.of_grid(args.scenario, parse_grid(args.grid), args.set, parse_seeds(args.seeds))
    out = Path("runs/sweep") / args.scenario if args.out is None else args.out
    done = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers)
    console.print(
        f"{done.tasks} tasks: {done.ran} run now, {done.tasks - done.ran} done before, {done.errors} with an "
        f"error; wrote {', '.join(str(p) for p in done.tables)}",
        highlight=False,
    )


def _cmd_report(console: Console, folder: Path) -> None:
    from lagless.sweep.report import make_report
    from lagless.sweep.summary import print_summary

    report = make_report(folder)
    print_summary(console, report)
    console.print(f"figures: {', '.join(str(p) for p in report.figures)}", highlight=False)


def _cmd_demo(console: Console, out: Path) -> None:
    from lagless.scenarios.demo import run_demo

    check_writable(out)
    run_demo(console, out)


def _cmd_bench_live(console: Console, seconds: float, as_json: bool) -> None:
    from lagless.bench.auth import auth_rows, print_auth
    from lagless.bench.live import live_rows, print_live

    if seconds < 1:
        raise ConfigError(f"--live-seconds must be >= 1, got {seconds:g}")
    rows = live_rows(seconds)
    rows["packet_seal"] = auth_rows(20000)  # what each live packet's seal and open cost
    if as_json:
        print(json.dumps(rows, indent=2))
    else:
        print_live(console, rows)
        print_auth(console, rows["packet_seal"])


def _cmd_bench_console(console: Console, seconds: float, as_json: bool) -> None:
    from dataclasses import asdict

    from lagless.bench.console import console_bench, print_console_bench

    if seconds < 3.0:
        raise ConfigError(f"--console-seconds must be >= 3 (each run's drag needs time), got {seconds:g}")
    rows = console_bench(seconds)
    if as_json:
        print(json.dumps([jsonable(asdict(row)) for row in rows], indent=2))
    else:
        print_console_bench(console, rows)


def _cmd_merge(console: Console, folders: list[Path], out: Path | None, as_json: bool) -> None:
    from lagless.live.merge import merge_sides

    out = folders[0].parent / "merged" if out is None else out
    check_writable(out)
    result = merge_sides(folders[0], folders[1])
    paths = result.save(out)
    notes = _console(stderr=True) if as_json else console
    notes.print(f"wrote {', '.join(str(p) for p in paths.values())}", highlight=False)
    if as_json:
        print(json.dumps(jsonable(result.metrics), indent=2))
    else:
        print_table(console, _metrics_table(result))


def _cmd_reproduce(console: Console, paper: str, out: Path | None, seed: int, trials: int | None) -> None:
    from lagless.scenarios.papers import PAPERS

    if paper not in PAPERS:
        raise ConfigError(f"unknown paper {paper!r}; papers: {', '.join(PAPERS)}")
    if trials is not None and paper != "space":
        raise ConfigError(f"--trials is for reproduce space; {paper} has no trials to count")
    out = Path("runs/reproduce") / paper if out is None else out
    check_writable(out)
    reproduction = PAPERS[paper]
    extra = {} if trials is None else {"trials": trials}
    summary = reproduction.run(out, seed=seed, on_progress_factory=progress_bar, **extra)
    console.print(f"summary: {summary}", highlight=False)
    console.print(f"figures: {', '.join(str(out / name) for name in reproduction.figures)}", highlight=False)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args = _build_parser().parse_args(argv)
    console = _console()
    try:
        if args.command == "list":
            _cmd_list(console, args.json)
        elif args.command == "params":
            _cmd_params(console, args.scenario, args.json)
        elif args.command == "run":
            _cmd_run(console, args)
        elif args.command == "sweep":
            _cmd_sweep(console, args)
        elif args.command == "report":
            _cmd_report(console, args.folder)
        elif args.command == "demo":
            _cmd_demo(console, args.out)
        elif args.command == "bench":
            if args.live:
                _cmd_bench_live(console, args.live_seconds, args.json)
            elif args.console:
                _cmd_bench_console(console, args.console_seconds, args.json)
            elif args.sweep:
                from lagless.bench.sweep import print_sweep_bench, sweep_bench

                rows = sweep_bench()
                if args.json:
                    print(json.dumps(rows, indent=2))
                else:
                    print_sweep_bench(console, rows)
            else:
                from lagless.bench.suite import run_bench

                if args.repeat < 1:
                    raise ConfigError(f"--repeat must be >= 1, got {args.repeat}")
                run_bench(console, duration=args.duration, repeat=args.repeat, as_json=args.json)
        elif args.command == "reproduce":
            _cmd_reproduce(console, args.paper, args.out, args.seed, args.trials)
        elif args.command == "merge":
            _cmd_merge(console, args.folders, args.out, args.json)
        elif args.command == "console":
            _cmd_console(console, args)
        elif args.command == "replay":
            return _cmd_replay(console, args)
        elif args.command == "serve":
            from lagless.live.cli import serve_command as _cmd_serve

            _cmd_serve(args)
    except ResultError as exc:  # the run ran: its recording is kept, its result is not there
        print(f"lagless: error: {exc}", file=sys.stderr)
        return 3
    except LaglessError as exc:
        print(f"lagless: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lagless: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
