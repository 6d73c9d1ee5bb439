"""The agent loop against a fake world made of the same iceoryx2 services the real world
creates (same names, types and slot limits): the HELLO with the token and the wake-up id,
frames answered with the policy's command and stamps, a re-sent tick answered from the replay
cache without calling the policy again, a bad answer ending the agent naming the drone, and
FRAME_STOP ending it with exit code 0."""

import ctypes
import gc
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import iceoryx2 as iox2
import pytest

from silent_swarm import agent, wire

sys.path.insert(0, str(Path(__file__).parent))
from test_map import MAP  # noqa: E402

DRONE = 3
TOKEN = (0x0123456789ABCDEF, 0xFEDCBA9876543210)
TOKEN_LINE = "0123456789abcdeffedcba9876543210\n"

POLICY = """
import sys, silent_swarm
calls = 0
fields = set()
def policy(obs):
    global calls
    calls += 1
    # The obstacle field: built from this map once, the same object every tick.
    fields.add(id(obs.field))
    assert len(fields) == 1 and obs.field.obstacles == obs.map.obstacles, "obs.field"
    if obs.tick == 66:
        return [float("nan"), 0.0, 0.0]
    v = obs.own_position_m + obs.neighbour_relative_m.sum(axis=0)
    return silent_swarm.Command(velocity_mps=v, status=7, alpha_mps=float(calls),
                                slack=float(obs.neighbour_ids.sum()))
silent_swarm.run(policy)
"""


def wait_for(f, what, limit_s=20.0):
    deadline = time.monotonic() + limit_s
    while True:
        v = f()
        if v is not None:
            return v
        assert time.monotonic() < deadline, f"{what} did not happen within {limit_s} s"
        time.sleep(0.002)


class FakeWorld:
    def __init__(self, run_id: str):
        self.run_id = run_id
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new("world"))
            .config(agent.run_config(run_id, DRONE))
            .create(iox2.ServiceType.Ipc)
        )
        sense = iox2.ServiceName.new(agent.sense_service(DRONE))
        svc = (
            self.node.service_builder(sense)
            .publish_subscribe(wire.SenseFrame)
            .max_publishers(1)
            .max_subscribers(1)
            .max_nodes(2)
            .create()
        )
        self.sense = svc.publisher_builder().create()
        tick = iox2.ServiceName.new(agent.tick_service(DRONE))
        ev = self.node.service_builder(tick).event().max_listeners(4).max_notifiers(1).create()
        self.sense_notifier = ev.notifier_builder().create()
        cmd = iox2.ServiceName.new(agent.cmd_service(DRONE))
        svc = (
            self.node.service_builder(cmd)
            .publish_subscribe(wire.Command)
            .max_publishers(1)
            .max_subscribers(1)
            .max_nodes(2)
            .subscriber_max_buffer_size(16)
            .create()
        )
        self.cmd = svc.subscriber_builder().create()
        wake = iox2.ServiceName.new(agent.wake_service(DRONE))
        ev = self.node.service_builder(wake).event().event_id_max_value(4095).max_listeners(1).create()
        self.wake = ev.listener_builder().create()
        m = dict(MAP, run_id=run_id, drone=DRONE)
        data = json.dumps(m).encode()
        svc = (
            self.node.service_builder(iox2.ServiceName.new(agent.map_service(DRONE)))
            .publish_subscribe(iox2.Slice[ctypes.c_uint8])
            .history_size(1)
            .subscriber_max_buffer_size(1)
            .create()
        )
        self.map = svc.publisher_builder().initial_max_slice_len(len(data)).create()
        sample = self.map.loan_slice_uninit(len(data))
        ctypes.memmove(sample.payload_ptr, data, len(data))
        sample.assume_init().send()

    def close(self) -> None:
        # Ports before services before the node: iceoryx2 removes its files as they go.
        for k in ("sense", "sense_notifier", "cmd", "wake", "map", "node"):
            setattr(self, k, None)
        gc.collect()

    def frame(self, tick: int, flags: int = 0) -> None:
        f = wire.SenseFrame()
        f.tick, f.sim_time_s, f.drone, f.flags = tick, tick * 0.1, DRONE, flags
        f.own_position_m[:] = (1.0, 2.0, 3.0)
        f.neighbour_count = 2
        for k, (nid, rel) in enumerate([(5, (0.5, 0.0, 0.0)), (9, (0.0, -1.0, 0.25))]):
            f.neighbours[k].id = nid
            f.neighbours[k].relative_position_m[:] = rel
        self.sense.send_copy(f)
        self.sense_notifier.notify()

    def command(self) -> wire.Command:
        def take():
            # As the real world does while it waits: a new subscriber gets the map's history.
            self.map.update_connections()
            s = self.cmd.receive()
            if s is None:
                return None
            c = wire.Command.from_buffer_copy(s.payload().contents)
            s.delete()
            return c

        return wait_for(take, "a command")

    def flight_command(self) -> wire.Command:
        while True:
            c = self.command()
            if c.tick != wire.HELLO_TICK:
                return c


@pytest.fixture(params=["native", "python"])
def loop(request, monkeypatch):
    """Every test flies both agent loops: the native one (silent_swarm._engine) and the
    pure-Python one, which must behave alike."""
    monkeypatch.setenv(agent.LOOP_ENV, request.param)
    return request.param


