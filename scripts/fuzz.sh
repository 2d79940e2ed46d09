#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/, clang-14, -fsanitize=fuzzer,address,undefined) into
# build-fuzz/ (or $LCOL_FUZZ_BUILD_DIR) and runs each for a bounded time, seeded with
# fuzz/corpus/<target>/. Fails if any target finds a crash, a hang (> 10 s per input), an
# allocation over 64 MiB or a broken contract (see fuzz/fuzz_util.h); the input that did it
# is left in build-fuzz/artifacts/<target>/.
#
#   bash scripts/fuzz.sh [SECONDS_PER_TARGET] [TARGET...]   # default 60 s, every target
#   bash scripts/fuzz.sh 30                                 # what CI runs
#   bash scripts/fuzz.sh 600 ply_binary                     # one target, longer
#
# Targets: obj off ply_ascii ply_binary family check acap. Targets run $LCOL_FUZZ_JOBS at a time
# (default: the number of cores). New inputs that grow coverage go to build-fuzz/corpus/
# (kept between local runs, never committed).
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-60}"
[ $# -gt 0 ] && shift
targets=("$@")
[ ${#targets[@]} -gt 0 ] || targets=(obj off ply_ascii ply_binary family check acap)
build="${LCOL_FUZZ_BUILD_DIR:-build-fuzz}"
jobs="${LCOL_FUZZ_JOBS:-$(nproc)}"

bash scripts/setup.sh fuzz
start=$(date +%s)
cmake -S fuzz -B "$build" -G Ninja -DCMAKE_CXX_COMPILER=clang++-14 > /dev/null
cmake --build "$build" -j"$(nproc)" --target $(printf 'fuzz_%s ' "${targets[@]}")
echo "fuzz: build $(($(date +%s) - start)) s"

dict_for() {
  case "$1" in
    obj | check | acap) echo fuzz/dict/obj.dict ;;
    off) echo fuzz/dict/off.dict ;;
    ply_*) echo fuzz/dict/ply.dict ;;
    family) cat fuzz/dict/obj.dict fuzz/dict/off.dict fuzz/dict/ply.dict > "$build/family.dict"
            echo "$build/family.dict" ;;
  esac
}

run_target() {
  local t="$1" work="$build/corpus/$1" art="$build/artifacts/$1" log="$build/logs/$1.log"
  mkdir -p "$work" "$art" "$build/logs"
  local dict
  dict=$(dict_for "$t")
  local rc=0 t0 scratch
  t0=$(date +%s)
  # Files that need a name (family target) go to a scratch folder, removed afterwards.
  scratch=$(mktemp -d -p "$([ -d /dev/shm ] && echo /dev/shm || echo /tmp)" lcol_fuzz.XXXXXX)
  # -malloc_limit_mb: no single allocation may exceed 64 MiB (inputs are at most a few KiB;
  # the readers must bound what a header can make them allocate by the file size).
  LCOL_FUZZ_TMP="$scratch" ASAN_OPTIONS="detect_leaks=1:${ASAN_OPTIONS:-}" \
  "$build/fuzz_$t" -max_total_time="$secs" -timeout=10 -rss_limit_mb=1024 -malloc_limit_mb=64 \
    -print_final_stats=1 -dict="$dict" -artifact_prefix="$art/" "$work" "fuzz/corpus/$t" \
    > "$log" 2>&1 || rc=$?
  local took=$(($(date +%s) - t0))
  rm -rf "$scratch"
  local runs cov corp
  runs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)
  cov=$(grep -o 'cov: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  corp=$(grep -o 'corp: [0-9]*' "$log" | tail -1 | cut -d' ' -f2)
  local verdict="ok"
  [ "$rc" -eq 0 ] || verdict="FAILED (exit $rc, see $log and $art/)"
  echo "fuzz: $t: ${runs:-?} executions in $took s, coverage ${cov:-?} edges, corpus ${corp:-?}: $verdict" \
    > "$build/logs/$t.summary"
  return "$rc"
}

pids=()
names=()
for t in "${targets[@]}"; do
  while [ "$(jobs -rp | wc -l)" -ge "$jobs" ]; do sleep 1; done
  run_target "$t" &
  pids+=($!)
  names+=("$t")
done
failed=0
for i in "${!pids[@]}"; do
  wait "${pids[$i]}" || failed=1
  cat "$build/logs/${names[$i]}.summary"
done
if [ "$failed" -ne 0 ]; then
  for t in "${targets[@]}"; do
    if ! grep -q ': ok$' "$build/logs/$t.summary"; then
      echo "---- $t ----"
      grep -A30 -m1 -E 'ERROR|==[0-9]+==|invariant|runtime error|deadly' "$build/logs/$t.log" | head -40 || true
      ls "$build/artifacts/$t/"
    fi
  done
fi
echo "fuzz: total $(($(date +%s) - start)) s"
exit "$failed"
