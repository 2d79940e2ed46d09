#!/usr/bin/env bash
# The main job on the built-in default: set up, build, and check the bundled MakeHuman body
# (CC0) for exact self-collisions, writing a coloured PLY to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
mkdir -p out
./build/lcollision check assets/makehuman/body.obj --adjacent --colour out/body_check.ply
echo "wrote out/body_check.ply (colliding triangles in red)"
