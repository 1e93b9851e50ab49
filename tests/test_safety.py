"""The remote side's safety layer: watchdog, deadman, limits, and the wrapped remote side.

The closed-loop tests run a small direct-teleoperation loop built here (the wall world, the
Cartesian controller, a simulated link with scheduled outages, a scripted operator), so
they check the robot itself: it stops, its force stays bounded, and it comes back without
a jump. Nothing here measures wall-clock time.
"""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lagless.clock import TICK, Rate
from lagless.control import CartesianController, CartesianGains
from lagless.errors import ConfigError, DecodeError
from lagless.link import ChannelConfig, ChannelStats, SimulatedLink
from lagless.messages import Heartbeat, OperatorCommand, Packet, decode, encode
from lagless.remote import RemoteSide
from lagless.safety import (
    CommandLimits,
    CommandWatchdog,
    Deadman,
    SafeCommandedSide,
    SafeRemoteSide,
    SafetyParams,
    SafetyState,
    WatchdogParams,
)
from lagless.sensors import Encoders, ForceSensor
from lagless.systems.direct.world import build_wall_world

ZERO = (0.0, 0.0, 0.0)
DELAY = 0.05  # one-way delay of the test link [s]
EPS = 1e-9


# --- a small scenario-like loop --------------------------------------------------------------
def operator(t):
    """A scripted operator: the device position [m] and velocity [m/s] in the task frame.
    It presses into the wall (face at x = 0.04 m) for part of each 3.3 s cycle."""
    w = 2.0 * math.pi
    p = (0.03 + 0.025 * math.sin(w * 0.3 * t), 0.02 * math.sin(w * 0.2 * t), 0.01 * math.sin(w * 0.15 * t))
    v = (
        0.025 * w * 0.3 * math.cos(w * 0.3 * t),
        0.02 * w * 0.2 * math.cos(w * 0.2 * t),
        0.01 * w * 0.15 * math.cos(w * 0.15 * t),
    )
    return p, v


OPERATOR_SPEED = 2.0 * math.pi * math.sqrt(0.0075**2 + 0.004**2 + 0.0015**2)  # a bound [m/s]


def make_rig(outages=(), params=None, endpoint=None, wrap=SafeRemoteSide):
    link = SimulatedLink(
        ChannelConfig(delay=DELAY, outages=outages), ChannelConfig(delay=DELAY), np.random.default_rng(0)
    )
    world = build_wall_world()
    remote = RemoteSide(
        world,
        link.remote if endpoint is None else endpoint,
        CartesianController(CartesianGains()),
        ForceSensor(world.tool_force_raw, 0.0, np.random.default_rng(1)),
        Encoders(world),
        Rate(1),
        world.home,
    )
    remote.calibrate()
    return link, world, remote, wrap(remote, params)


def run(rig, duration, send):
    """Run the loop for ``duration`` [s]; ``send(link, t)`` is the operator station."""
    link, world, remote, safe = rig
    rows = {k: [] for k in ("t", "state", "target", "tool", "speed", "force", "contact")}
    for k in range(round(duration / TICK)):
        t = k * TICK
        send(link, t)
        safe.control(k, t)
        rows["t"].append(t)
        rows["state"].append(int(safe.state))
        rows["target"].append(safe.target_position)
        rows["force"].append(world.data.ctrl[:3].copy())
        world.step()
        remote.sense(k, t)
        rows["tool"].append(world.tool_position() - world.home)
        rows["speed"].append(float(np.linalg.norm(world.tool_velocity())))
        rows["contact"].append(float(np.linalg.norm(world.contact_force())))
    out = {k: np.array(v) for k, v in rows.items()}
    out["target"] = out["target"] - world.home
    out["force_norm"] = np.linalg.norm(out["force"], axis=1)
    out["step"] = np.r_[0.0, np.linalg.norm(np.diff(out["target"], axis=0), axis=1)]
    return out


def send_commands(link, t, enable=True):
    p, v = operator(t)
    link.local.send(OperatorCommand(p, v, ZERO, enable), t)


def delayed_operator(t):
    return np.array([operator(s)[0] for s in t - DELAY])


