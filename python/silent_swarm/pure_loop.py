"""The agent SDK's pure-Python loop, on the `iceoryx2` wheel: what the native loop
(`silent_swarm._engine.fly_agent`, the built-in agent's own loop) does, for a package without
the extension or with `SILENT_SWARM_LOOP=python` (`agent.fly` chooses). Imported only then, so
the native loop never loads iceoryx2's Python package."""

import ctypes
import os
import sys
import time
from typing import Any, Callable, Optional

import iceoryx2 as iox2
import numpy as np

from . import wire
from .agent import (
    HELLO_EVERY_MAX_S,
    HELLO_EVERY_S,
    SwarmError,
    cmd_service,
    map_service,
    run_config,
    sense_service,
    tick_service,
    wake_service,
)
from .field import ObstacleField
from .map import DroneMap, MapError, decode_map
from .policy import Observation, policy_raised, to_wire_fields


class _Refused(Exception):
    pass


def _retry(deadline: float, f: Callable[[], Any]) -> Any:
    """Retries `f` until it succeeds or the deadline passes (the world may still be starting);
    a refusal for lack of slots is final at once."""
    backoff = 0.002
    while True:
        try:
            return f()
        except Exception as e:  # iceoryx2's errors are plain Exceptions carrying the Rust Debug text
            detail = f"{type(e).__name__}: {e}"
            if "ExceedsMax" in detail:
                raise _Refused(detail) from None
            if time.monotonic() >= deadline:
                raise TimeoutError(detail) from None
            # A thousand agents polling every few ms would slow the world's startup down.
            time.sleep(backoff)
            backoff = min(backoff * 2, 0.1)


class _Ports:
    def __init__(self, node: Any, run_id: str, drone: int, deadline: float, attach_timeout_s: float):
        def opened(channel: str, f: Callable[[], Any]) -> Any:
            try:
                return _retry(deadline, f)
            except _Refused as e:
                raise self._taken(drone, channel, e) from None
            except TimeoutError:
                raise SwarmError(
                    f"drone {drone}: the world's channels did not appear within "
                    f"{attach_timeout_s:.1f} s (is a world running for run {run_id}?)"
                ) from None

        def port(channel: str, f: Callable[[], Any]) -> Any:
            try:
                return f()
            except Exception as e:
                raise self._taken(drone, channel, f"{type(e).__name__}: {e}") from None

        sense_name = iox2.ServiceName.new(sense_service(drone))
        cmd_name = iox2.ServiceName.new(cmd_service(drone))
        wake_name = iox2.ServiceName.new(wake_service(drone))
        tick_name = iox2.ServiceName.new(tick_service(drone))
        # Same order as the built-in agent: claim the drone's own channels first.
        sense_svc = opened(
            "sense", lambda: node.service_builder(sense_name).publish_subscribe(wire.SenseFrame).open()
        )
        self.sense = port("sense", lambda: sense_svc.subscriber_builder().create())
        tick_event = opened("tick event", lambda: node.service_builder(tick_name).event().open())
        try:
            self.listener = tick_event.listener_builder().create()
        except Exception as e:
            raise SwarmError(f"drone {drone}: iceoryx2: tick listener failed: {e}") from None
        cmd_svc = opened("cmd", lambda: node.service_builder(cmd_name).publish_subscribe(wire.Command).open())
        self.cmd = port("cmd", lambda: cmd_svc.publisher_builder().create())
        wake_event = opened("wake event", lambda: node.service_builder(wake_name).event().open())
        try:
            self.wake = wake_event.notifier_builder().default_event_id(iox2.EventId.new(drone)).create()
        except Exception as e:
            raise SwarmError(f"drone {drone}: iceoryx2: wake notifier failed: {e}") from None

    @staticmethod
    def _taken(drone: int, channel: str, detail: Any) -> SwarmError:
        return SwarmError(
            f"drone {drone} is already flying: its {channel} channel has no free slot "
            f"(refused by iceoryx2: {detail})"
        )


