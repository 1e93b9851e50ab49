"""Live runs of ``direct`` as two real processes (``lagless serve``) over Zenoh on loopback:
agreement with the simulated run, mismatches ending both sides, clean stops, and the
refusals of bad options. Every process is bounded in time; the tests skip without zenoh."""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from lagless.cli import main
from lagless.config import apply_overrides
from lagless.link import ChannelConfig, ChannelStats, SimulatedLink
from lagless.live.loop_link import HOLD_LIMIT, LoopPipe
from lagless.live.merge import merge_sides
from lagless.live.start import StartAgreement
from lagless.messages import Heartbeat, StartSync, encode
from lagless.systems.direct.scenario import DirectScenario
from served import Served, key_file, serve_pair

# These runs are paced by the wall clock on a machine shared with other work: a stall of the
# machine (not of the code) can shift a packet by a few ticks. A failure is run again, at
# most twice; a real fault fails every time.
pytestmark = pytest.mark.flaky(reruns=2, reruns_delay=1)

DURATION = 3.0  # [s] of each compared live run
START_TIMEOUT = 60.0  # [s] for both processes to start, run and write their outputs
ROBOT_WAIT = 4.0  # [s] the robot side waits for a valid operator in the mismatch tests
# The safety layer's speed, acceleration and force limits tame the oscillation that a 0.1 s
# delay causes (it is what they are for); opened up, the live run must behave as the plain
# simulated run does.
# The simulated operator notices a contact when it feels 0.5 N. On a busy machine a command
# that comes a few ticks late makes the robot jerk, and its force sensor can read that much
# in free space; the operator then "presses" on nothing and the run goes another way. The
# wall's contact forces are 2-3 N, so 1 N still finds the wall, and not the jerks.
ROBUST_OPERATOR = "operator.contact_threshold=1.0"
OPEN_LIMITS = (
    "safety.limits.max_velocity=10",
    "safety.limits.max_acceleration=1000",
    "safety.limits.max_force=100",
)


def serve_to_end(tmp: Path, common: list[str], scenario: str = "direct") -> tuple[Served, Served]:
    """Both sides of ``scenario`` run to their end, writing to ``tmp/r`` and ``tmp/l``; each
    must exit 0."""
    remote, local = serve_pair(tmp, common, ["--out", str(tmp / "r")], ["--out", str(tmp / "l")], scenario)
    try:
        assert remote.wait(START_TIMEOUT) == 0, remote.stderr
        assert local.wait(START_TIMEOUT) == 0, local.stderr
    finally:
        remote.kill()
        local.kill()
    return remote, local


@pytest.fixture
def zenoh_needed() -> None:
    pytest.importorskip("zenoh")


