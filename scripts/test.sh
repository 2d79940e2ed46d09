#!/usr/bin/env bash
# Sets up, builds, and runs the default test suite (ctest). Real-data tests read
# ../shared/data (or $LCOL_SHARED_DATA) and are skipped when it is absent.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
cd "${LCOL_BUILD_DIR:-build}"
ctest --output-on-failure -j"$(nproc)" "$@"
