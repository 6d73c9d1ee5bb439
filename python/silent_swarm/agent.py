"""The agent loop: `run(policy)` does exactly what the built-in agent (agent/src/node.rs) does,
with a Python policy in place of the Rust one.

Order of a run: make the process non-dumpable, read the session token (first stdin line),
open drone i's sense subscriber, cmd publisher, `drone/<i>/wake` notifier and `drone/<i>/tick`
listener on one node (in the drone's own folder, `drone_config`), send the HELLO (repeated every 100 ms while no frame comes),
receive the map, then answer the newest frame of every wake-up until a FRAME_STOP frame
(exit 0) or no frame for `idle_timeout_s` (the world is gone).
"""

import argparse
import ctypes
import gc
import json
import os
import platform
import sys
import time
from typing import Any, Callable, Optional

import numpy as np

from . import wire
from .field import ObstacleField
from .map import DroneMap, MapError, decode_map
from .policy import Observation, PolicyFailed, to_wire_fields

PROTOCOL_PREFIX = f"swarm/v{wire.PROTOCOL_VERSION}"
# What starts the SDK's announcement line in the agent's log (the Rust SDK writes the same,
# `swarm_runtime::provenance::user_code::SDK_PREFIX`); the orchestrator reads it after the run.
SDK_PREFIX = "silent-swarm-sdk: "
MAX_RUN_ID_LEN = 24
HELLO_EVERY_S = 0.1
# Each repeated HELLO waits twice as long, up to this (as the built-in agent does).
HELLO_EVERY_MAX_S = 1.6
PR_SET_DUMPABLE = 4
PR_SET_PDEATHSIG = 1
SIGKILL = 9


class SwarmError(Exception):
    """The agent could not run; `exit_code` is 2 for bad input, 3 for a run it could not fly."""

    exit_code = 3


class BadInput(SwarmError):
    exit_code = 2


def sense_service(drone: int) -> str:
    return f"{PROTOCOL_PREFIX}/drone/{drone}/sense"


def cmd_service(drone: int) -> str:
    return f"{PROTOCOL_PREFIX}/drone/{drone}/cmd"


def map_service(drone: int) -> str:
    return f"{PROTOCOL_PREFIX}/drone/{drone}/map"


def wake_service(drone: int) -> str:
    """Drone i's wake-up: the agent notifies after each command, only the world listens."""
    return f"{PROTOCOL_PREFIX}/drone/{drone}/wake"


def tick_service(drone: int) -> str:
    """Drone i's wake-up per tick: only the world notifies, the agent listens."""
    return f"{PROTOCOL_PREFIX}/drone/{drone}/tick"


SHM = "/dev/shm/"


def run_root(run_id: str) -> str:
    """The run's folder of the host (world/protocol/src/services.rs `run_root`)."""
    runs = os.environ.get("SWARM_RUNS_ROOT") or f"/dev/shm/ssw-{os.geteuid()}"
    return f"{runs.rstrip('/')}/{run_id}/"


def drone_layout(run_id: str, drone: int) -> tuple:
    """(root path, folder under it) of drone i's iceoryx2 files (`DroneLayout::agent`):
    SWARM_DRONE_ROOT and SWARM_DRONE_DIR as the orchestrator set them (in a sandbox the root is
    the drone's folder, which the agent also sees as /dev/shm), else the flat layout: root
    /dev/shm/ and the drone's folder below it."""
    root, sub = os.environ.get("SWARM_DRONE_ROOT"), os.environ.get("SWARM_DRONE_DIR")
    if root and sub:
        return root, sub
    folder = f"{run_root(run_id)}d{drone}"
    if not folder.startswith(SHM):
        raise BadInput(f"the drone folder {folder} is not under /dev/shm (unset SWARM_RUNS_ROOT)")
    return SHM, folder[len(SHM):]


def run_config(run_id: str, drone: int) -> Any:
    """Drone i's iceoryx2 config, as world/protocol/src/services.rs `DroneLayout::config`
    builds it: the defaults (never a config file), prefix `swarm_<id>_`, root path and service
    and node folders of the drone's layout (`drone_layout`), and no dead-node scans on node
    creation or service open."""
    if (
        not run_id
        or len(run_id) > MAX_RUN_ID_LEN
        or not all(c.isascii() and (c.isalnum() or c in "-_") for c in run_id)
    ):
        raise BadInput(
            f"run id {run_id!r} is not usable as an iceoryx2 prefix "
            f"(use at most {MAX_RUN_ID_LEN} letters, digits, '-' and '_')"
        )
    import iceoryx2 as iox2

    config = iox2.config.default()
    g = config.global_cfg
    g.prefix = iox2.FileName.new(f"swarm_{run_id}_")
    root, sub = drone_layout(run_id, drone)
    g.root_path = iox2.Path.new(root)
    g.service.directory = iox2.Path.new(f"{sub}/services")
    g.node.directory = iox2.Path.new(f"{sub}/nodes")
    g.node.cleanup_dead_nodes_on_creation = False
    g.service.cleanup_dead_nodes_on_open = False
    g.node.cleanup_dead_nodes_on_destruction = False
    return config


def harden() -> None:
    """prctl(PR_SET_DUMPABLE, 0): other same-uid processes can no longer read this process's
    memory, descriptors or environment through /proc, nor ptrace it (before the token).
    Also PR_SET_PDEATHSIG = SIGKILL, as swarm sets for its direct children: an agent started
    through a wrapper (`sh -c`) dies with that wrapper instead of idling on."""
    parent = os.getppid()
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_DUMPABLE, 0, 0, 0, 0)
    libc.prctl(PR_SET_PDEATHSIG, SIGKILL, 0, 0, 0)
    if os.getppid() != parent:
        os._exit(1)  # the parent died before the death signal was armed