def _receive_map(node: Any, run_id: str, drone: int, deadline: float, attach_timeout_s: float):
    """The map (history 1) and its subscriber, which must stay alive for the whole run: the
    world counts map subscribers to know that every agent has its map."""
    no_world = SwarmError(
        f"drone {drone}: the world's map did not appear within {attach_timeout_s:.1f} s "
        f"(is a world running for run {run_id}?)"
    )
    name = iox2.ServiceName.new(map_service(drone))
    try:
        svc = _retry(
            deadline,
            lambda: node.service_builder(name).publish_subscribe(iox2.Slice[ctypes.c_uint8]).open(),
        )
    except (_Refused, TimeoutError):
        raise no_world from None
    sub = svc.subscriber_builder().create()
    while True:
        sample = sub.receive()
        if sample is not None:
            data = bytes(sample.payload().as_memory_view())
            sample.delete()
            try:
                return decode_map(data, drone), sub
            except MapError as e:
                raise SwarmError(str(e)) from None
        if time.monotonic() >= deadline:
            raise no_world
        time.sleep(0.002)


class _Answered:
    """The commands already sent, by tick (agent/src/answered.rs): a world restarted from a
    checkpoint gets the same answers for the ticks it sends again, so the policy sees every
    tick once. Slot `tick % capacity`; capacity `window + 1`, at most `max_ticks`. A command
    is kept as its checked fields `(velocity, bend, status, alpha, slack)`."""

    def __init__(self, window: int, max_ticks: int):
        self.capacity = min(window + 1, max(max_ticks, 1))
        self.slots: list = [None] * min(self.capacity, 4096)

    def get(self, tick: int) -> Optional[tuple]:
        k = tick % self.capacity
        c = self.slots[k] if k < len(self.slots) else None
        return c[1] if c is not None and c[0] == tick else None

    def insert(self, tick: int, fields: tuple) -> None:
        k = tick % self.capacity
        if k >= len(self.slots):
            self.slots.extend([None] * (k + 1 - len(self.slots)))
        self.slots[k] = (tick, fields)


class _CommandSender:
    """Writes a command straight into a loaned sample with one `struct.pack_into` and sends it.

    `Publisher.send_copy` of the wheel re-checks the payload type's size and alignment on
    every call and copies from a ctypes object: about 6 000 interpreter instructions more per
    tick. The checks hold once the service opened (iceoryx2 compared type name, size and
    alignment then), so they are not repeated. Falls back to `send_copy` if the wheel lacks
    the private `__assume_init` (another iceoryx2 version than the pinned one).
    """

    def __init__(self, publisher: Any, drone: int, token: tuple):
        self.publisher, self.drone, self.token = publisher, drone, token
        self.buffer_type = ctypes.c_char * wire.COMMAND_PACK.size
        self.fast = True

    def send(self, tick: int, fields: tuple, receive_ns: int) -> None:
        (vx, vy, vz), (bx, by, bz), status, alpha, slack = fields
        values = (
            (tick, vx, vy, vz, bx, by, bz, self.drone, status, receive_ns, _now_ns(), alpha, slack)
            + self.token
            + wire.NO_LATER_BENDS
        )
        if self.fast:
            sample = self.publisher.loan_uninit()
            wire.COMMAND_PACK.pack_into(self.buffer_type.from_address(sample.payload_ptr), 0, *values)
            assume_init = getattr(sample, "__assume_init", None)
            if assume_init is not None:
                assume_init().send()
                return
            self.fast = False
        self.publisher.send_copy(wire.Command.from_buffer_copy(wire.COMMAND_PACK.pack(*values)))


def _header(ptr: int) -> tuple:
    return wire.FRAME_HEADER.unpack(ctypes.string_at(ptr, wire.FRAME_HEADER.size))


def _observation(ptr: int, header: tuple, drone: int, drone_map: DroneMap, field: ObstacleField) -> Observation:
    """The frame at `ptr` decoded: two copies out of shared memory (header, the k neighbours
    in use), then numpy arrays the policy owns. About 5 µs, a third of the ctypes field reads."""
    tick, sim_time_s, _send_ns, px, py, pz, _drone, count, dropped, flags = header
    k = min(count, wire.MAX_NEIGHBOURS)
    raw = ctypes.string_at(ptr + wire.NEIGHBOURS_OFFSET, k * wire.NEIGHBOUR_DTYPE.itemsize)
    nbrs = np.frombuffer(raw, dtype=wire.NEIGHBOUR_DTYPE, count=k)
    return Observation(
        tick=tick,
        sim_time_s=sim_time_s,
        own_position_m=np.array((px, py, pz), dtype=np.float64),
        neighbour_ids=nbrs["id"].copy(),
        neighbour_relative_m=nbrs["relative_position_m"].reshape(k, 3).copy(),
        neighbours_dropped=dropped,
        arrived=bool(flags & wire.FRAME_ARRIVED),
        drone=drone,
        map=drone_map,
        field=field,
    )


