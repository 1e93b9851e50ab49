"""A person at the operator's side, without a browser (lagless.console): a scripted input
device drives ``direct`` through the console's sites on the simulated clock. The robot goes
where the handle is put, one forward delay later; letting go of the deadman holds it within
the safety layer's timeout; the command carries the deadman's state."""

from __future__ import annotations

import numpy as np
import pytest

from lagless.clock import TICK, Scheduler, ticks_for
from lagless.config import apply_overrides
from lagless.console.app import run_console
from lagless.devices import DeviceSample
from lagless.errors import ConfigError
from lagless.safety import SafetyParams, SafetyState
from lagless.systems.direct.console import DirectConsoleSites
from lagless.systems.direct.scenario import DirectScenario

DELAY = 0.2  # [s] round trip
RELEASE = 2.0  # [s]: the deadman let go


class ScriptedHand:
    """A device moved 2 cm along x over 0.5 s from t = 0.5 s, the deadman held until
    :data:`RELEASE`; its clock is the run's."""

    name = "scripted"
    has_motors = False

    def __init__(self) -> None:
        self.t = 0.0
        self.forces: list[np.ndarray] = []

    def read(self, now: float) -> DeviceSample:
        x = 0.02 * min(max((now - 0.5) / 0.5, 0.0), 1.0)
        return DeviceSample(np.array([x, 0.0, 0.0]), np.zeros(3), (now < RELEASE, False))

    def send_force(self, force: np.ndarray) -> None:
        self.forces.append(np.array(force))

    def close(self) -> None:
        pass


def test_a_person_drives_the_robot_and_letting_go_holds_it() -> None:
    config = apply_overrides(DirectScenario().default_config(), [f"delay={DELAY}", "duration=3"])
    hand = ScriptedHand()
    scheduler = Scheduler()
    sites = DirectConsoleSites(config, hand, lambda: scheduler.time)
    sites.schedule(scheduler)
    scheduler.run(ticks_for(3.0))
    s = sites.series()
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


def test_a_scenario_without_a_console_is_refused_in_one_line() -> None:
    config = DirectScenario().default_config()
    with pytest.raises(ConfigError, match="scenario 'catching' has no console yet; consoles: direct"):
        run_console("catching", config, port=1)
