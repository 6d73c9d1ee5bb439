#!/usr/bin/env bash
# Agents on another host, without a second machine (docs/remote.md). Host A (world,
# orchestrator, local agents, one link per remote drone) runs in network namespace A;
# host B runs in network namespace B with its OWN /dev/shm and /tmp (a private mount
# namespace with fresh tmpfs mounts), so the two share no shared memory and no file: only
# the veth pair between the namespaces (10.77.0.1 <-> 10.77.0.2, addresses that exist only
# inside them). Checks, each with its run:
#   1. lockstep: drones 3-5 fly from host B; the digest equals the in-process twin's;
#   2. a rogue on host B (a second agent for drone 3, wrong token) is refused, the digest
#      is unchanged;
#   3. faults: kill:4@40 cuts drone 4's link on host A, and drone 5's agent is killed on
#      host B: both drones are lost like local ones and the run completes;
#   4. every process and /dev/shm file either host created is gone (also on failure: trap).
# Needs root (namespaces). Usage: tests/remote.sh [SWARM] (default: builds the zenoh feature)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
if [ "$(id -u)" != 0 ]; then echo "tests/remote.sh needs root (network and mount namespaces)"; exit 2; fi
if [ $# -ge 1 ]; then
  SWARM=$(realpath "$1")
else
  nice -n 19 cargo build -q -p swarm-cli --features zenoh
  SWARM=$ROOT/target/debug/swarm
fi
"$SWARM" agents --help >/dev/null || { echo "$SWARM was built without the zenoh feature"; exit 2; }

# shellcheck source=tests/remote_hosts.sh
. tests/remote_hosts.sh

# The default scenario with a loss timeout long enough for this machine's load (agents
# starved for 2 s are lost); a remote agent killed on host B is lost after it.
sed 's/^loss_timeout_s = .*/loss_timeout_s = 10.0/' scenarios/default.toml > "$W/scenario.toml"
SCEN=(run "$W/scenario.toml" --agents 8 --seed 11 --max-ticks 400 --no-report --no-record --quiet)
RANGE=3-5
echo "== twin (in-process)"
"$SWARM" "${SCEN[@]}" --in-process --out "$W/twin"
TWIN=$(digest "$W/twin")
echo "twin digest $TWIN"

echo "== 1+2. drones 3-5 on host B, lockstep; a rogue on host B claims drone 3"
start_a lockstep
start_b lockstep
# Once drone 3's agent flies on host B, a rogue with a made-up token tries to take drone 3.
for _ in $(seq 600); do grep -q "attached; flying" "$W/lockstep-b-logs/agent-3.log" 2>/dev/null && break; sleep 0.1; done
B_INIT=$(ip netns pids "$NS_B" | head -1)
set +e
echo 0123456789abcdef0123456789abcdef | timeout 60 nsenter -t "$B_INIT" -m -n \
  "$SWARM" agent --run "$RUN_ID" --id 3 > "$W/rogue.out" 2>&1
ROGUE=$?
set -e
wait "$APID" || { cat "$W/lockstep.err"; echo "host A's run failed"; exit 1; }
wait "$BPID" || { cat "$W/lockstep-b.out"; echo "host B's agents failed"; exit 1; }
cat "$W/lockstep-b.out"
[ "$ROGUE" != 0 ] || { cat "$W/rogue.out"; echo "the rogue was not refused"; exit 1; }
grep -q -i "already" "$W/rogue.out" || { cat "$W/rogue.out"; echo "the rogue failed for another reason"; exit 1; }
echo "rogue refused: $(tail -1 "$W/rogue.out")"
GOT=$(digest "$W/lockstep")
[ "$GOT" = "$TWIN" ] || { echo "digest $GOT != twin $TWIN"; exit 1; }
[ "$(metric "$W/lockstep" lost_agents)" = 0 ] || { echo "a drone was lost"; exit 1; }
echo "remote digest $GOT = twin"
check_clean lockstep

echo "== 3. faults: kill:4@40 cuts drone 4's link on host A; drone 5's agent is killed on host B"
# The kill on host B is no fault of the plan: the run keeps it as a result only when allowed.
# `fixed-delay` at 20 ms a tick keeps the drones flying for seconds (the link alone crosses
# in milliseconds), so drone 5's agent is killed in flight.
start_a faults --fault kill:4@40 --allow-lost-agents --policy fixed-delay --fixed-compute-us 20000
start_b faults
for _ in $(seq 600); do grep -q "attached; flying" "$W/faults-b-logs/agent-5.log" 2>/dev/null && break; sleep 0.1; done
sleep 0.5
AGENT5=$(for p in $(ip netns pids "$NS_B"); do
  tr '\0' ' ' < /proc/$p/cmdline | grep -q -- "agent --run $RUN_ID --id 5" && echo "$p"; done | head -1)
[ -n "$AGENT5" ] || { echo "no agent of drone 5 on host B"; exit 1; }
kill -KILL "$AGENT5"
wait "$APID" || { cat "$W/faults.err"; echo "host A's run failed"; exit 1; }
wait "$BPID" || true # drone 5's agent died by SIGKILL: swarm agents reports it
cat "$W/faults-b.out"
LOST=$(metric "$W/faults" lost_agents)
[ "$LOST" = 2 ] || { echo "lost_agents = $LOST, expected 2 (drones 4 and 5)"; exit 1; }
OUTCOME=$(metric "$W/faults" outcome)
[ "$OUTCOME" = agents_lost ] || { echo "outcome = $OUTCOME, expected agents_lost (drone 5 was not the plan's)"; exit 1; }
echo "drones 4 and 5 lost, run completed ($(metric "$W/faults" ticks) ticks)"
check_clean faults
echo "remote.sh: ok"
