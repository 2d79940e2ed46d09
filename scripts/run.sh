#!/usr/bin/env bash
# The main job on the built-in default: set up, build, then (1) check the bundled MakeHuman
# body (CC0) for exact self-collisions, writing a coloured PLY, and (2) sample 50 poses of the
# decimated rigged body and check each of them; everything goes to out/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash scripts/build.sh
mkdir -p out
./build/lcollision check assets/makehuman/body.obj --adjacent --colour out/body_check.ply
./build/lcollision body sample --count 50 --seed 1 --vertices 2500 --out out/body_poses --check
./build/lcollision check out/body_poses --colour out/body_poses_coloured > out/body_poses_check.txt
echo "wrote out/body_check.ply, out/body_poses/*.obj and out/body_poses_coloured/*.ply (colliding triangles in red)"
