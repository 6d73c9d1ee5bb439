"""The agent: `run(policy)` flies one drone with a Python policy as the built-in agent
(agent/src/node.rs) would.

Here: the run and drone ids, the token (first stdin line, after the process is made
non-dumpable), the SDK's announcement, and the choice of loop: the native one
(`silent_swarm._engine.fly_agent`, the built-in agent's own loop) where the extension is
built, else the pure-Python one (`pure_loop`). Both open drone i's sense subscriber, cmd
publisher and wake-ups in the drone's own folder (`run_config`), send the HELLO (repeated
while no frame comes), receive the map, then answer the newest frame of every wake-up until
a FRAME_STOP frame (exit 0) or no frame for `idle_timeout_s` (the world is gone).
"""

import argparse
import ctypes
import gc
import json
import os
import platform
import sys
from typing import Any, Callable, Optional

from . import wire
from .policy import Observation, PolicyFailed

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
    from .pure_loop import fly_pure

    fly_pure(policy, run_id, i, token, attach_timeout_s, idle_timeout_s)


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
