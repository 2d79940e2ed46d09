#!/bin/bash
# Threads of the learning commands, as ratios in one run: train-detector with --threads 1 and
# --threads 2 on the same data, on the machine as found and with BUSY busy loops added, and for
# each the same with OpenMP's spinning policy forced (OMP_WAIT_POLICY=ACTIVE; `lcollision`
# otherwise starts lcollision-learn with PASSIVE). Rounds alternate the variants; medians of
# wall times, and each variant's ratio to --threads 1 under the same load (< 1: faster).
#
#   bash bench/bench_threads.sh [LCOLLISION] [RUN_DIR] [ROUNDS] [BUSY]
#
# LCOLLISION: the lcollision executable (default build/lcollision). RUN_DIR: a run folder with
# model/ and samples.h5, e.g. from `lcollision demo --quick --out RUN_DIR` (default: made in a
# temporary folder, a few minutes). ROUNDS: default 3. BUSY: busy loops in the loaded case
# (default: the number of cores). Prints one JSON object per variant.
#
# Session 14, 2 cores, the quick demo's 3000 samples, 30 epochs at batch 256 (before the fix:
# 2 threads took 73 s against 38 s on one idle, > 150 s under two busy loops). This script,
# one round, with two one-thread training jobs already on the 2 cores: --threads 2 0.96x the
# one-thread time with the passive policy, 3.22x with OMP_WAIT_POLICY=ACTIVE.
set -euo pipefail
exe=${1:-build/lcollision}
run=${2:-}
rounds=${3:-3}
busy=${4:-$(nproc)}
if [ -z "$run" ]; then
  run=$(mktemp -d)/demo
  echo "making a quick demo run in $run ..." >&2
  "$exe" demo --quick --out "$run" > /dev/null
fi
[ -d "$run/model" ] && [ -f "$run/samples.h5" ] || { echo "no model/ and samples.h5 in $run" >&2; exit 1; }
out=$(mktemp -d)
loops=()
stop_loops() { for p in "${loops[@]:-}"; do [ -n "$p" ] && kill "$p" 2>/dev/null || true; done; loops=(); }
trap 'stop_loops; rm -rf "$out"' EXIT

time_one() {  # threads policy -> seconds
  local t=$1 policy=$2 s e
  s=$(date +%s.%N)
  env ${policy:+OMP_WAIT_POLICY=$policy} "$exe" train-detector --model "$run/model" --data "$run/samples.h5" \
    --out "$out/d.pt" --variant ours --activation silu --epochs 30 --batch 256 --lr 3e-3 --seed 1 \
    --threads "$t" --json > /dev/null
  e=$(date +%s.%N)
  rm -f "$out"/d.pt*
  echo "$e - $s" | bc
}

for load in as-found busy; do  # as-found: whatever else runs on the machine
  [ "$load" = busy ] && for _ in $(seq "$busy"); do (while :; do :; done) & loops+=($!); done
  declare -A times=()
  for r in $(seq "$rounds"); do
    for v in "1:" "2:" "2:ACTIVE"; do
      times[$v]+="$(time_one "${v%%:*}" "${v#*:}") "
    done
  done
  stop_loops
  median() { tr ' ' '\n' | grep . | sort -g | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
  base=$(echo "${times[1:]}" | median)
  for v in "1:" "2:" "2:ACTIVE"; do
    m=$(echo "${times[$v]}" | median)
    pol=${v#*:}
    awk -v load="$load" -v n="$([ "$load" = busy ] && echo "$busy" || echo 0)" -v t="${v%%:*}" \
        -v pol="${pol:-PASSIVE}" -v m="$m" -v b="$base" 'BEGIN {
      printf "{\"load\":\"%s\",\"added_busy_loops\":%d,\"threads\":%d,\"omp_wait_policy\":\"%s\",\"median_s\":%.3f,\"ratio_to_1_thread\":%.3f}\n",
             load, n, t, pol, m, m / b }'
  done
  unset times
done