@pytest.fixture
def world(loop):
    run_id = f"pytest-{os.getpid()}"
    w = FakeWorld(run_id)
    yield w
    w.close()
    shutil.rmtree(agent.run_root(run_id), ignore_errors=True)
    for f in os.listdir("/dev/shm"):
        if f.startswith(f"swarm_{run_id}_"):
            os.unlink(os.path.join("/dev/shm", f))


def start_agent(world, policy=POLICY):
    p = subprocess.Popen(
        [sys.executable, "-X", "faulthandler", "-c", policy, "--run", world.run_id, "--id", str(DRONE)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    p.stdin.write(TOKEN_LINE)
    p.stdin.close()
    return p


def finish(p, world=None, limit_s=20.0):
    try:
        # Keep serving the map's history while the agent may still be attaching.
        wait_for(lambda: world and world.map.update_connections() or p.poll(), "the agent's exit", limit_s)
        return p.wait(), p.stderr.read()
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()


def test_hello_frames_replay_and_stop(world):
    p = start_agent(world)
    try:
        hello = world.command()
        assert (hello.tick, hello.drone, tuple(hello.token)) == (wire.HELLO_TICK, DRONE, TOKEN)
        ids = wait_for(lambda: world.wake.try_wait() or None, "the HELLO's wake-up")
        assert [i.id.as_value for i in ids] == [DRONE]
        answers = {}
        for tick in (0, 1, 2):
            world.frame(tick)
            c = world.flight_command()
            assert c.tick == tick and c.drone == DRONE and tuple(c.token) == TOKEN
            answers[tick] = c
        c = answers[0]
        # own + sum of relative positions; the goal as default bend; the policy's fields.
        assert list(c.velocity_mps) == [1.5, 1.0, 3.25]
        assert list(c.bend_m) == [55.0, 15.0, 5.0]
        assert (c.status, c.alpha_mps, c.slack) == (7, 1.0, 14.0)
        assert 0 < c.agent_receive_ns <= c.agent_done_ns <= time.clock_gettime_ns(time.CLOCK_MONOTONIC)
        # A world restarted from a checkpoint re-sends tick 1: the same answer, no new call.
        world.frame(1)
        again = world.flight_command()
        assert (again.tick, again.alpha_mps) == (1, answers[1].alpha_mps)
        world.frame(3)
        assert world.flight_command().alpha_mps == 4.0, "the policy saw ticks 0..3 once each"
        world.frame(4, flags=wire.FRAME_STOP)
        code, err = finish(p)
        assert code == 0, err
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
        sys.stderr.write(p.stderr.read())


def test_a_nan_answer_ends_the_agent_naming_the_drone(world):
    p = start_agent(world)
    world.command()
    world.frame(66)
    code, err = finish(p, world)
    assert code == 1
    assert "silent_swarm: error: drone 3: tick 66: velocity_mps must be finite" in err


def test_a_second_agent_for_the_drone_is_refused(world):
    first = start_agent(world)
    try:
        world.command()
        second = start_agent(world)
        code, err = finish(second, world)
        assert code == 3, err
        assert "silent_swarm: error: drone 3 is already flying" in err
    finally:
        world.frame(0, flags=wire.FRAME_STOP)
        finish(first, world)


def test_no_token_is_bad_input(world):
    p = subprocess.Popen(
        [sys.executable, "-X", "faulthandler", "-c", POLICY, "--run", world.run_id, "--id", str(DRONE)],
        stdin=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    code, err = finish(p)
    assert code == 2
    assert "no session token on stdin" in err and "stdin is empty" in err


PLAIN_POLICY = """
import silent_swarm
def policy(obs):
    if obs.tick == 0:  # a tuple, no bend: the goal
        return silent_swarm.Command(velocity_mps=(1.5, -0.25, 0.0), status=3, alpha_mps=0.5)
    if obs.tick == 1:  # lists, a bend of its own
        return silent_swarm.Command(velocity_mps=[0.1, 0.2, 0.3], bend_m=[1.0, 2.0, 3.0], slack=0.75)
    if obs.tick == 2:  # just the velocity, ints inside
        return (1, 2, 3)
    return silent_swarm.Command(velocity_mps=(0.0, 0.0, 0.0), status=True)  # a bool status
silent_swarm.run(policy)
"""


def test_plain_answers_go_on_the_wire_as_given_and_a_bool_status_is_refused(world):
    """The native loop's fast path takes plain answers (tuples or lists of floats, an int
    status): the same wire fields as the checked path, which takes the rest."""
    p = start_agent(world, PLAIN_POLICY)
    try:
        world.command()
        expected = {
            0: ([1.5, -0.25, 0.0], [55.0, 15.0, 5.0], 3, 0.5, 0.0),
            1: ([0.1, 0.2, 0.3], [1.0, 2.0, 3.0], 0, 0.0, 0.75),
            2: ([1.0, 2.0, 3.0], [55.0, 15.0, 5.0], 0, 0.0, 0.0),
        }
        for tick, (v, b, status, alpha, slack) in expected.items():
            world.frame(tick)
            c = world.flight_command()
            assert c.tick == tick
            assert (list(c.velocity_mps), list(c.bend_m)) == (v, b)
            assert (c.status, c.alpha_mps, c.slack, c.bend_count) == (status, alpha, slack, 0)
        world.frame(3)
        code, err = finish(p, world)
        assert code == 1
        assert "drone 3: tick 3: status must be an integer in 0..2**32, got True" in err
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
