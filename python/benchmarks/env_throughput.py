"""Drone-steps per second of silent_swarm.env's vectorised stepping with a trivial numpy policy.

    python3 python/benchmarks/env_throughput.py                     # 16 environments × 64 drones
    python3 python/benchmarks/env_throughput.py --envs 16 --drones 64 --steps 300 --metrics
    python3 python/benchmarks/env_throughput.py --by-part   # ms per step of each part

One call steps every environment (the engines run with the GIL released, in parallel); the
policy is one numpy expression over the (E, N, 3) arrays. A drone-step is one airborne drone
advanced one tick: landed drones cost almost nothing, so they are not counted, and the
environments are reset every --reset-every steps (default 50) so that the drones are still
in flight (in the default scenario most have landed by tick 100).
"""

import argparse
import os
import time

import numpy as np

from silent_swarm.env import SwarmVecEnv

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--drones", type=int, default=64)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--reset-every", type=int, default=50)
    p.add_argument("--scenario", default=os.path.join(HERE, "..", "..", "scenarios", "default.toml"))
    p.add_argument("--by-part", action="store_true",
                   help="time the engines' step, the resets, the arrays and the policy apart")
    a = p.parse_args()
    vec = SwarmVecEnv(a.scenario, num_envs=a.envs, agents=a.drones, max_ticks=100000)
    obs = vec.reset(seed=1)
    for _ in range(20):  # warm caches and the thread pool
        obs, *_ = vec.step(np.clip(obs["goal_m"] - obs["own_position_m"], -1.0, 1.0))
    if a.by_part:
        by_part(vec, a)
        return
    rates = []
    for _ in range(a.repeats):
        obs = vec.reset(seed=1)
        flown = 0
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        for k in range(a.steps):
            if k and k % a.reset_every == 0:
                obs = vec.reset(seed=1)
            flown += int(obs["active"].sum())
            obs, *_ = vec.step(np.clip(obs["goal_m"] - obs["own_position_m"], -1.0, 1.0))
        wall = time.perf_counter() - t0
        cpu = time.process_time() - cpu0
        rates.append(flown / wall)
        print(f"{a.envs} envs × {a.drones} drones, {a.steps} steps ({flown / (a.envs * a.drones * a.steps):.1%} "
              f"airborne): {wall * 1e3 / a.steps:.3f} ms/step, {rates[-1] / 1e6:.3f} M drone-steps/s "
              f"(CPU {cpu / wall:.2f} cores)")
    print(f"best {max(rates) / 1e6:.3f} M drone-steps/s, median {sorted(rates)[len(rates) // 2] / 1e6:.3f}")


def by_part(vec, a):
    """The same loop as the throughput's, each part timed on its own: the engines' step
    (`VecEngine.step`, the GIL released), the resets, the observation and result arrays,
    and the numpy policy."""
    parts = dict(engines=0.0, resets=0.0, arrays=0.0, policy=0.0)
    steps = 0
    clock = time.perf_counter
    for _ in range(a.repeats):
        obs = vec.reset(seed=1)
        for k in range(a.steps):
            if k and k % a.reset_every == 0:
                t = clock()
                obs = vec.reset(seed=1)
                parts["resets"] += clock() - t
            t = clock()
            actions = np.ascontiguousarray(np.clip(obs["goal_m"] - obs["own_position_m"], -1.0, 1.0))
            parts["policy"] += clock() - t
            t = clock()
            vec.engine.step(actions)
            parts["engines"] += clock() - t
            t = clock()
            result = vec.engine.step_result()
            obs = vec.observation()
            # As SwarmVecEnv.step converts them.
            terminated = result["terminated"].astype(bool)
            truncated = result["truncated"].astype(bool)
            parts["arrays"] += clock() - t
            steps += 1
    for name, seconds in parts.items():
        print(f"{name:8s} {seconds / steps * 1e3:.3f} ms per step")
    print(f"total    {sum(parts.values()) / steps * 1e3:.3f} ms per step")


if __name__ == "__main__":
    main()