# --- outages ---------------------------------------------------------------------------------
@pytest.mark.parametrize("length", [1.0, 10.0])
def test_an_outage_holds_softly_and_recovers_without_a_jump(length):
    start = 4.0  # the robot is pressing on the wall then
    end = start + length
    p = SafetyParams()
    w, lim = p.watchdog, p.limits
    rig = make_rig(outages=((start, end),), params=p)
    r = run(rig, end + 3.0, send_commands)
    t, state = r["t"], r["state"]
    assert r["contact"][(t > start - 0.1) & (t < start)].min() > 5.0  # it was pressing

    # every force finite, within max_force, and within the hold limit while holding
    assert np.isfinite(r["force"]).all()
    assert r["force_norm"].max() <= lim.max_force + EPS
    holding = state == SafetyState.HOLDING
    assert r["force_norm"][holding].max() <= w.hold_force_limit + EPS

    # it holds within the timeout of the last arrival, until the link is back
    last_arrival = start - TICK + DELAY
    back = end + DELAY
    hold = (t >= last_arrival + w.timeout + 2 * TICK) & (t < back)
    assert (state[hold] == SafetyState.HOLDING).all()
    # ... and stops: speed below 5 mm/s after a settle time, the tool still, the wall released
    settled = (t >= last_arrival + w.timeout + 0.5) & (t < back)
    assert r["speed"][settled].max() < 5e-3
    assert np.ptp(r["tool"][settled], axis=0).max() < 1e-3
    assert r["contact"][settled].max() <= w.hold_force_limit

    # recovery: re-synchronisation, then active again; the target never jumps
    after = t >= back
    assert state[after][0] in (SafetyState.HOLDING, SafetyState.RESYNC)
    assert (state[after] == SafetyState.RESYNC).any()
    assert r["step"].max() <= lim.max_velocity * TICK + EPS
    active_again = t[after][state[after] == SafetyState.ACTIVE][0]
    assert active_again < back + 2.0
    # ... and it tracks the operator again (the command as it arrives, DELAY old)
    tracking = t >= active_again + 0.5
    assert (state[tracking] == SafetyState.ACTIVE).all()
    error = np.linalg.norm(r["target"][tracking] - delayed_operator(t[tracking]), axis=1)
    assert error.max() < 5e-4
    free = tracking & (r["contact"] == 0.0)
    assert free.sum() > 100
    assert np.linalg.norm(r["tool"][free] - r["target"][free], axis=1).max() < 2e-3


def test_a_side_that_keeps_its_control_step_is_driven_as_a_replaced_one():
    """SafeCommandedSide around a plain tracking side (which takes the layer's command and
    asks its controller for the force) drives the robot as SafeRemoteSide does, through an
    outage, its hold and its ramp back: the same states, the same forces (to rounding)."""
    outage = ((1.0, 2.0),)
    plain = run(make_rig(outage), 4.0, send_commands)
    kept = run(make_rig(outage, wrap=SafeCommandedSide), 4.0, send_commands)
    assert (plain["state"] == kept["state"]).all()
    assert SafetyState.HOLDING in plain["state"] and SafetyState.RESYNC in plain["state"]
    assert np.abs(plain["force"] - kept["force"]).max() < 1e-6


class _Greedy:
    """A side whose control step asks for a huge force and keeps what it was sent."""

    def __init__(self, remote):
        self.remote = remote
        self.drives, self.endpoint, self.controller = remote.drives, remote.endpoint, remote.controller
        self.home, self.position_scale = remote.home, remote.position_scale
        self.got = []

    position = property(lambda self: self.remote.position)
    velocity = property(lambda self: self.remote.velocity)

    def control(self, tick, t):
        self.got.append(self.endpoint.receive(t))
        self.drives.apply_actuator_forces((1e6, -1e6, 0.0))

    def sense(self, tick, t):
        self.remote.sense(tick, t)


def test_the_kept_control_step_gets_one_safe_command_a_tick_and_a_bounded_force():
    from lagless.messages import ModelUpdate

    link, world, remote, _ = make_rig()
    side = _Greedy(remote)
    safe = SafeCommandedSide(side, SafetyParams())
    update = ModelUpdate("properties", 1, (1000.0, 0.2))
    p = (0.01, 0.0, 0.0)
    link.local.send(OperatorCommand(p, ZERO, (1.0, 2.0, 3.0), True), 0.0)
    link.local.send(Heartbeat(), 0.0)
    link.local.send(update, 0.0)
    for k in range(round(0.2 / TICK)):
        safe.control(k, k * TICK)
        world.step()
        remote.sense(k, k * TICK)
    assert all(len(packets) >= 1 for packets in side.got)  # a command every tick
    arrived = round(DELAY / TICK)
    later = [pk for packets in side.got[arrived:] for pk in packets]
    passed = [pk.message for pk in later if not isinstance(pk.message, OperatorCommand)]
    assert passed == [update]  # other messages pass once, heartbeats do not
    last = side.got[-1][-1].message
    assert isinstance(last, OperatorCommand) and last.force == (1.0, 2.0, 3.0)
    assert np.linalg.norm(np.array(last.position) - p) < 0.01  # on its way, limited in speed
    assert np.linalg.norm(world.data.ctrl[:3]) <= SafetyParams().limits.max_force + EPS


