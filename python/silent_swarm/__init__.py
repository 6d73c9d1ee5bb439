"""Silent Swarm's Python SDK: write a drone's agent as `policy(observation) -> Command`.

    import silent_swarm

    def policy(obs):
        return silent_swarm.Command(velocity_mps=[0.0, 0.0, 0.0])

    silent_swarm.run(policy)

See python/README.md for the contract.
"""

from .agent import BadInput, SwarmError, fly, run, run_config
from .field import ObstacleField, SegmentClearance
from .map import (
    Box,
    Cylinder,
    DroneMap,
    FirstOrderLag,
    Ideal,
    MapArena,
    MapError,
    MapGoal,
    MapPolicy,
    Sphere,
    decode_map,
)
from .policy import Command, Observation, PolicyFailed
from .wire import (
    STATUS_BEND,
    STATUS_INFEASIBLE,
    STATUS_NO_PATH,
    STATUS_SLACK,
    STATUS_SOLVER_FAILED,
    STATUS_STRAIGHT,
)

__all__ = [
    "BadInput",
    "Box",
    "Command",
    "Cylinder",
    "DroneMap",
    "FirstOrderLag",
    "Ideal",
    "MapArena",
    "MapError",
    "MapGoal",
    "MapPolicy",
    "Observation",
    "ObstacleField",
    "PolicyFailed",
    "SegmentClearance",
    "Sphere",
    "SwarmError",
    "STATUS_BEND",
    "STATUS_INFEASIBLE",
    "STATUS_NO_PATH",
    "STATUS_SLACK",
    "STATUS_SOLVER_FAILED",
    "STATUS_STRAIGHT",
    "decode_map",
    "fly",
    "run",
    "run_config",
]
