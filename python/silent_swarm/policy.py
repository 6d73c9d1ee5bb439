"""What a Python policy sees (`Observation`) and answers (`Command`), and the check of the
answer: a bad command (NaN, wrong shape, wrong type) is an error naming the drone and the
tick, never a silent NaN on the wire."""

import math
from dataclasses import dataclass
from typing import Any, Optional, Sequence

import numpy as np

from .field import ObstacleField
from .map import DroneMap


@dataclass
class Observation:
    """One sense frame, decoded. Arrays are fresh copies the policy may keep or modify."""

    tick: int
    sim_time_s: float
    #: Own position, metres, shape (3,), float64.
    own_position_m: np.ndarray
    #: Ids of the neighbours in range, nearest first (ties by id), shape (k,), uint32.
    neighbour_ids: np.ndarray
    #: Neighbour position minus own position, metres, shape (k, 3), float64.
    neighbour_relative_m: np.ndarray
    #: Neighbours in range that did not fit in the frame (the farthest ones).
    neighbours_dropped: int
    #: True once this drone has arrived (it is landing).
    arrived: bool
    #: This drone's id.
    drone: int
    #: This drone's map (the same object every tick).
    map: DroneMap
    #: The map's obstacles as queryable shapes, Rust's `context.field` (the same object every tick).
    field: ObstacleField


@dataclass
class Command:
    """A policy's answer. Only `velocity_mps` is required.

    `bend_m`: the point the drone flies toward (default: the goal centre, as when flying
    straight); `status`: `STATUS_*` bits; `alpha_mps`: speed along the own direction;
    `slack`: slack the policy's optimisation needed.
    """

    velocity_mps: Sequence[float]
    bend_m: Optional[Sequence[float]] = None
    status: int = 0
    alpha_mps: float = 0.0
    slack: float = 0.0


class PolicyFailed(Exception):
    """The policy raised, or answered something that is not a valid command."""


def policy_raised(drone: int, tick: int, error: BaseException) -> PolicyFailed:
    """The error of a policy that raised `error` at `tick`, named as both agent loops name
    it (the caller makes `error` its cause)."""
    return PolicyFailed(f"drone {drone}: the policy raised at tick {tick}: {type(error).__name__}: {error}")


def _vec3(value: Any, what: str, drone: int, tick: int) -> tuple:
    # Fast path (most answers): a tuple or list of three Python floats. `v - v == 0.0` is
    # False exactly for NaN and ±inf, so this is the same check as math.isfinite, cheaper.
    if type(value) in (tuple, list) and len(value) == 3:
        x, y, z = value
        if type(x) is float and type(y) is float and type(z) is float and x - x == 0.0 and y - y == 0.0 and z - z == 0.0:
            return (x, y, z)
    # Plain Python floats and math.isfinite: a few µs cheaper per tick than numpy here.
    if isinstance(value, np.ndarray):
        if value.shape != (3,):
            raise PolicyFailed(f"drone {drone}: tick {tick}: {what} must have shape (3,), got shape {value.shape}")
        value = value.tolist()
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        shape = f"{len(value)} items" if isinstance(value, (list, tuple)) else type(value).__name__
        raise PolicyFailed(f"drone {drone}: tick {tick}: {what} must be 3 numbers, got {shape}")
    try:
        if any(isinstance(c, (bool, str, bytes)) for c in value):
            raise TypeError
        x, y, z = float(value[0]), float(value[1]), float(value[2])
    except (TypeError, ValueError):
        raise PolicyFailed(f"drone {drone}: tick {tick}: {what} must be 3 numbers, got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        raise PolicyFailed(f"drone {drone}: tick {tick}: {what} must be finite, got {[x, y, z]}")
    return (x, y, z)


def _finite(value: Any, what: str, drone: int, tick: int) -> float:
    if type(value) is float and value - value == 0.0:
        return value
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise PolicyFailed(f"drone {drone}: tick {tick}: {what} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise PolicyFailed(f"drone {drone}: tick {tick}: {what} must be finite, got {v}")
    return v


def to_wire_fields(decision: Any, drone: int, tick: int, goal_m: Sequence[float]) -> tuple:
    """(velocity, bend, status, alpha, slack) of a policy's answer: a `Command`, or just a
    velocity (3 numbers), checked."""
    if not isinstance(decision, Command):
        if isinstance(decision, (list, tuple, np.ndarray)):
            decision = Command(velocity_mps=decision)
        else:
            raise PolicyFailed(
                f"drone {drone}: tick {tick}: the policy must return a silent_swarm.Command "
                f"or 3 numbers, got {type(decision).__name__}"
            )
    velocity = _vec3(decision.velocity_mps, "velocity_mps", drone, tick)
    bend = _vec3(goal_m if decision.bend_m is None else decision.bend_m, "bend_m", drone, tick)
    status = decision.status
    if isinstance(status, bool) or not isinstance(status, (int, np.integer)) or not 0 <= int(status) < 2**32:
        raise PolicyFailed(f"drone {drone}: tick {tick}: status must be an integer in 0..2**32, got {status!r}")
    alpha = _finite(decision.alpha_mps, "alpha_mps", drone, tick)
    slack = _finite(decision.slack, "slack", drone, tick)
    return velocity, bend, int(status), alpha, slack