def test_the_watchdog_alone_resynchronises_without_a_jump():
    """With the limits relaxed, the ramp itself bounds the target's step per tick."""
    relaxed = CommandLimits(max_velocity=10.0, max_acceleration=1e6)
    p = SafetyParams(limits=relaxed)
    rig = make_rig(outages=((4.0, 6.0),), params=p)
    r = run(rig, 9.0, send_commands)
    recovery = r["t"] >= 6.0 + DELAY
    assert (r["state"][recovery] == SafetyState.RESYNC).sum() >= round(p.watchdog.ramp_time / TICK) - 1
    bound = (p.watchdog.ramp_speed + 2.875 * OPERATOR_SPEED) * TICK
    assert r["step"][recovery].max() <= bound
    assert r["force_norm"].max() <= relaxed.max_force + EPS


def test_heartbeats_keep_it_active_and_their_loss_holds_it():
    def station(link, t):
        if t < 1.0:
            send_commands(link, t)
        elif t < 3.0 and round(t / TICK) % 50 == 0:
            link.local.send(Heartbeat(), t)

    rig = make_rig()
    r = run(rig, 4.0, station)
    t, state = r["t"], r["state"]
    alive = (t > 0.8) & (t < 3.0 + DELAY)  # after the start's re-synchronisation
    assert (state[alive] == SafetyState.ACTIVE).all()
    last = operator(1.0 - TICK)[0]
    held = r["target"][(t > 1.2) & (t < 3.0)]
    assert np.abs(held - last).max() < 1e-6  # the last command, held
    timeout = rig[3].params.watchdog.timeout
    assert (state[t > 2.95 + DELAY + timeout + 2 * TICK] == SafetyState.HOLDING).all()
    assert rig[3].heartbeats == 40


# --- the deadman switch -----------------------------------------------------------------------
def test_the_deadman_holds_at_once_and_re_enables_smoothly():
    def station(link, t):
        send_commands(link, t, enable=not (4.0 <= t < 6.0))

    rig = make_rig()
    safe = rig[3]
    r = run(rig, 9.0, station)
    t, state = r["t"], r["state"]
    released = (t >= 4.0 + DELAY) & (t < 6.0 + DELAY)
    assert (state[released] == SafetyState.HOLDING).all()
    assert r["force_norm"][released].max() <= safe.params.watchdog.hold_force_limit + EPS
    assert r["speed"][released & (t > 4.6)].max() < 5e-3
    after = t >= 6.0 + DELAY
    assert state[after][0] == SafetyState.RESYNC
    assert (state[t > 8.0] == SafetyState.ACTIVE).all()
    assert r["step"].max() <= safe.limits.max_velocity * TICK + EPS
    assert (safe.deadman.presses, safe.deadman.releases) == (2, 1)
    assert safe.watchdog.releases == 1 and safe.watchdog.timeouts == 0


def test_a_side_without_a_deadman_ignores_the_enable_input():
    rig = make_rig(params=SafetyParams(deadman=False))
    r = run(rig, 2.0, lambda link, t: send_commands(link, t, enable=False))
    assert (r["state"][r["t"] > 1.0] == SafetyState.ACTIVE).all()


def test_deadman_counts_changes():
    d = Deadman()
    assert not d.enabled
    d.on_command(0.1, True)
    d.on_command(0.2, True)
    d.on_command(0.3, False)
    assert (d.enabled, d.presses, d.releases, d.changed_at) == (False, 1, 1, 0.3)
    assert Deadman(required=False).enabled


