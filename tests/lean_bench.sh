#!/bin/bash
# usage: bash tests/lean_bench.sh target/release/swarm
# Alternating runs with the lean swarm-agent and without it (SWARM_LEAN_AGENT=0), one bench.md
# row each (docs/performance.md, "Lean agents"). Needs swarm-agent beside swarm (cargo build --release).
exe=$1; out=/tmp/leanbench; rm -rf $out; mkdir -p $out
row() { grep -h "^| fixed\|^| orca" "$1"/bench.md | head -1; }
for n in "64 fixed-compute:0 400" "256 orca-alpha 200" "1024 fixed-compute:0 30"; do
  set -- $n
  for rep in 1 2; do
    for mode in lean whole; do
      e=""; [ $mode = whole ] && e="SWARM_LEAN_AGENT=0"
      d=$out/$1-$mode-$rep
      env $e SWARM_ISOLATION=best timeout 900 $exe bench --agents $1 --ticks $3 --policies $2 --out $d >/dev/null 2>&1
      echo "$mode N=$1 rep $rep: $(row $d)"
    done
  done
done
