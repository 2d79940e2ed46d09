#!/usr/bin/env bash
# Builds every test suite (mesh, collision, acap, body, report, apps and the libtorch ones:
# nn, detector, dataset, response) with AddressSanitizer + UndefinedBehaviorSanitizer (GCC,
# -O1 -g, assertions on) into build-asan/ (or $LCOL_ASAN_BUILD_DIR) and runs them with ctest.
# Any sanitizer report fails the test that triggered it (halt_on_error,
# -fno-sanitize-recover), hence this script.
#
# Our code is instrumented everywhere, the CLI included (the apps, dataset and response suites
# run the sanitized lcollision and lcollision-learn); libtorch itself is not (Debian's build),
# so a bug inside libtorch is out of reach, but every tensor our code reads or writes through
# its data pointers is checked, as are the allocations libtorch makes for us (ASan intercepts
# malloc/free process-wide). No suppressions are needed. The end-to-end demo (label demo) and
# the Python bindings (label python) are not run here: the first is a few minutes of training,
# the second loads the module into an uninstrumented interpreter.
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
targets=(test_mesh test_collision test_acap test_body test_report test_apps test_nn test_detector
         test_dataset test_response lcollision)
cmake --build "$build" -j"$jobs" --target "${targets[@]}"
built=$(date +%s)
echo "sanitize: build $((built - start)) s"

# detect_leaks: LeakSanitizer also runs; TBB's worker threads keep their arenas until exit,
# which LSan does not report (they are reachable). halt_on_error: the first report ends the
# process with a non-zero status, so the test fails.
export ASAN_OPTIONS="halt_on_error=1:abort_on_error=0:detect_leaks=1:detect_stack_use_after_return=1:strict_string_checks=1:check_initialization_order=1:${ASAN_OPTIONS:-}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:${UBSAN_OPTIONS:-}"
cd "$build"
ctest --output-on-failure -j"$jobs" -L '^(mesh|collision|acap|body|report|apps|nn|detector|dataset|response)$' "$@"
echo "sanitize: tests $(( $(date +%s) - built )) s, total $(( $(date +%s) - start )) s"
