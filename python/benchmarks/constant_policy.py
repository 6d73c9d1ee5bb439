"""A policy that answers the same `Command` every tick: no arithmetic, no reads of the
observation. Flown as agents it measures the agent loop's own per-tick cost (the wake-up of
an interpreter, the `Observation` and its arrays, the answer's check):

    swarm bench --agents 64 --ticks 300 --policies straight \\
        --agent-cmd ".venv/bin/python python/benchmarks/constant_policy.py --run {run} --id {id}"

The drones hover where they start, so the digest differs from the built-in twin's (`digest
= NO` is expected).
"""

import silent_swarm
from silent_swarm import STATUS_STRAIGHT

ANSWER = silent_swarm.Command(velocity_mps=(0.0, 0.0, 0.0), bend_m=(0.0, 0.0, 0.0), status=STATUS_STRAIGHT)


def policy(obs: silent_swarm.Observation) -> silent_swarm.Command:
    return ANSWER


if __name__ == "__main__":
    silent_swarm.run(policy)
