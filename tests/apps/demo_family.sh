#!/usr/bin/env bash
# ctest demo.family: `lcollision demo --quick --family DIR` on a family given as a folder of
# meshes (here 24 poses of the built-in body at 600 vertices, written by `body sample`): the
# stages run on that family (no body sampling), in its units, resume, and refuse bad input
# before writing anything.
# Usage: demo_family.sh LCOLLISION_BINARY WORK_DIR
set -euo pipefail
bin="$1"
work="$2"
rm -rf "$work"
mkdir -p "$work"
fam="$work/family"
run="$work/run"
"$bin" body sample --count 24 --seed 3 --vertices 600 --out "$fam" > /dev/null
args=(demo --quick --family "$fam/" --unit-mm 100 --samples 1000 --resolve 3 --out "$run")
"$bin" "${args[@]}" > "$work/run.log" 2>&1 || { cat "$work/run.log"; exit 1; }
grep -q "on the 24 meshes of $fam/" "$work/run.log" || { echo "stage 1 does not name the family:"; cat "$work/run.log"; exit 1; }
/usr/bin/python3 - "$run" "$fam" <<'PY'
import json, os, sys
run, fam = sys.argv[1], os.path.abspath(sys.argv[2])
r = json.load(open(os.path.join(run, "run.json")))
assert "poses" not in r["stages"], r["stages"]            # no body sampling
assert set(r["stages"]) >= {"stage1", "augment", "stage2", "evaluate", "response", "report"}, r["stages"]
assert r["settings"]["family"] == fam and r["settings"]["unit_mm"] == 100, r["settings"]
assert fam in r["mesh"] and "24 meshes" in r["mesh"], r["mesh"]
assert r["name"] == "demo on family", r["name"]
assert not os.path.exists(os.path.join(run, "poses"))
emb = json.load(open(os.path.join(run, "embedding.json")))
assert emb["unit_mm"] == 100, emb
def vertices(path):
    return sum(1 for line in open(path) if line.startswith("v "))
# Stage 1 trained on the family itself: the model's reference is one of its meshes.
ref = vertices(os.path.join(run, "model", "reference.obj"))
assert ref == vertices(os.path.join(fam, "pose_00000.obj")), ref
rs = json.load(open(os.path.join(run, "resolve", "summary.json")))
assert rs["poses"] == 3 and rs["unit_mm"] == 100, rs
for p in json.load(open(os.path.join(run, "resolve", "poses.json"))):
    if p["certified"]:
        assert p["pairs_after"] == 0, p
print("demo --family outputs ok")
PY
# A rerun keeps every stage.
"$bin" "${args[@]}" > "$work/rerun.log" 2>&1 || { cat "$work/rerun.log"; exit 1; }
kept=$(grep -c "(done, kept)" "$work/rerun.log" || true)
[ "$kept" -ge 7 ] || { echo "rerun recomputed stages:"; cat "$work/rerun.log"; exit 1; }
# Refused with one line before any work: another family in the same folder (other settings),
# --poses with --family, a family folder that does not exist or holds no mesh.
one_line_error() {
  if "$bin" "$@" > "$work/err.log" 2>&1; then echo "accepted: $*"; exit 1; fi
  [ "$(wc -l < "$work/err.log")" -eq 1 ] || { echo "not one line: $*"; cat "$work/err.log"; exit 1; }
  grep -q "^lcollision: error: " "$work/err.log" || { cat "$work/err.log"; exit 1; }
}
mkdir -p "$work/empty" "$work/single"
cp "$fam/pose_00000.obj" "$work/single/"
one_line_error demo --quick --family "$work/empty" --out "$work/run_empty"
one_line_error demo --quick --family "$work/single" --out "$work/run_single"
one_line_error demo --quick --family "$work/none" --out "$work/run_none"
one_line_error demo --quick --family "$fam" --poses 5 --out "$work/run_poses"
for d in run_empty run_single run_none run_poses; do
  [ ! -e "$work/$d" ] || { echo "$d was created by a refused run"; exit 1; }
done
cp -r "$fam" "$work/family2"
one_line_error demo --quick --family "$work/family2" --unit-mm 100 --samples 1000 --resolve 3 --out "$run"
grep -q "family: \"$fam\" there, \"$work/family2\" here" "$work/err.log" || { echo "the refusal does not say what differs:"; cat "$work/err.log"; exit 1; }
one_line_error demo --quick --family "$fam/pose_00000.obj" --out "$work/run_file"
grep -q "is a file" "$work/err.log" || { cat "$work/err.log"; exit 1; }
# A family in the --out folder (the demo writes meshes there) is refused.
one_line_error demo --quick --family "$run/model" --out "$run"
one_line_error demo --quick --family "$fam" --out "$fam"
# The family changed since stage 1: kept with a warning; once stage 1 runs again (its model
# removed), every stage after it runs again (they read its model), and the run is consistent.
"$bin" body sample --count 30 --seed 3 --vertices 600 --out "$fam" > /dev/null
"$bin" "${args[@]}" > "$work/changed.log" 2> "$work/changed.err" || { cat "$work/changed.log" "$work/changed.err"; exit 1; }
grep -q "now holds 30 meshes; stage 1 was trained on the 24" "$work/changed.err" || { echo "no warning:"; cat "$work/changed.err"; exit 1; }
grep -q "(stage 1, on the meshes of $fam/) (done, kept)" "$work/changed.log" || { echo "the kept stage 1 line:"; cat "$work/changed.log"; exit 1; }
one_line_error demo --quick --family "$fam" --unit-mm 100 --samples 1000 --resolve 3 --z0 5 --out "$run"
grep -q "z0: 10 there, 5 here" "$work/err.log" || { echo "a default shown as unset:"; cat "$work/err.log"; exit 1; }
rm -rf "$run/model"
"$bin" "${args[@]}" > "$work/retrained.log" 2>&1 || { cat "$work/retrained.log"; exit 1; }
kept=$(grep -c "(done, kept)" "$work/retrained.log" || true)
[ "$kept" -eq 0 ] || { echo "stages kept after stage 1 ran again:"; cat "$work/retrained.log"; exit 1; }
grep -q "(again: 'stage1' ran again)" "$work/retrained.log" || { cat "$work/retrained.log"; exit 1; }
/usr/bin/python3 - "$run" <<'PY'
import json, os, sys
run = sys.argv[1]
r = json.load(open(os.path.join(run, "run.json")))
assert "30 meshes" in r["mesh"], r["mesh"]
emb = json.load(open(os.path.join(run, "embedding.json")))
assert emb["train"]["poses"] + emb["heldout"]["poses"] == 30, emb
PY
# The detector and the model belong together again: evaluating it against the model works.
"$bin" evaluate --model "$run/model" --detector "$run/detector.pt" --data "$run/samples.h5" > /dev/null
# A stage that starts again loses its own record and every later one's first: stage 1 failing
# (a mesh of another topology in the family) leaves no record of the old model's stages, so
# nothing old is kept when it succeeds later (a kill at any point leaves the same).
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' > "$fam/pose_99999.obj"
rm "$run/model/model.json"
if "$bin" "${args[@]}" > "$work/failed.log" 2>&1; then echo "a family of two topologies trained"; exit 1; fi
for f in embedding.json domains.ply augment.json samples.h5 train_detector.json detector.pt evaluate.json bench_detect.json resolve.json; do
  [ ! -e "$run/$f" ] || { echo "$f of the old model survived a stage-1 rerun that failed"; exit 1; }
done
rm "$fam/pose_99999.obj"
echo "demo.family passed"
