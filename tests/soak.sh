#!/usr/bin/env bash
# Soak: 64 drones under random agent kills (with restarts) and world kills, run after run
# (seed 1, 2, …) until at least MIN_EVENTS fault events happened. Each run is checked for:
#   - no world stall longer than the loss timeout (longest gap between two new tick records,
#     and longest world restart: death → first new tick of the restarted world),
#   - no missing tick (ticks.csv is 0..ticks, each once),
#   - no orphan process (every world and agent pid the run started is gone),
#   - no leftover /dev/shm/swarm_<run>_* file and no /dev/shm/ssw-<euid>/<run> root.
# Usage: tests/soak.sh [MIN_EVENTS=100] [SWARM=target/release/swarm]
set -euo pipefail
cd "$(dirname "$0")/.."
MIN_EVENTS=${1:-100}
SWARM=${2:-target/release/swarm}
[ -x "$SWARM" ] || cargo build --release -p swarm-cli
OUT=${SOAK_OUT:-runs/soak-$(date -u +%Y%m%dT%H%M%S)}
mkdir -p "$OUT"
# The scenario is shared with the Rust tests (common::SOAK_SCENARIO), which check it loads.
cp tests/data/soak.toml "$OUT/soak.toml"
total=0
seed=0
started=$(date +%s)
while [ "$total" -lt "$MIN_EVENTS" ]; do
  seed=$((seed + 1))
  run="$OUT/run-$seed"
  "$SWARM" run "$OUT/soak.toml" --seed "$seed" --no-frames --no-report --no-record --quiet \
    --fault "random-kill:0.002,restart-after:10" --fault "kill-world@120" --fault "kill-world@260" \
    --out "$run"
  events=$(python3 - "$run" <<'PY'
import json, os, sys, time
run = sys.argv[1]
m = json.load(open(f"{run}/metrics.json"))
sup = json.load(open(f"{run}/supervision.json"))
pids = json.load(open(f"{run}/pids.json"))
info = json.load(open(f"{run}/run.json"))
ticks = [int(l.split(",")[0]) for l in open(f"{run}/ticks.csv").read().splitlines()[1:]]
assert ticks == list(range(m["ticks"])), f"{run}: missing or repeated ticks"
gap = sup["longest_tick_gap_s"]
assert gap <= 2.0, f"{run}: the world stalled {gap:.2f} s (> loss timeout 2 s)"
restart = sup["longest_world_restart_s"]
assert restart <= 2.0, f"{run}: a world restart took {restart:.2f} s (> loss timeout 2 s)"
def alive(p):
    try:
        return open(f"/proc/{p}/stat").read().split(") ")[1][0] != "Z"
    except OSError:
        return False
deadline = time.time() + 10
while any(alive(p) for p in pids["world"] + pids["agents"]):
    assert time.time() < deadline, f"{run}: orphan processes"
    time.sleep(0.1)
rid = info["run_id"]
shm = [f for f in os.listdir("/dev/shm") if f.startswith(f"swarm_{rid}_")]
assert not shm and not os.path.exists(f"/dev/shm/ssw-{os.geteuid()}/{rid}"), f"{run}: leftovers {shm}"
kinds = {}
for f in m["faults"]:
    kinds[f["kind"]] = kinds.get(f["kind"], 0) + 1
print(len(m["faults"]), m["ticks"], m["lost_agents"], m["restarts"], m["world_restarts"],
      f"{gap:.3f}", f"{sup['longest_world_restart_s']:.3f}", " ".join(f"{k}={v}" for k, v in sorted(kinds.items())))
PY
)
  set -- $events
  total=$((total + $1))
  echo "seed $seed: $1 fault events (total $total), ticks $2, lost $3, agent restarts $4, world restarts $5, longest tick gap $6 s (world restarts excluded), longest world restart $7 s; ${*:8}"
done
echo "soak OK: $seed runs, $total fault events in $(( $(date +%s) - started )) s; no stall or world restart > loss timeout, no missing tick, no orphan, no leftover file"
