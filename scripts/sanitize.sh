#!/usr/bin/env bash
# Builds the test suites that do not link libtorch (mesh, collision, acap, body, report, apps)
# with AddressSanitizer + UndefinedBehaviorSanitizer (GCC, -O1 -g, assertions on) into
# build-asan/ (or $LCOL_ASAN_BUILD_DIR) and runs them with ctest. Any sanitizer report fails
# the test that triggered it (halt_on_error, -fno-sanitize-recover), hence this script.
#
# The apps suite runs the lcollision executable, which is linked with the sanitizers too;
# lcollision-learn (libtorch) is built by the same configuration because lcollision depends
# on it, but the libtorch suites (nn, detector, dataset, response) are not run here: libtorch
# itself is not instrumented, and the stage tests of those parts take most of the normal
# suite's time. The apps tests that go through lcollision-learn (--help of the learning
# commands, bad-input errors) do run it.
#
#   bash scripts/sanitize.sh            # configure, build, run
#   bash scripts/sanitize.sh -R Malformed   # extra arguments go to ctest
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
build="${LCOL_ASAN_BUILD_DIR:-build-asan}"
jobs="${LCOL_JOBS:-$(nproc)}"
start=$(date +%s)
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=None -DCMAKE_CXX_FLAGS="-O1 -g1" \
  -DLCOL_SANITIZE=ON -DLCOL_BUILD_BENCH=OFF > /dev/null
targets=(test_mesh test_collision test_acap test_body test_report test_apps lcollision)
cmake --build "$build" -j"$jobs" --target "${targets[@]}"
built=$(date +%s)
echo "sanitize: build $((built - start)) s"

# detect_leaks: LeakSanitizer also runs; TBB's worker threads keep their arenas until exit,
# which LSan does not report (they are reachable). halt_on_error: the first report ends the
# process with a non-zero status, so the test fails.
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:detect_leaks=1:detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:${UBSAN_OPTIONS:-}"
cd "$build"
ctest --output-on-failure -j"$jobs" -L '^(mesh|collision|acap|body|report|apps)$' "$@"
echo "sanitize: tests $(( $(date +%s) - built )) s, total $(( $(date +%s) - start )) s"
