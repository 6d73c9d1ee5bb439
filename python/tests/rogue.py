"""A rogue for tests/tests/python.rs: `rogue.py RUN DRONE` tries to fly DRONE (already flown
by its rightful agent) and then to take each of its channels, its wake-up's listener and its
tick's notifier, one port at a time, in the flat layout (the run flies `--isolation off`, where
these API checks are the only guard). Prints one line per attempt; exits 0 only if all were
refused."""

import ctypes
import sys

import iceoryx2 as iox2

from silent_swarm import SwarmError, agent, fly, wire

run_id, drone = sys.argv[1], int(sys.argv[2])
granted = []


def attempt(what, f):
    try:
        f()
    except Exception as e:
        print(f"{what}: refused: {type(e).__name__}: {e}", flush=True)
        return
    granted.append(what)
    print(f"{what}: GRANTED", flush=True)


def as_agent():
    try:
        fly(lambda obs: [0.0, 0.0, 0.0], run=run_id, drone=drone, attach_timeout_s=5.0)
    except SwarmError as e:
        raise RuntimeError(str(e)) from None


iox2.set_log_level(iox2.LogLevel.Fatal)
attempt("agent", as_agent)
# Reported as the drone's agent would be: the refusal text is what the user sees.
node = (
    iox2.NodeBuilder.new()
    .name(iox2.NodeName.new("rogue"))
    .config(agent.run_config(run_id, drone))
    .create(iox2.ServiceType.Ipc)
)
sense = iox2.ServiceName.new(agent.sense_service(drone))
cmd = iox2.ServiceName.new(agent.cmd_service(drone))
dmap = iox2.ServiceName.new(agent.map_service(drone))
wake = iox2.ServiceName.new(agent.wake_service(drone))
attempt(
    "sense subscriber",
    lambda: node.service_builder(sense).publish_subscribe(wire.SenseFrame).open().subscriber_builder().create(),
)
attempt(
    "cmd publisher",
    lambda: node.service_builder(cmd).publish_subscribe(wire.Command).open().publisher_builder().create(),
)
attempt(
    "map subscriber",
    lambda: node.service_builder(dmap)
    .publish_subscribe(iox2.Slice[ctypes.c_uint8])
    .open()
    .subscriber_builder()
    .create(),
)
attempt("wake listener", lambda: node.service_builder(wake).event().open().listener_builder().create())
# Only the world may notify the drone's tick.
tick = iox2.ServiceName.new(agent.tick_service(drone))
attempt("tick notifier", lambda: node.service_builder(tick).event().open().notifier_builder().create())
sys.exit(1 if granted else 0)