# --- the watchdog on its own ------------------------------------------------------------------
def test_watchdog_states_and_a_continuous_ramp():
    p = WatchdogParams(timeout=0.1, ramp_time=0.2, ramp_speed=1.0)
    wd = CommandWatchdog(p, active_force_limit=20.0)
    here = (0.0, 0.0, 0.0)
    first = wd.target(0.0, here)
    assert first.state == SafetyState.HOLDING and first.position == here and first.force_limit == 10.0
    ramp = []
    for k in range(250):
        wd.on_command(0.01 + k * 1e-3, (0.05, 0.0, 0.0), ZERO)
        ramp.append(wd.target(0.01 + k * 1e-3, here))
    assert ramp[0].state == SafetyState.RESYNC and ramp[0].position == here and ramp[0].weight == 0.0
    xs = np.array([r.position[0] for r in ramp])
    assert np.all(np.diff(xs) >= 0.0) and np.diff(xs).max() <= 1.875 * 0.05 / 0.2 * 1e-3 * 1.0001
    assert ramp[-1].state == SafetyState.ACTIVE and ramp[-1].position == (0.05, 0.0, 0.0)
    limits = [r.force_limit for r in ramp]
    assert limits[0] == 10.0 and limits[-1] == 20.0 and np.all(np.diff(limits) >= 0.0)
    # silence beyond the timeout: hold where the robot is measured, at rest
    held = wd.target(0.259 + 0.1 + 1e-3, (0.04, 0.01, 0.0))
    assert held.state == SafetyState.HOLDING and held.position == (0.04, 0.01, 0.0)
    assert held.velocity == ZERO and wd.force_limit == 10.0 and wd.timeouts == 1
    # a non-finite command is refused and does not count as alive
    assert not wd.on_command(0.2, (math.nan, 0.0, 0.0), ZERO)
    assert wd.target(0.2, (0.0, 0.0, 0.0)).state == SafetyState.HOLDING and wd.rejected == 1


def test_a_far_command_gets_a_longer_ramp():
    wd = CommandWatchdog(WatchdogParams(ramp_time=0.1, ramp_speed=0.1))
    wd.target(0.0, ZERO)
    xs = []
    for k in range(2500):
        wd.on_command(k * 1e-3, (0.1, 0.0, 0.0), ZERO)
        xs.append(wd.target(k * 1e-3, ZERO).position[0])
    assert max(np.diff(xs)) <= 0.1 * 1e-3 * 1.0001
    assert wd.state == SafetyState.ACTIVE


# --- the limits -------------------------------------------------------------------------------
def test_limits_bound_speed_and_acceleration_without_overshoot():
    lim = CommandLimits(max_velocity=0.25, max_acceleration=20.0)
    s = lim.start(ZERO)
    goal = (0.1, -0.05, 0.0)
    xs, rates = [s.position], [s.rate]
    for _ in range(1500):
        s = lim.step(s, goal, (1.0, 0.0, 0.0), TICK)
        xs.append(s.position)
        rates.append(s.rate)
        assert math.hypot(*s.velocity) <= 0.25 + EPS
    xs, rates = np.array(xs), np.array(rates)
    assert np.linalg.norm(np.diff(xs, axis=0), axis=1).max() <= 0.25 * TICK + EPS
    assert np.linalg.norm(np.diff(rates, axis=0), axis=1).max() <= 20.0 * TICK + EPS
    np.testing.assert_allclose(xs[-1], goal, atol=1e-12)
    along = xs @ np.array(goal) / np.linalg.norm(goal)
    assert along.max() <= np.linalg.norm(goal) + 20.0 * TICK**2 / 8 + EPS  # no overshoot (2.5 µm)


def test_limits_keep_the_workspace_and_hold_on_nan():
    lim = CommandLimits(x_max=0.05)
    s = lim.start((0.2, 0.0, 0.0))
    assert s.position == (0.05, 0.0, 0.0) and s.limited
    for _ in range(2000):
        s = lim.step(s, (1.0, 0.3, -9.0), ZERO, TICK)
        lo, hi = lim.box
        assert all(lo[i] <= s.position[i] <= hi[i] for i in range(3))
    np.testing.assert_allclose(s.position, (0.05, 0.14, -0.14))
    for bad in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0)):
        held = lim.step(s, bad, ZERO, TICK)
        assert held.position == s.position and held.velocity == ZERO and held.limited
        held = lim.step(s, s.position, bad, TICK)
        assert held.position == s.position and held.velocity == ZERO
    assert lim.clamp_velocity((3.0, 4.0, 0.0)) == pytest.approx((0.15, 0.2, 0.0))
    with pytest.raises(ConfigError, match="x_min"):
        CommandLimits(x_min=0.1, x_max=0.1)
    with pytest.raises(ConfigError, match="max_velocity"):
        CommandLimits(max_velocity=-1.0)


