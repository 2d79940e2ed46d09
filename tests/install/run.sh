#!/usr/bin/env bash
# `cmake --install` into a fresh prefix, then use only the prefix: the installed programs run
# (lcollision starts the installed lcollision-learn), find the MakeHuman assets and three.js
# under PREFIX/share/lcollision (shown by damaging or marking the installed copies), and a
# project outside the tree builds against find_package(lcollision) and runs.
#   run.sh BUILD_DIR WORK_DIR
set -euo pipefail
build=$1
work=$2
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work"
mkdir -p "$work"
prefix="$work/prefix"
unset LCOL_ASSETS LCOL_THREE_DIR
fail() { echo "install test: $*" >&2; exit 1; }

cmake --install "$build" --prefix "$prefix" > "$work/install.log"
for f in bin/lcollision bin/lcollision-learn share/lcollision/assets/makehuman/body.obj \
         share/lcollision/assets/makehuman/LICENSE.ASSETS.md include/lcollision/collision/self_collision.h \
         include/lcollision/nn/pose_space.h lib/liblcol_core.a lib/liblcol_nn.a \
         lib/cmake/lcollision/lcollisionConfig.cmake lib/cmake/lcollision/lcollisionConfigVersion.cmake; do
  [ -e "$prefix/$f" ] || fail "not installed: $f"
done

lcol="$prefix/bin/lcollision"
"$lcol" --version | grep -q . || fail "--version printed nothing"
# A learning command: the installed lcollision runs the installed lcollision-learn.
"$lcol" train-embedding --help | grep -q -- '--family' || fail "train-embedding --help (lcollision-learn) failed"

# The built-in body from the installed assets: the same mesh as the build tree's ...
"$lcol" body rest --out "$work/rest_installed.obj" > /dev/null
"$build/lcollision" body rest --out "$work/rest_build.obj" > /dev/null
cmp -s "$work/rest_installed.obj" "$work/rest_build.obj" || fail "body rest differs between the install and the build tree"
# ... read from PREFIX/share, not from the source tree: a damaged installed copy is what fails.
assets="$prefix/share/lcollision/assets/makehuman"
mv "$assets/body.obj" "$assets/body.obj.orig"
echo "v 0 0 0" > "$assets/body.obj"
if "$lcol" body rest --out "$work/rest_bad.obj" > "$work/bad.out" 2>&1; then
  fail "body rest succeeded with a damaged installed body.obj (the installed assets are not used)"
fi
grep -q "$assets/body.obj" "$work/bad.out" || fail "the error does not name the installed body.obj: $(cat "$work/bad.out")"
mv "$assets/body.obj.orig" "$assets/body.obj"

# The report's three.js from PREFIX/share (when the build had it): a marked installed copy is
# the one copied into a report.
three="$prefix/share/lcollision/three/build/three.min.js"
if [ -f "$build/third_party/three/node_modules/three/build/three.min.js" ]; then
  [ -f "$three" ] || fail "three.js was built but not installed"
  [ -f "$prefix/share/lcollision/three/examples/js/controls/OrbitControls.js" ] || fail "OrbitControls.js not installed"
  echo "// the installed copy" >> "$three"
  mkdir -p "$work/run"
  "$lcol" report --run "$work/run" --quiet
  tail -n 1 "$work/run/report/three.min.js" | grep -q "the installed copy" || fail "the report did not copy the installed three.js"
fi

# A project outside the tree, against the installed package only.
cmake -S "$here/consumer" -B "$work/consumer" -G Ninja -DCMAKE_PREFIX_PATH="$prefix" \
      -DCMAKE_BUILD_TYPE=Release > "$work/consumer_configure.log" 2>&1 || { cat "$work/consumer_configure.log"; fail "consumer configure"; }
cmake --build "$work/consumer" > "$work/consumer_build.log" 2>&1 || { cat "$work/consumer_build.log"; fail "consumer build"; }
out=$("$work/consumer/consumer")
[ "$out" = "pairs 1 0" ] || fail "consumer printed '$out'"
grep -q "$prefix/include/lcollision" "$work/consumer/compile_commands.json" 2>/dev/null ||
  grep -rq -- "-I$prefix/include/lcollision\|-isystem $prefix/include/lcollision" "$work/consumer/build.ninja" ||
  fail "the consumer did not compile against the installed headers"
echo "install test: ok ($prefix)"
