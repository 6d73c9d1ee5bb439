"""A Python agent whose policy raises at tick 5 (tests/tests/python.rs): its drone is lost,
the run completes, and the agent's log names the drone, the tick and the error."""

import silent_swarm


def policy(obs):
    if obs.tick == 5:
        raise RuntimeError("boom")
    return [0.0, 0.0, 0.0]


silent_swarm.run(policy)
