# Two "hosts" on one machine for tests/remote.sh and tests/remote_bench.sh (sourced; needs
# root, ROOT and SWARM set). Host A is network namespace A (the machine's /dev/shm and /tmp);
# host B is network namespace B with its OWN /dev/shm and /tmp (a private mount namespace
# with fresh tmpfs mounts). A veth pair joins them: 10.77.0.1 <-> 10.77.0.2, addresses that
# exist only inside the namespaces. Everything is removed on exit (trap), also on failure.
# Under the checkout, not /tmp: host B mounts its own /tmp and must still read the token
# file and write its logs here.
W=$(mktemp -d "$ROOT/target/remote-sh.XXXXXX")
NS_A=ssw-a-$$
NS_B=ssw-b-$$
VA=sswa$$
VB=sswb$$
A=10.77.0.1
B=10.77.0.2
PORT=17450
pids=()

cleanup() {
  local rc=$?
  for p in "${pids[@]}"; do kill -KILL "$p" 2>/dev/null || true; done
  # Every process left in the namespaces (none after a passing run).
  for ns in "$NS_A" "$NS_B"; do
    for p in $(ip netns pids "$ns" 2>/dev/null); do kill -KILL "$p" 2>/dev/null || true; done
  done
  sleep 0.2
  ip link del "$VA" 2>/dev/null || true
  ip netns del "$NS_A" 2>/dev/null || true
  ip netns del "$NS_B" 2>/dev/null || true
  # Host A's files (host B's died with its tmpfs mounts).
  "$SWARM" clean >/dev/null 2>&1 || true
  if [ "$rc" = 0 ] && [ -z "${REMOTE_KEEP:-}" ]; then rm -rf "$W"; else echo "$(basename "$0") failed (exit $rc); logs kept in $W"; fi
  exit "$rc"
}
trap cleanup EXIT INT TERM

ip netns add "$NS_A"
ip netns add "$NS_B"
ip link add "$VA" type veth peer name "$VB"
ip link set "$VA" netns "$NS_A"
ip link set "$VB" netns "$NS_B"
ip -n "$NS_A" addr add "$A/24" dev "$VA"
ip -n "$NS_B" addr add "$B/24" dev "$VB"
for ns in "$NS_A" "$NS_B"; do ip -n "$ns" link set lo up; done
ip -n "$NS_A" link set "$VA" up
ip -n "$NS_B" link set "$VB" up
on_a() { ip netns exec "$NS_A" "$@"; }
# Host B: its own network, /dev/shm and /tmp. After its command, it lists what is left in
# them (must be nothing of the run) into $W/b-left-<tag>.
on_b() {
  local tag=$1; shift
  ip netns exec "$NS_B" unshare --mount --propagation private sh -c '
    mount -t tmpfs -o size=512m tmpfs /dev/shm && mount -t tmpfs tmpfs /tmp || exit 97
    "$@"; rc=$?
    { ls -A /dev/shm | grep ^swarm_; ls -A /dev/shm/ssw-0 2>/dev/null; } > "'"$W"'/b-left-'"$tag"'"
    exit $rc' sh "$@"
}


# The helpers below use SCEN (the `swarm run …` words) and RANGE (the remote drones).
digest() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]+"/metrics.json"))["digest"])' "$1"; }
metric() { python3 -c 'import json,sys; print(json.load(open(sys.argv[1]+"/metrics.json"))[sys.argv[2]])' "$1" "$2"; }

# Starts host A's run ($1 = tag, rest = extra flags) and waits for its token file; sets RUN_ID.
start_a() {
  local tag=$1; shift
  on_a "$SWARM" "${SCEN[@]}" --remote-drones "$RANGE" --link-listen "$A:$PORT" --out "$W/$tag" "$@" \
    2> "$W/$tag.err" &
  pids+=($!)
  APID=$!
  for _ in $(seq 600); do
    [ -s "$W/$tag/remote-tokens.txt" ] && grep -q 'swarm agents' "$W/$tag.err" && break
    kill -0 "$APID" 2>/dev/null || { cat "$W/$tag.err"; echo "host A's run ended early"; exit 1; }
    sleep 0.1
  done
  RUN_ID=$(sed -n 's/.*swarm agents --run \([^ ]*\) .*/\1/p' "$W/$tag.err")
  [ -n "$RUN_ID" ] || { cat "$W/$tag.err"; echo "no agents command printed"; exit 1; }
}

# Host B's half for run $RUN_ID ($1 = tag); its pid in BPID.
start_b() {
  local tag=$1
  on_b "$tag" env ${B_ENV:-} "$SWARM" agents --run "$RUN_ID" --range "$RANGE" --link "$A:$PORT" \
    --tokens "$W/$tag/remote-tokens.txt" --log-dir "$W/$tag-b-logs" > "$W/$tag-b.out" 2>&1 &
  pids+=($!)
  BPID=$!
}

check_clean() {
  local tag=$1
  [ ! -s "$W/b-left-$tag" ] || { echo "host B kept files:"; cat "$W/b-left-$tag"; exit 1; }
  if ls /dev/shm | grep -q "^swarm_${RUN_ID}_"; then echo "host A kept /dev/shm files"; exit 1; fi
  [ ! -e "/dev/shm/ssw-0/$RUN_ID" ] || { echo "host A kept /dev/shm/ssw-0/$RUN_ID"; exit 1; }
  for p in $(ip netns pids "$NS_A") $(ip netns pids "$NS_B"); do
    echo "left-over process: $(tr '\0' ' ' < /proc/$p/cmdline)"; exit 1
  done
}

