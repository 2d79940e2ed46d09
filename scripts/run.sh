#!/usr/bin/env bash
# The main job on the built-in default: set up, build, then `lcollision demo`: the whole
# pipeline on the bundled MakeHuman body (CC0) at 2500 vertices (150 sampled poses, stage 1,
# 20000 exactly labelled latent samples, stage 2, evaluation, timing against FCL, 100
# certified collision responses) and the report, in out/demo/ (report: out/demo/report/index.html).
# Rerunning resumes where an interrupted run stopped. Extra arguments go to `demo`
# (e.g. --quick for a run of a few minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
./build/lcollision demo --out out/demo "$@"