def take_token() -> tuple:
    """Hardens the process, then reads the token line from stdin, byte by byte up to the
    newline (nothing after it is consumed)."""
    harden()
    if os.isatty(0):
        raise BadInput("no session token on stdin: agents are started by swarm run (stdin is a terminal)")
    buf = b""
    while len(buf) < 33:
        try:
            b = os.read(0, 1)
        except InterruptedError:
            continue
        except OSError as e:
            raise BadInput(f"no session token on stdin: agents are started by swarm run ({e})") from None
        if not b:
            break
        buf += b
        if b == b"\n":
            break
    token = wire.parse_token(buf.decode("ascii", "replace"))
    if token is None:
        detail = "stdin is empty" if not buf else f"expected 32 lowercase hex digits, read {len(buf)} bytes"
        raise BadInput(f"no session token on stdin: agents are started by swarm run ({detail})")
    return token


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
        import iceoryx2 as iox2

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
    import iceoryx2 as iox2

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


def _args(run_id: Optional[str], drone: Optional[int], argv: Optional[list]) -> tuple:
    parser = argparse.ArgumentParser(add_help=False)
    parser.add_argument("--run")
    parser.add_argument("--id")
    known, _ = parser.parse_known_args(sys.argv[1:] if argv is None else argv)
    run_id = run_id or known.run or os.environ.get("SWARM_RUN")
    raw = drone if drone is not None else (known.id if known.id is not None else os.environ.get("SWARM_DRONE"))
    if not run_id:
        raise BadInput("no run id: pass --run RUN (swarm run substitutes {run}) or set SWARM_RUN")
    if raw is None:
        raise BadInput("no drone id: pass --id ID (swarm run substitutes {id}) or set SWARM_DRONE")
    try:
        drone_id = int(raw)
        if not 0 <= drone_id < 4096:
            raise ValueError
    except ValueError:
        raise BadInput(f"drone id {raw!r} is not a number in 0..4095") from None
    return run_id, drone_id


def announcement(loop: str = "python") -> str:
    """The line `fly` writes to stderr (the agent's log) before anything else: the SDK's name
    and version, and which agent loop flies (`native` or `python`), for the run's
    provenance."""
    from . import __version__

    body = {"sdk": "python", "version": __version__, "python": platform.python_version(), "loop": loop}
    return SDK_PREFIX + json.dumps(body, separators=(",", ":"))


def fly(
    policy: Callable[[Observation], Any],
    *,
    run: Optional[str] = None,
    drone: Optional[int] = None,
    argv: Optional[list] = None,
    attach_timeout_s: float = 30.0,
    idle_timeout_s: float = 120.0,
) -> None:
    """The agent loop; raises `SwarmError` (the agent could not fly) or `PolicyFailed`.

    The native loop (`silent_swarm._engine`, the built-in agent's own loop calling `policy`)
    flies where the extension is built, the pure-Python one below otherwise or with
    `SILENT_SWARM_LOOP=python`: the same protocol, observations, checks and errors."""
    run_id, i = _args(run, drone, argv)
    native = native_loop()
    token = take_token()
    try:
        print(announcement("python" if native is None else "native"), file=sys.stderr, flush=True)
    except OSError:
        pass  # a closed stderr: the log is for the record only
    # Everything imported so far (numpy alone makes some 100 000 objects) lives until the
    # end: out of the collector's sight, a collection per tick's garbage scans only that.
    gc.freeze()
    if native is not None:
        native(policy, run_id, i, token, attach_timeout_s, idle_timeout_s)
        return
    import iceoryx2 as iox2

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
                    raise PolicyFailed(f"drone {i}: the policy raised at tick {tick}: {type(e).__name__}: {e}") from e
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


#: `python` flies the pure-Python loop even where the native one is built; `native` requires
#: the native one; unset or empty: native when built.
LOOP_ENV = "SILENT_SWARM_LOOP"


def native_loop() -> Optional[Callable[..., None]]:
    """The native agent loop (`silent_swarm._engine.fly_agent`), or None for the pure-Python
    one: the extension is not built, or `SILENT_SWARM_LOOP=python`."""
    choice = os.environ.get(LOOP_ENV, "")
    if choice == "python":
        return None
    if choice not in ("", "native"):
        raise BadInput(f"{LOOP_ENV}={choice!r} is not a loop: use native or python")
    try:
        from ._engine import fly_agent
    except ImportError as e:
        if choice == "native":
            raise BadInput(f"{LOOP_ENV}=native, but silent_swarm._engine is not built ({e}); pip install ./python builds it") from None
        return None
    return fly_agent


def _poll_with_yield(sub: Any, window_s: float) -> bool:
    start = time.monotonic()
    while time.monotonic() - start < window_s:
        if sub.has_samples():
            return True
        os.sched_yield()
    return False


def run(policy: Callable[[Observation], Any], *, run: Optional[str] = None, drone: Optional[int] = None) -> None:
    """Flies one drone with `policy(observation) -> Command` until the run ends, then returns.

    The run id and drone id come from `run`/`drone`, else `--run RUN --id ID` on the command
    line, else `SWARM_RUN` / `SWARM_DRONE`. On an error the process exits with one line on
    stderr naming the drone: 2 for bad input (arguments, token), 3 when it could not fly
    (no world, channels taken), 1 when the policy raised or returned a bad command.
    """
    try:
        fly(policy, run=run, drone=drone)
    except SwarmError as e:
        print(f"silent_swarm: error: {e}", file=sys.stderr)
        sys.exit(e.exit_code)
    except PolicyFailed as e:
        import traceback

        traceback.print_exception(type(e), e, e.__traceback__, file=sys.stderr)
        print(f"silent_swarm: error: {e}", file=sys.stderr)
        sys.exit(1)
