#!/usr/bin/env bash
# Tick latency of remote against local agents (docs/performance.md, "Agents on another
# host"): N drones all local, then the same run with drones RANGE on host B through the link
# (tests/remote_hosts.sh: two network namespaces, B with its own /dev/shm and /tmp). Prints
# the world's tick p50/p99 of each run and the round trip (world send -> command back) p99
# of local and of remote drones. The digests must be equal. Needs root.
# Usage: tests/remote_bench.sh [N=16] [RANGE=8-15] [TICKS=1000] [SWARM]
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
N=${1:-16}
RANGE=${2:-8-15}
TICKS=${3:-1000}
if [ $# -ge 4 ]; then SWARM=$(realpath "$4"); else
  nice -n 19 cargo build -q --release -p swarm-cli --features zenoh
  SWARM=$ROOT/target/release/swarm
fi
# Zenoh's own round trip in the same two namespaces (the link's floor), when built:
# `cargo build --release -p swarm-cli --features zenoh --example zenoh_rtt`.
RTT=${ZENOH_RTT:-$ROOT/target/release/examples/zenoh_rtt}
# shellcheck source=tests/remote_hosts.sh
. tests/remote_hosts.sh
# `fixed-compute` with 0 µs (as `swarm bench`): the agents answer at once, so the figures
# are the transport's, for all TICKS.
SCEN=(run scenarios/open.toml --agents "$N" --seed 3 --max-ticks "$TICKS" --policy fixed-compute
  --fixed-compute-us 0 --no-report --no-record --no-frames --quiet)
on_a "$SWARM" "${SCEN[@]}" --out "$W/local"
start_a remote
start_b remote
wait "$APID"
wait "$BPID"
if [ -x "$RTT" ]; then
  # A SenseFrame's size out and back: 1 ping at a time, as one drone's tick.
  on_a "$RTT" pong --listen "tcp/$A:$((PORT + 99))" > "$W/rtt-pong.out" 2>&1 &
  RPID=$!
  pids+=("$RPID")
  on_b rtt "$RTT" ping --connect "tcp/$A:$((PORT + 99))" --count 2000 --size 1200 > "$W/rtt.out" 2>&1 || true
  kill "$RPID" 2>/dev/null || true
  wait "$RPID" 2>/dev/null || true
fi
python3 - "$W/local" "$W/remote" "$RANGE" <<'PY'
import json, sys
local, remote, rng = sys.argv[1], sys.argv[2], sys.argv[3]
ids = set()
for part in rng.split(","):
    a, _, b = part.partition("-")
    ids.update(range(int(a), int(b or a) + 1))
def load(d): return json.load(open(d + "/metrics.json"))
L, R = load(local), load(remote)
assert L["digest"] == R["digest"], "digests differ"
def tick(m): t = m["latency_us"]["tick"]; return f'tick p50 {t["p50"]:.0f} us, p99 {t["p99"]:.0f} us'
def rt(m, sel):
    v = sorted(d["round_trip_p99_us"] for d in m["latency_per_drone_us"] if sel(d["drone"]))
    return f'{v[len(v)//2]:.0f} us (median over drones)'
print(f'N = {L["drones"]}, {L["ticks"]} ticks, digest {L["digest"][:16]} (equal)')
print(f'all local:            {tick(L)}; round trip p99 {rt(L, lambda d: True)}')
print(f'drones {rng} remote:  {tick(R)}; round trip p99 local drones {rt(R, lambda d: d not in ids)}, remote drones {rt(R, lambda d: d in ids)}')
PY
if [ -s "$W/rtt.out" ]; then cat "$W/rtt.out"; fi