def _now_ns() -> int:
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


def fly_pure(
    policy: Callable[[Observation], Any],
    run_id: str,
    i: int,
    token: tuple,
    attach_timeout_s: float,
    idle_timeout_s: float,
) -> None:
    """Flies drone `i` of run `run_id` with `policy` until the run ends; raises `SwarmError`
    or `PolicyFailed` (`agent.fly` has read the token and announced the SDK)."""
    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    node = (
        iox2.NodeBuilder.new()
        .name(iox2.NodeName.new(f"agent-{i}"))
        .config(run_config(run_id, i))
        .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
        .create(iox2.ServiceType.Ipc)
    )
    deadline = time.monotonic() + attach_timeout_s
    ports = _Ports(node, run_id, i, deadline, attach_timeout_s)
    hello = wire.hello(i, token)

    def say_hello() -> None:
        try:
            ports.cmd.send_copy(hello)
            ports.wake.notify()
        except Exception:
            pass  # the world may not listen yet; the HELLO is repeated

    say_hello()
    last_hello = time.monotonic()
    drone_map, map_subscriber = _receive_map(node, run_id, i, deadline, attach_timeout_s)
    checkpoint_every = min(drone_map.checkpoint_every_ticks, 1 << 20)
    answered = _Answered(2 * checkpoint_every + 16, drone_map.max_ticks)
    yield_s = drone_map.wake_yield_us / 1e6
    goal_m = drone_map.goal.centre_m
    obstacle_field = ObstacleField.from_map(drone_map)
    sender = _CommandSender(ports.cmd, i, token)
    last_frame = time.monotonic()
    hello_every_s = HELLO_EVERY_S
    while True:
        # Drain first, then sleep: a notification landing in between is kept by the listener.
        latest, receive_ns = None, 0
        while True:
            s = ports.sense.receive()
            if s is None:
                break
            if latest is not None:
                latest.delete()  # release older frames at once; only the newest is answered
            latest, receive_ns = s, _now_ns()
        if latest is not None:
            last_frame = time.monotonic()
            hello_every_s = HELLO_EVERY_S
            ptr = latest.payload_ptr
            header = _header(ptr)
            tick, flags = header[0], header[9]
            if flags & wire.FRAME_STOP:
                latest.delete()
                del map_subscriber
                return
            fields = answered.get(tick)
            if fields is None:
                obs = _observation(ptr, header, i, drone_map, obstacle_field)
                latest.delete()
                try:
                    decision = policy(obs)
                except Exception as e:
                    raise policy_raised(i, tick, e) from e
                fields = to_wire_fields(decision, i, tick, goal_m)
                answered.insert(tick, fields)
            else:
                latest.delete()
            sender.send(tick, fields, receive_ns)
            try:
                ports.wake.notify()
            except Exception:
                pass
            continue
        now = time.monotonic()
        # No frames: a restarted world, or a re-admission after a stall, needs a new HELLO.
        if now - last_frame > HELLO_EVERY_S and now - last_hello > hello_every_s:
            say_hello()
            last_hello = now
            hello_every_s = min(2 * hello_every_s, HELLO_EVERY_MAX_S)
        if now - last_frame > idle_timeout_s:
            print(
                f"silent_swarm: drone {i}: no frame for {idle_timeout_s:.1f} s; the world is gone, exiting",
                file=sys.stderr,
            )
            return
        if yield_s > 0 and _poll_with_yield(ports.sense, yield_s):
            try:
                ports.listener.try_wait()  # drop the wake-up the world sent with that frame
            except Exception:
                pass
            continue
        try:
            ports.listener.timed_wait(iox2.Duration.from_millis(int(hello_every_s * 1000)))
        except Exception as e:
            # SIGCONT after a stall (fault injection) interrupts the wait: just go on.
            if "Interrupt" not in str(e):
                raise SwarmError(f"drone {i}: iceoryx2: wait for frame failed: {e}") from None


def _poll_with_yield(sub: Any, window_s: float) -> bool:
    start = time.monotonic()
    while time.monotonic() - start < window_s:
        if sub.has_samples():
            return True
        os.sched_yield()
    return False
