"""A person at the operator's side, without a browser (lagless.console): a scripted input
device drives scenarios through the console's rig on the simulated clock. The robot goes
where the handle is put, one forward delay later; letting go of the deadman holds it within
the safety layer's timeout, in every scenario; every scenario's page objects are made and
moved; a saved run replays bit for bit, and a changed input log does not."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from lagless.clock import TICK, Scheduler, ticks_for
from lagless.config import apply_overrides
from lagless.console.app import knobs, save_run
from lagless.console.input_log import INPUT_FILE
from lagless.console.registry import console_scene
from lagless.console.replay import replay
from lagless.console.rig import ConsoleRig
from lagless.devices import DeviceSample
from lagless.errors import ConfigError
from lagless.safety import SafetyParams, SafetyState
from lagless.scenarios import get_scenario, scenarios

DELAY = 0.2  # [s] round trip
RELEASE = 2.0  # [s]: the deadman let go


class ScriptedHand:
    """A device moved ``reach`` along x over 0.5 s from t = 0.5 s, the deadman held until
    ``release`` [s]; its clock is the run's."""

    name = "scripted"
    has_motors = False

    def __init__(self, release: float = RELEASE, reach: float = 0.02) -> None:
        self.release, self.reach = release, reach
        self.forces: list[np.ndarray] = []

    def read(self, now: float) -> DeviceSample:
        x = self.reach * min(max((now - 0.5) / 0.5, 0.0), 1.0)
        return DeviceSample(np.array([x, 0.0, 0.0]), np.zeros(3), (now < self.release, False))

    def send_force(self, force: np.ndarray) -> None:
        self.forces.append(np.array(force))

    def close(self) -> None:
        pass


def _rig(scenario: str, settings: list[str], hand: ScriptedHand) -> tuple[ConsoleRig, Scheduler]:
    config = apply_overrides(get_scenario(scenario).default_config(), settings)
    scheduler = Scheduler()
    rig = ConsoleRig(scenario, config, hand, lambda: scheduler.time)
    rig.schedule(scheduler)
    return rig, scheduler


def test_a_person_drives_the_robot_and_letting_go_holds_it() -> None:
    hand = ScriptedHand()
    rig, scheduler = _rig("direct", [f"delay={DELAY}", "duration=3"], hand)
    try:
        timing = scheduler.run(ticks_for(3.0))
        s = {**rig.console_series(), **rig.result(timing).series}
    finally:
        rig.close()  # a rig left open keeps its sites' workers: they slowed later live tests
    t, robot = s["time"], s["robot_position"]
    assert (s["enabled"][t < RELEASE] == 1).all() and (s["enabled"][t >= RELEASE + TICK] == 0).all()
    # the robot starts to move one forward delay after the handle does, and gets there
    moving = t[np.argmax(robot[:, 0] > 0.0005)]
    assert 0.5 + DELAY / 2 <= moving <= 0.5 + DELAY / 2 + 0.1
    assert robot[t < RELEASE][-1][0] == pytest.approx(0.02, abs=0.001)
    # the report the operator's side sees lags the robot by the backward delay
    assert s["reported"][np.argmin(np.abs(t - 1.5))][0] == pytest.approx(0.02, abs=0.001)
    # let go: held within the watchdog's timeout of the last enabled command's arrival
    held = t[np.argmax((s["safety_state"] != SafetyState.ACTIVE) & (t > RELEASE))]
    assert held <= RELEASE + DELAY / 2 + SafetyParams().watchdog.timeout + 2 * TICK
    assert len(hand.forces) == len(t) and np.isfinite(np.array(hand.forces)).all()


@pytest.mark.parametrize("scenario", ["willaert_bilateral", "xu_wave", "catching"])
def test_letting_go_holds_the_robot_whatever_the_command_kind(scenario: str) -> None:
    """A task command (the plane model's) and a wave carry no enable bit, and the pod's
    operator sends rarely: a released deadman still holds the robot within the timeout."""
    release = 0.8
    rig, scheduler = _rig(scenario, [f"delay={DELAY}"], ScriptedHand(release, 0.005))
    timing = scheduler.run(ticks_for(release + 0.6))
    result = rig.result(timing)
    rig.close()
    t = result.time
    state = result.series["safety_state"]
    limit = release + DELAY / 2 + SafetyParams().watchdog.timeout + 0.02
    assert (state[(t > limit)] != SafetyState.ACTIVE).all(), f"{scenario} did not hold"


def test_every_scenario_runs_in_a_console_and_its_page_objects_move() -> None:
    import viser

    from served import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        for name in scenarios():
            rig, scheduler = _rig(name, [f"delay={DELAY}"], ScriptedHand(10.0, 0.005))
            scene = console_scene(name)(rig)
            scene.add(server.scene)
            for _ in range(3):
                scheduler.run(100)
                scene.update(scheduler.time)
            lines = scene.status()
            assert all(isinstance(line, str) for line in lines)
            moved = scene.to_device(scene.to_task(np.array([0.01, -0.02, 0.005])))
            assert moved == pytest.approx([0.01, -0.02, 0.005], abs=1e-12), name
            scene.remove()
            rig.close()
            assert np.isfinite(rig.force()).all()
    finally:
        server.stop()


def test_a_saved_console_run_replays_bit_for_bit(tmp_path: Path) -> None:
    settings = [f"delay={DELAY}", "duration=3", "loss=0.05"]
    rig, scheduler = _rig("direct", settings, ScriptedHand())
    try:
        timing = scheduler.run(ticks_for(1.5))
        result = rig.result(timing)
        folder = save_run(tmp_path / "run-1", rig, result, settings, timing.ticks)
    finally:
        rig.close()
    done = replay(folder)
    assert done.same and done.compared > 20, done.differ
    # a changed input gives another run: the comparison can fail
    with np.load(folder / INPUT_FILE) as data:
        readings = data["readings"].copy()
    readings[800:, 0] += 0.003
    np.savez_compressed(folder / INPUT_FILE, readings=readings)
    assert not replay(folder).same


def test_a_folder_that_is_no_console_run_is_refused_in_one_line(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"cannot read .*console\.json"):
        replay(tmp_path)


def test_the_controls_offer_the_round_trip_and_the_mode_where_a_scenario_has_them() -> None:
    catching = {k.name: k for k in knobs(get_scenario("catching").default_config())}
    assert set(catching) == {"delay", "mode"} and catching["mode"].choices == ("none", "robot_only", "full")
    direct = {k.name: k for k in knobs(get_scenario("direct").default_config())}
    assert set(direct) == {"delay"} and direct["delay"].label == "round trip [s]"


def test_the_knobs_change_the_next_runs_settings_and_a_refused_value_changes_nothing() -> None:
    import threading

    from lagless.console.app import _Session

    session = _Session("catching", ["delay=1"], 0, threading.Event())
    assert session.apply({"delay": "1.0", "mode": "full"}) == "press Start to begin"
    assert session.overrides == ["delay=1"]  # unchanged values add nothing
    assert session.apply({"delay": "0.5", "mode": "none"}) == "press Start to begin"
    assert session.config.delay == 0.5 and session.config.mode == "none"
    for bad in ({"delay": "0.0011"}, {"delay": "soon"}):  # not a multiple of 2 ms; not a number
        note = session.apply(bad)
        assert note.startswith("not applied:") and session.config.delay == 0.5