def test_limits_clamp_the_force_keeping_gravity_compensation():
    lim = CommandLimits(max_force=20.0)
    g = (0.0, 0.0, 4.905)
    f = lim.clamp_force((30.0, 0.0, 4.905), math.inf, g)
    assert math.hypot(*f) == pytest.approx(20.0) and f[2] == pytest.approx(4.905)
    assert lim.clamp_force((1.0, 2.0, 3.0), math.inf, g) == (1.0, 2.0, 3.0)
    f = lim.clamp_force((0.0, -50.0, -50.0), 10.0, g)
    assert math.hypot(*f) == pytest.approx(10.0)
    assert lim.clamp_force((math.nan, 0.0, 0.0), 10.0, g) == g
    assert lim.clamp_force((math.inf, 0.0, 0.0), math.nan, g) == g
    assert math.hypot(*lim.clamp_force((0.0, 0.0, 9.0), 3.0, (0.0, 0.0, 5.0))) <= 3.0 + EPS


def test_a_hold_limit_below_the_robot_weight_is_refused():
    with pytest.raises(ConfigError, match="hold_force_limit"):
        make_rig(params=SafetyParams(watchdog=WatchdogParams(hold_force_limit=3.0)))


def test_heartbeat_round_trip():
    packet = decode(encode(Heartbeat(), 7, 1.5))
    assert isinstance(packet.message, Heartbeat) and packet.send_time == 1.5
    with pytest.raises(DecodeError, match="Heartbeat"):
        Heartbeat.from_payload(b"\x00")


# --- random command streams -------------------------------------------------------------------
class ScriptedEndpoint:
    """An endpoint that delivers prepared packets, unchecked (a transport without a codec):
    so NaN and infinite numbers reach the remote side."""

    def __init__(self, script):
        self.script = script  # tick -> list of Packet
        self.stats_out = ChannelStats()
        self.stats_in = ChannelStats()

    def send(self, message, t):
        return 0

    def receive(self, t):
        return self.script.get(round(t / TICK), [])


_number = st.one_of(st.floats(-0.3, 0.3), st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300]))
_vec = st.tuples(_number, _number, _number)
_event = st.tuples(
    st.integers(0, 400),  # gap before it [ticks]
    st.sampled_from(["command", "command", "command", "heartbeat", "stale"]),
    _vec,
    _vec,
    st.booleans(),
    st.integers(1, 60),  # commands in a burst, one per tick
)


@settings(max_examples=25, deadline=None)
@given(st.lists(_event, min_size=1, max_size=8))
def test_random_command_streams_never_give_nan_or_an_over_limit_force(events):
    script, tick, send_time = {}, 0, 0.0
    for gap, kind, pos, vel, enable, burst in events:
        tick += gap
        for _ in range(burst if kind == "command" else 1):
            send_time += TICK
            if kind == "heartbeat":
                msg, stamp = Heartbeat(), send_time
            else:
                msg = OperatorCommand(pos, vel, ZERO, enable)
                stamp = send_time if kind == "command" else send_time - 1.0
            script.setdefault(tick, []).append(Packet(0, stamp, msg, 0))
            tick += 1
    params = SafetyParams()
    lim, hold_limit = params.limits, params.watchdog.hold_force_limit
    _link, world, _remote, safe = make_rig(params=params, endpoint=ScriptedEndpoint(script))
    lo, hi = lim.box
    previous = np.array(safe.target_position)
    for k in range(tick + 400):
        safe.control(k, k * TICK)
        force = world.data.ctrl[:3]
        assert np.isfinite(force).all()
        assert np.linalg.norm(force) <= lim.max_force + EPS
        if safe.state == SafetyState.HOLDING:
            assert np.linalg.norm(force) <= hold_limit + EPS
        target = np.array(safe.target_position)
        assert np.isfinite(target).all()
        rel = target - world.home
        assert np.all(rel >= np.array(lo) - EPS) and np.all(rel <= np.array(hi) + EPS)
        assert np.linalg.norm(target - previous) <= lim.max_velocity * TICK + EPS
        previous = target
        world.step()
        _remote.sense(k, k * TICK)
    assert np.isfinite(world.tool_position()).all()