def metrics(folder: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((folder / "metrics.json").read_text())["metrics"]
    return data


def within(live: float, sim: float, rel: float) -> bool:
    return abs(live - sim) <= rel * abs(sim)


# -- agreement with the simulated run ------------------------------------------------------------


@pytest.mark.usefixtures("zenoh_needed")
@pytest.mark.parametrize("delay", [0.0, 0.1])
def test_live_run_agrees_with_the_simulated_run(tmp_path: Path, delay: float) -> None:
    """A 3 s live run and ``lagless run direct`` with the same settings and seed (the
    operator's contact threshold at 1 N on both, see ROBUST_OPERATOR).

    Tolerances, and why: the live forward path is one tick (1 ms) longer than the simulated
    one (a command sent in tick k is read in tick k + 1, by the other process), and a packet
    that the network or a late tick holds back lands a tick later; so the two runs differ by
    a millisecond here and there. At 0 s delay the loop is stable and such differences stay
    small: the largest operator and contact forces within 10 %, the time in contact within
    0.05 s. At 0.1 s it oscillates, which amplifies them: only the stable flag and the
    largest operator force (at the device's 12 N limit in both) are compared, within 10 %.
    The two sides' outputs merged (``lagless merge``): at 0 s the position and force
    tracking errors within 10 % (measured: 1 % apart).
    Packet rates within 5 % (the local side also sends 20 heartbeats a second: 2 %; the
    remote side's 20 a second are taken off its rate). The
    measured one-way delay: the emulated half of the delay, within -1.5 ms (a robot state
    is stamped 1 ms ahead) and +15 ms (late ticks on a loaded machine).
    """
    key = key_file(tmp_path / "psk.key", 7)
    settings = [f"duration={DURATION}", f"delay={delay}", ROBUST_OPERATOR]
    common = ["--duration", str(DURATION), "--delay", str(delay), "--key-file", str(key), "--seed", "0"]
    common += ["--set", ROBUST_OPERATOR]
    if delay > 0:
        for setting in OPEN_LIMITS:
            common += ["--set", setting]
    remote, local = serve_to_end(tmp_path, common)
    r, lo = metrics(tmp_path / "r"), metrics(tmp_path / "l")
    scenario = DirectScenario()
    config = apply_overrides(scenario.default_config(), settings)
    sim: dict[str, Any] = dict(scenario.run(config, seed=0).metrics)
    for side, m in (("remote", r), ("local", lo)):
        late = [1e3 * m[k] for k in ("lateness_p50_s", "lateness_p99_s", "lateness_max_s")]
        print(
            f"{side} (delay {delay} s): lateness p50 {late[0]:.3f} ms, p99 {late[1]:.3f} ms, "
            f"max {late[2]:.3f} ms, missed {m['missed_deadlines']} ({100 * m['missed_share']:.2f} %)"
        )
    print(
        {
            k: (sim[k], lo.get(k, r.get(k)))
            for k in ("max_operator_force_N", "max_contact_force_N", "contact_time_s")
        }
    )
    # A run whose loops did not keep time (the machine stalled: more than 5 % of the ticks a
    # whole tick late) says nothing about agreement: it is neither a pass nor a failure.
    overloaded = [side for side, m in (("remote", r), ("local", lo)) if m["missed_share"] > 0.05]
    if overloaded:
        pytest.skip(
            f"the machine was too busy for a paced run ({', '.join(overloaded)} missed > 5 % of ticks)"
        )
    assert lo["stable"] == sim["stable"]
    assert within(lo["max_operator_force_N"], sim["max_operator_force_N"], 0.10)
    if delay == 0:
        assert within(r["max_contact_force_N"], sim["max_contact_force_N"], 0.10)
        assert abs(r["contact_time_s"] - sim["contact_time_s"]) <= 0.05
    assert within(lo["packet_rate_forward_hz"], sim["packet_rate_forward_hz"], 0.05)
    heartbeats = r["heartbeats_sent_backward"] / DURATION  # the remote side's, 20 a second
    assert within(r["packet_rate_backward_hz"] - heartbeats, sim["packet_rate_backward_hz"], 0.05)
    # On a loaded machine Zenoh drops a few packets (its drop policy under congestion) and
    # late ticks add to the measured delay: the bounds leave room for that (seen: 0-8 drops,
    # +0-1 ms on a quiet machine; up to ~100 drops and +10 ms under load).
    assert lo["heartbeats_sent"] == 20 * DURATION and r["heartbeats_received"] >= 20 * DURATION - 5
    for m in (r, lo):
        assert m["ticks_run"] == round(DURATION * 1000)
        assert m["authenticated"] is True and m["auth_accepted"] > 2700
        assert m["auth_forged"] == m["auth_replayed"] == m["auth_stale"] == m["auth_truncated"] == 0
        # A robot state is stamped with the time after its physics step, 1 ms ahead.
        assert delay / 2 - 0.0015 <= m["one_way_delay_mean_s"] <= delay / 2 + 0.015
    assert r["watchdog_timeouts"] == 0
    # The two halves merged: the metrics that need both sides, as the simulated run has them.
    merged = merge_sides(tmp_path / "r", tmp_path / "l").metrics
    print({k: (sim[k], merged[k]) for k in ("position_error_rms_m", "force_error_rms_N")})
    assert merged["merged_samples"] == round(DURATION * 1000)
    if delay == 0:
        assert within(merged["position_error_rms_m"], sim["position_error_rms_m"], 0.10)
        assert within(merged["force_error_rms_N"], sim["force_error_rms_N"], 0.10)
    # Each side wrote what a simulated run writes, for its half.
    assert {p.name for p in (tmp_path / "l").iterdir()} >= {"metrics.json", "run.mcap", "energy.png"}
    assert {p.name for p in (tmp_path / "r").iterdir()} >= {"metrics.json", "run.mcap", "position.png"}
    for served in (remote, local):
        assert "Traceback" not in served.stderr
        assert f"{served.side} t=2.0 s | link up" in served.stderr  # the status line
        assert key.read_text().strip() not in served.stderr + served.stdout  # the key is never shown


XU_DURATION = 8.0  # [s]: free space, the touch-down at A and about 3 s on the book


@pytest.mark.usefixtures("zenoh_needed")
def test_point_cloud_mmt_runs_live_and_estimates_like_the_simulated_run(tmp_path: Path) -> None:
    """``xu_exploration`` as two processes at its 1 s round trip: the depth maps, the k and µ
    updates and the heartbeats go back over the link, the remote side's own control step
    runs inside the safety layer, and the local side decodes and builds the cloud off its
    haptic loop. Against the simulated run with the same seed: the book's stiffness estimate
    within 5 % (and 15 % of the truth), the time in contact within 0.3 s.

    Tolerances, and why: the remote side's ToF pipeline (a ray cast, the median and the
    temporal filters, some 6-8 ms a frame) runs in a process of its own, and the robot's
    loop takes each map when it is ready, a frame or two later than the simulated run does;
    the maps it sends are those of slightly different instants, and may be fewer. The
    estimate, made in contact, is not affected much; the touch-down time moves by some
    ticks."""
    key = key_file(tmp_path / "psk.key", 9)
    settings = [f"duration={XU_DURATION}", "wave_comparison=false"]
    common = ["--duration", str(XU_DURATION), "--key-file", str(key), "--seed", "0"]
    for setting in settings[1:]:
        common += ["--set", setting]
    serve_to_end(tmp_path, common, "xu_exploration")
    r, lo = metrics(tmp_path / "r"), metrics(tmp_path / "l")
    from lagless.scenarios import get_scenario

    scenario = get_scenario("xu_exploration")
    config = apply_overrides(scenario.default_config(), settings)
    sim: dict[str, Any] = dict(scenario.run(config, seed=0).metrics)
    k_live, k_sim = r["stiffness_estimates"]["book_mean"], sim["stiffness_estimates"]["book_mean"]
    print({"k": (k_sim, k_live), "contact": (sim["contact_time_s"], r["contact_time_s"])})
    print({"geometry_frames": (sim["geometry_frames"], r["geometry_frames"])})
    print({side: (m["lateness_p99_s"], m["missed_share"]) for side, m in (("remote", r), ("local", lo))})
    if lo["missed_share"] > 0.05:  # the machine stalled the haptic loop: no verdict (see above)
        pytest.skip("the machine was too busy for a paced run (local missed > 5 % of ticks)")
    # the operator's site
    assert lo["stable"] is True and lo["rejected_updates"] == 0
    assert lo["max_operator_force_N"] <= 12.0 + 1e-9  # the Omega.6's peak force
    assert lo["heartbeats_sent"] == 20 * XU_DURATION
    # the robot's site: geometry went out in free space, k and µ in contact
    assert r["geometry_frames"] >= max(3, sim["geometry_frames"] // 2)
    assert r["property_updates"] >= 1 and r["frame_errors"] == 0
    assert within(k_live, k_sim, 0.05) and within(k_live, 1400.0, 0.15)
    assert abs(r["contact_time_s"] - sim["contact_time_s"]) <= 0.3
    assert r["heartbeats_sent_backward"] == 20 * XU_DURATION
    assert r["max_drive_force_N"] <= 20.0 + 1e-9  # the safety layer's force bound
    # held only until the first command had come over the 0.5 s forward path
    assert r["holding_time_s"] <= 0.6 and r["watchdog_timeouts"] == 0
    for m in (r, lo):
        assert m["ticks_run"] == round(XU_DURATION * 1000)
        assert m["authenticated"] is True
        assert m["auth_forged"] == m["auth_replayed"] == m["auth_stale"] == m["auth_truncated"] == 0
    for folder in (tmp_path / "r", tmp_path / "l"):
        assert (folder / "run.mcap").stat().st_size > 0 and (folder / "properties.png").exists()


PLANAR_DURATION = 6.0  # [s]: the touch on the camera's grazing side (-40°) and the move to +10°


def _paced(*sides: dict[str, Any]) -> None:
    """Skip when a side's loop did not keep time (more than 5 % of its ticks a whole tick
    late): such a run says nothing about agreement."""
    if any(m["missed_share"] > 0.05 for m in sides):
        pytest.skip("the machine was too busy for a paced run (a side missed > 5 % of ticks)")


def _sound(r: dict[str, Any], lo: dict[str, Any], duration: float) -> None:
    """What every live run must show: every tick run, authenticated, nothing forged or
    replayed, the robot held only until the first command, no watchdog timeout, no command
    refused, and the drives within the safety layer's bound."""
    for m in (r, lo):
        assert m["ticks_run"] == round(duration * 1000)
        assert m["authenticated"] is True
        assert m["auth_forged"] == m["auth_replayed"] == m["auth_stale"] == m["auth_truncated"] == 0
    assert r["watchdog_timeouts"] == 0 and r["rejected_commands"] == 0
    assert r["max_drive_force_N"] <= 20.0 + 1e-9


def _simulated(name: str, settings: list[str]) -> dict[str, Any]:
    """The metrics of the simulated run of ``name``'s plan with ``settings``, seed 0."""
    from lagless.run import run_plan
    from lagless.scenarios import get_scenario

    scenario = get_scenario(name)
    config = apply_overrides(scenario.default_config(), settings)
    return dict(run_plan(scenario.plan(), config, seed=0).metrics)


@pytest.mark.usefixtures("zenoh_needed")
def test_planar_mmt_runs_live_like_the_simulated_run(tmp_path: Path) -> None:
    """``willaert_bilateral`` as two processes at its 1 s round trip: task commands go forward
    through the safety layer, plane models come back, and the arm's task execution runs
    inside the layer. Against the simulated run with the same seed: stable, the same first
    information sources in contact, the contact time within 0.3 s and the merged tracking
    error within 25 % (measured: 1-3 %; the model's normal error is looser, 15° live against
    9° simulated, and is not compared).

    Tolerances, and why: the safety layer holds the arm until the first task arrives (0.5 s)
    and eases it in over the next 0.5 s, where the simulated run follows at once; the arm
    therefore reaches the surface a little later, and its compliance (several mm/N) turns the
    offset into a different measured path for the trajectory source."""
    key = key_file(tmp_path / "psk.key", 11)
    settings = [f"duration={PLANAR_DURATION}"]
    common = ["--duration", str(PLANAR_DURATION), "--key-file", str(key), "--seed", "0"]
    serve_to_end(tmp_path, common, "willaert_bilateral")
    r, lo = metrics(tmp_path / "r"), metrics(tmp_path / "l")
    sim = _simulated("willaert_bilateral", settings)
    merged = merge_sides(tmp_path / "r", tmp_path / "l").metrics
    keys = ("contact_time_s", "n_source_sequence", "normal_rms_error_deg")
    print({k: (sim[k], r[k]) for k in keys}, (sim["tracking_rms_error_m"], merged["tracking_rms_error_m"]))
    _paced(r, lo)
    _sound(r, lo, PLANAR_DURATION)
    assert lo["stable"] is True and sim["stable"] is True
    # force first, then its history; a camera result landing a few ticks apart may add to
    # the end of the sequence (seen: "force>history" simulated, "force>history>vision>history" live)
    assert (
        r["n_source_sequence"].split(">")[:2]
        == sim["n_source_sequence"].split(">")[:2]
        == ["force", "history"]
    )
    assert abs(r["contact_time_s"] - sim["contact_time_s"]) <= 0.3
    assert within(merged["tracking_rms_error_m"], sim["tracking_rms_error_m"], 0.25)
    assert r["holding_time_s"] <= 0.6


SPACE_CASE = "push"  # the contact scenario's push from rest: the local model takes over on contact


@pytest.mark.usefixtures("zenoh_needed")
def test_space_mmt_runs_live_like_the_simulated_run(tmp_path: Path) -> None:
    """``contact`` (the push) as two processes at its 0.5 s round trip: the fiducial poses
    and robot states come back, the local side estimates, propagates and switches to the
    local contact model, and the robot's position servo runs inside the safety layer.
    Against the simulated trial with the same seed: the same contacts and switches, the
    largest operator force within 10 % and the merged local model error within 25 %.

    Tolerances, and why: the live forward path is a tick longer, and the safety layer holds
    the robot for the first 0.25 s (the first command's path) and eases it in, so the robot
    meets the pod a few milliseconds apart; the pod's path after the push moves with it."""
    key = key_file(tmp_path / "psk.key", 13)
    settings = [f"case={SPACE_CASE}"]
    common = ["--key-file", str(key), "--seed", "0", "--set", settings[0]]
    serve_to_end(tmp_path, common, "contact")
    r, lo = metrics(tmp_path / "r"), metrics(tmp_path / "l")
    sim = _simulated("contact", settings)
    merged = merge_sides(tmp_path / "r", tmp_path / "l").metrics
    keys = ("contacts", "outcome", "switches_to_local", "max_operator_force_N")
    print({k: (sim[k], lo.get(k, r.get(k))) for k in keys})
    print(sim["local_model_error_m"], merged["local_model_error_m"])
    _paced(r, lo)
    _sound(r, lo, lo["sim_time_s"])
    assert lo["stable"] is True and sim["stable"] is True
    assert r["contacts"] == sim["contacts"] and r["outcome"] == sim["outcome"]
    assert lo["switches_to_local"] == sim["switches_to_local"] >= 1
    assert within(lo["max_operator_force_N"], sim["max_operator_force_N"], 0.10)
    for axis in ("x", "y"):
        assert within(merged["local_model_error_m"][axis], sim["local_model_error_m"][axis], 0.25)


LOOPBACK = {
    "willaert_estimator": (["duration=6"], "n_source_sequence"),
    "xu_wave": (["duration=3"], "max_operator_force_N"),
    "xu_wave/tdpa2": (["duration=3", "coupling=tdpa2"], "max_operator_force_N"),
    "catching": (["duration=4"], "outcome"),
}
"""The scenarios no two-process test above serves, each run live over loopback: its
settings and a metric to compare with the simulated run (``NAME/COUPLING``: the scenario
with another coupling, whose sides keep a control step and energy reports of their own)."""


@pytest.mark.usefixtures("zenoh_needed")
@pytest.mark.parametrize("name", list(LOOPBACK))
def test_every_other_scenario_runs_live(name: str) -> None:
    """Both sides of the scenario over Zenoh on loopback in this process, authenticated and
    paced: every tick run, nothing rejected or forged, the drives within the safety layer's
    bound, every series finite, the joint metrics merged, and one telling metric as in the
    simulated run of the same plan and seed (the first sources in contact, the largest
    operator force within 10 %, the first contact's verdict)."""
    from lagless.live.loopback import run_loopback
    from lagless.scenarios import get_scenario

    settings, telling = LOOPBACK[name]
    name = name.split("/")[0]
    config = apply_overrides(get_scenario(name).default_config(), settings)
    run = run_loopback(config, psk=bytes(range(32, 80)), scenario=name, seed=0)
    live = run.result.metrics
    sim = _simulated(name, settings)
    print(name, telling, sim[telling], live[telling], live["missed_share"])
    _paced(live)
    for side in ("local", "remote"):
        assert live[f"{side}_auth_forged"] == live[f"{side}_auth_replayed"] == 0
    assert live["ticks_run"] == round(float(config.duration) * 1000) and live["authenticated"] is True
    assert live["watchdog_timeouts"] == 0 and live["rejected_commands"] == 0
    assert live["max_drive_force_N"] <= 20.0 + 1e-9
    for key, values in run.result.series.items():
        if key.endswith("_deg") or key in ("model_point", "prediction_time", "pod_predicted", "pod_delayed"):
            continue  # NaN where there is nothing to show yet
        assert np.isfinite(values[~np.isnan(values)]).all(), key
    plan = get_scenario(name).plan()
    assert set(plan.joint_metrics(config, dict(run.result.series))) <= set(live)
    if isinstance(sim[telling], float):
        assert within(live[telling], sim[telling], 0.10)
    else:  # a sequence of sources: its first two (a late camera result may change the rest)
        assert live[telling].split(">")[:2] == sim[telling].split(">")[:2]


# -- mismatches end the operator's side ---------------------------------------------------------------------


@pytest.mark.usefixtures("zenoh_needed")
@pytest.mark.parametrize(
    "case",
    ["config", "key", "authentication"],
)
def test_a_mismatch_ends_the_operators_side_and_the_robot_side_waits_on(tmp_path: Path, case: str) -> None:
    """A config mismatch between two key holders ends the operator's side with one line
    naming it; a peer with another key, or none, is told by the robot side (sealed handshake
    packets that do not open; a refusal of its plain Hello) and ends with that line. The
    robot side ends on none of them: it waits on for a valid operator to its own ``--wait``,
    then ends with one line (naming the last refusal, if it made one)."""
    key = key_file(tmp_path / "psk.key", 1)
    other = key_file(tmp_path / "other.key", 2)
    common = ["--duration", "30"]
    remote_args = ["--key-file", str(key), "--wait", str(ROBOT_WAIT)]
    local_args = ["--key-file", str(key)]
    waited = f"no operator opened a session within {ROBOT_WAIT:g} s"
    if case == "config":
        remote_args += ["--set", "wall_stiffness=4000"]
        expected = {"local": "config mismatch in 1 parameter(s): wall_stiffness"}
        expected["remote"] = f"{waited}; the last attempt: {expected['local']}"
    elif case == "key":
        local_args = ["--key-file", str(other)]
        expected = {"local": "key mismatch: ", "remote": waited}
    else:
        local_args = ["--insecure"]
        expected = {"local": "config mismatch in 1 parameter(s): live.authenticated", "remote": waited}
    started = time.monotonic()
    remote, local = serve_pair(tmp_path, common, remote_args, local_args)
    try:
        codes = remote.wait(30.0), local.wait(30.0)
    finally:
        remote.kill()
        local.kill()
    assert time.monotonic() - started >= ROBOT_WAIT  # the robot side waited its whole wait
    for side, code in zip((remote, local), codes, strict=True):
        err = side.stderr
        assert code != 0, err
        last = err.strip().splitlines()[-1]
        assert last.startswith("lagless: error: ") and expected[side.side] in last, err
        assert "Traceback" not in err
        for k in (key, other):
            assert k.read_text().strip() not in err + side.stdout


# -- a requested stop -----------------------------------------------------------------------------


@pytest.mark.usefixtures("zenoh_needed")
def test_sigterm_and_ctrl_c_end_both_sides_cleanly(tmp_path: Path) -> None:
    key = key_file(tmp_path / "psk.key", 3)
    common = ["--duration", "60", "--delay", "0.05", "--key-file", str(key)]
    remote, local = serve_pair(
        tmp_path, common, ["--out", str(tmp_path / "r")], ["--out", str(tmp_path / "l")]
    )
    try:
        deadline = time.monotonic() + START_TIMEOUT
        while not all(f"{s.side} t=1.0 s" in s.stderr for s in (remote, local)):
            assert time.monotonic() < deadline, remote.stderr + local.stderr
            assert remote.proc.poll() is None and local.proc.poll() is None, remote.stderr + local.stderr
            time.sleep(0.1)
        stopped = time.monotonic()
        remote.proc.send_signal(signal.SIGTERM)
        local.proc.send_signal(signal.SIGINT)
        assert remote.wait(20.0) == 0, remote.stderr
        assert local.wait(20.0) == 0, local.stderr
        took = time.monotonic() - stopped
    finally:
        remote.kill()
        local.kill()
    print(f"both sides ended {took:.1f} s after the signals, outputs written")
    assert took < 20.0
    for side, folder in ((remote, tmp_path / "r"), (local, tmp_path / "l")):
        assert f"lagless serve {side.side}: stopped:" in side.stderr
        assert "Traceback" not in side.stderr
        m = metrics(folder)
        assert 1000 <= m["ticks_run"] < 60_000
        assert (folder / "run.mcap").stat().st_size > 0


# -- refusals before anything opens ----------------------------------------------------------------


CONNECT = ["serve", "local", "direct", "--connect", "tcp/127.0.0.1:7447", "--insecure"]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["serve", "remote", "direct", "--listen", "tcp/127.0.0.1:7447"], "no --key-file: refusing to run"),
        (["serve", "remote", "xu", "--listen", "tcp/127.0.0.1:7447", "--insecure"],
         "scenario 'xu' cannot be served live; servable scenarios: direct"),
        (["serve", "local", "nope", "--connect", "tcp/127.0.0.1:7447", "--insecure"],
         "scenario 'nope' cannot be served live; servable scenarios: direct"),
        (["serve", "local", "direct", "--connect", "127.0.0.1:7447", "--insecure"], "PROTOCOL/HOST:PORT"),
        ([*CONNECT, "--set", "safety.nope=1"], "unknown parameter 'safety.nope'"),
        ([*CONNECT, "--set", "wall_stiffness=1"], "wall_stiffness=1 N/m is below its minimum"),
        ([*CONNECT, "--session", "a/b"], "session must be"),
        ([*CONNECT, "--tls-root-ca", "ca.pem"], "--tls-* files need a tls/HOST:PORT endpoint"),
        (["serve", "local", "direct", "--connect", "tls/127.0.0.1:7447", "--insecure"],
         "a tls/ endpoint needs --tls-root-ca"),
    ],
)  # fmt: skip
def test_bad_options_are_refused_in_one_line(
    argv: list[str], expected: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("lagless: error: ") and expected in err, err


def test_key_file_problems_are_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    short = tmp_path / "short.key"
    short.write_text("00" * 16)
    base = ["serve", "remote", "direct", "--listen", "tcp/127.0.0.1:7447"]
    assert main([*base, "--key-file", str(short)]) == 2
    assert "at least 32 are needed" in capsys.readouterr().err
    assert main([*base, "--key-file", str(tmp_path / "missing.key")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main([*base, "--key-file", str(short), "--insecure"]) == 2
    assert "either --key-file or --insecure" in capsys.readouterr().err


# -- the pieces, without a network -----------------------------------------------------------------


def test_start_agreement_names_one_instant_over_a_delayed_lossy_link() -> None:
    """Both sides' tick 0, converted to true time, within a millisecond, though the local
    clock is 123.4 s behind the remote's and a third of the packets are lost."""
    offset = 123.4  # remote clock - local clock [s]
    link = SimulatedLink.symmetric(0.2, np.random.default_rng(5), loss=0.3)
    local = StartAgreement("local", offset, 0.2)
    remote = StartAgreement("remote", -offset, 0.2)
    sides = ((local, link.local, 0.0), (remote, link.remote, offset))
    t = 0.0
    for k in range(20_000):  # 20 s of 1 ms ticks, true time
        t = k * 1e-3
        for agreement, endpoint, theta in sides:
            for packet in endpoint.receive(t):
                assert isinstance(packet.message, StartSync)
                agreement.on_message(packet.message, t + theta)
            for message in agreement.step(t + theta):
                endpoint.send(message, t)
        starts = (local.start, remote.start)
        if None not in starts and t + offset > remote.start - 0.01:  # type: ignore[operator]
            break
    assert local.start is not None and remote.start is not None
    assert abs(local.start - (remote.start - offset)) < 1e-9
    assert remote.start - offset > t  # agreed ahead of time


def test_loop_pipe_never_delivers_a_packet_before_it_was_sent() -> None:
    class Pipe:
        def __init__(self) -> None:
            self.inbox: list[bytes] = []
            self.stats_out = ChannelStats()
            self.stats_in = ChannelStats()

        def send_bytes(self, data: bytes, t: float) -> None:
            pass

        def receive_bytes(self, t: float) -> list[bytes]:
            out, self.inbox = self.inbox, []
            return out

    pipe = Pipe()
    loop = LoopPipe(pipe, ChannelConfig(delay=0.010), np.random.default_rng(0), start=50.0)
    ahead = encode(Heartbeat(), 0, 0.007)  # sent at 7 ms on the peer's loop clock
    future = encode(Heartbeat(), 1, 1e9)  # a lie in the header
    pipe.inbox = [ahead, future, b"garbage"]
    got: dict[bytes, float] = {}
    for k in range(5, 200):
        t = k * 1e-3
        for data in loop.receive_bytes(t):
            got.setdefault(data, t)
    assert got[b"garbage"] == pytest.approx(0.005 + 0.010)
    assert got[ahead] == pytest.approx(0.007 + 0.010)
    assert got[future] == pytest.approx(0.005 + HOLD_LIMIT + 0.010)
