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
# "LINK/../family" is the folder beside LINK's target, as the system resolves it, not "$fam"
# (stage 1 would train on one folder while the other's files are hashed).
mkdir -p "$work/sub/inner" "$work/sub/family"
cp "$fam/pose_00000.obj" "$fam/pose_00001.obj" "$work/sub/family/"
ln -sfn "$work/sub/inner" "$work/lnk"
one_line_error demo --quick --family "$work/lnk/../family" --unit-mm 100 --samples 1000 --resolve 3 --out "$run"
grep -q "family: \"$fam\" there, \"$work/sub/family\" here" "$work/err.log" || { echo "LINK/.. not resolved:"; cat "$work/err.log"; exit 1; }
one_line_error demo --quick --family "$fam/pose_00000.obj" --out "$work/run_file"
grep -q "is a file" "$work/err.log" || { cat "$work/err.log"; exit 1; }
# A family in the --out folder (the demo writes meshes there) is refused.
one_line_error demo --quick --family "$run/model" --out "$run"
one_line_error demo --quick --family "$fam" --out "$fam"
# The family changed since stage 1 (6 meshes more; the files' mark in embedding.json): stage
# 1 runs again, and so does every stage after it (they read its model); the run is consistent.
hash_before=$(/usr/bin/python3 -c 'import json,sys; print(json.load(open(sys.argv[1]))["family_hash"])' "$run/embedding.json")
"$bin" body sample --count 30 --seed 3 --vertices 600 --out "$fam" > /dev/null
one_line_error demo --quick --family "$fam" --unit-mm 100 --samples 1000 --resolve 3 --z0 5 --out "$run"
grep -q "z0: 10 there, 5 here" "$work/err.log" || { echo "a default shown as unset:"; cat "$work/err.log"; exit 1; }
"$bin" "${args[@]}" > "$work/retrained.log" 2>&1 || { cat "$work/retrained.log"; exit 1; }
kept=$(grep -c "(done, kept)" "$work/retrained.log" || true)
[ "$kept" -eq 0 ] || { echo "stages kept after the family changed:"; cat "$work/retrained.log"; exit 1; }
grep -q "(stage 1, on the 30 meshes of $fam/) (again: the meshes of $fam/ changed since it was trained)" "$work/retrained.log" || { cat "$work/retrained.log"; exit 1; }
grep -q "(again: 'stage1' ran again)" "$work/retrained.log" || { cat "$work/retrained.log"; exit 1; }
/usr/bin/python3 - "$run" "$hash_before" <<'PY'
import json, os, sys
run = sys.argv[1]
r = json.load(open(os.path.join(run, "run.json")))
assert "30 meshes" in r["mesh"], r["mesh"]
emb = json.load(open(os.path.join(run, "embedding.json")))
assert emb["train"]["poses"] + emb["heldout"]["poses"] == 30, emb
assert len(emb["family_hash"]) == 16 and emb["family_hash"] != sys.argv[2], emb["family_hash"]
PY
# One byte of one mesh changed (the same count): stage 1 runs again too.
/usr/bin/python3 - "$fam/pose_00007.obj" <<'PY'
import sys
lines = open(sys.argv[1]).read().split("\n")
i = next(k for k, l in enumerate(lines) if l.startswith("v "))
x = lines[i].split()
x[1] = repr(float(x[1]) + 0.01)
lines[i] = " ".join(x)
open(sys.argv[1], "w").write("\n".join(lines))
PY
"$bin" "${args[@]}" > "$work/edited.log" 2>&1 || { cat "$work/edited.log"; exit 1; }
grep -q "(again: the meshes of $fam/ changed since it was trained)" "$work/edited.log" || { echo "an edited mesh kept stage 1:"; cat "$work/edited.log"; exit 1; }
# The detector and the model belong together again: evaluating it against the model works.
"$bin" evaluate --model "$run/model" --detector "$run/detector.pt" --data "$run/samples.h5" > /dev/null
# A family stage 1 would refuse (a mesh of another topology added) is refused before anything
# of the run is removed: the finished run survives, and a rerun on the family as it was keeps it.
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' > "$fam/pose_99999.obj"
if "$bin" "${args[@]}" > "$work/refused.log" 2> "$work/refused.err"; then echo "a family of two topologies trained"; exit 1; fi
[ "$(wc -l < "$work/refused.err")" -eq 1 ] || { echo "not one line:"; cat "$work/refused.err"; exit 1; }
grep -q "^lcollision: error: demo: stage 1 cannot train on $fam/: .*pose_99999.obj.*; nothing in $run was removed" "$work/refused.err" || { cat "$work/refused.err"; exit 1; }
for f in embedding.json domains.ply augment.json samples.h5 train_detector.json detector.pt evaluate.json bench_detect.json resolve.json; do
  [ -e "$run/$f" ] || { echo "$f was removed by a refused family"; exit 1; }
done
rm "$fam/pose_99999.obj"
"$bin" "${args[@]}" > "$work/restored.log" 2>&1 || { cat "$work/restored.log"; exit 1; }
kept=$(grep -c "(done, kept)" "$work/restored.log" || true)
[ "$kept" -ge 7 ] || { echo "the restored family retrained:"; cat "$work/restored.log"; exit 1; }
# A stage that starts again loses its own record and every later one's first: stage 1 failing
# once it runs (a damaged checkpoint in its model folder: not another training's, so not removed)
# leaves no record of the old model's stages, so nothing old is kept when it succeeds later (a
# kill at any point leaves the same).
printf 'not a checkpoint' > "$run/model/checkpoint.pt"
rm "$run/model/model.json"
if "$bin" "${args[@]}" > "$work/failed.log" 2>&1; then echo "stage 1 trained from a damaged checkpoint"; exit 1; fi
grep -q "checkpoint.pt: .*not readable as a training checkpoint\|checkpoint.pt: not a" "$work/failed.log" || { cat "$work/failed.log"; exit 1; }
for f in embedding.json domains.ply augment.json samples.h5 train_detector.json detector.pt evaluate.json bench_detect.json resolve.json; do
  [ ! -e "$run/$f" ] || { echo "$f of the old model survived a stage-1 rerun that failed"; exit 1; }
done
rm "$run/model/checkpoint.pt"
# A record written before the files' mark (an older demo): stage 1 is kept, with a warning
# when the family holds another number of meshes now.
"$bin" "${args[@]}" > "$work/again.log" 2>&1 || { cat "$work/again.log"; exit 1; }
/usr/bin/python3 - "$run/embedding.json" <<'PY'
import json, sys
e = json.load(open(sys.argv[1])); del e["family_hash"]; json.dump(e, open(sys.argv[1], "w"))
PY
"$bin" body sample --count 32 --seed 3 --vertices 600 --out "$fam" > /dev/null
"$bin" "${args[@]}" > "$work/old.log" 2> "$work/old.err" || { cat "$work/old.log" "$work/old.err"; exit 1; }
grep -q "now holds 32 meshes; stage 1 was trained on the 30" "$work/old.err" || { echo "no warning:"; cat "$work/old.err"; exit 1; }
grep -q "(stage 1, on the meshes of $fam/) (done, kept)" "$work/old.log" || { echo "the kept stage 1 line:"; cat "$work/old.log"; exit 1; }
# A checkpoint of another training in the model folder (stage 1 interrupted, then the family
# changed): train-embedding refuses it in one line; the demo's stage 1 removes it and trains.
"$bin" train-embedding --family "$work/family2" --out "$work/ck" --epochs1 2 --epochs2 1000000 --threads 1 > /dev/null 2>&1 &
pid=$!
for _ in $(seq 600); do [ -e "$work/ck/checkpoint.pt" ] && break; sleep 0.1; done
kill -9 "$pid" 2>/dev/null || true
wait "$pid" 2>/dev/null || true
[ -e "$work/ck/checkpoint.pt" ] || { echo "no checkpoint written"; exit 1; }
mkdir -p "$work/ck2"
cp "$work/ck/checkpoint.pt" "$work/ck2/"
one_line_error train-embedding --family "$fam" --out "$work/ck2" --epochs1 2 --epochs2 2 --threads 1
grep -q "checkpoint is for other data or options" "$work/err.log" || { cat "$work/err.log"; exit 1; }
# A readable archive that is no checkpoint (a model's embedding.pt) names the file, with the flag too.
mkdir -p "$work/ck3"
cp "$run/model/embedding.pt" "$work/ck3/checkpoint.pt"
one_line_error train-embedding --family "$fam" --out "$work/ck3" --epochs1 2 --epochs2 2 --threads 1 --restart-on-mismatch
grep -q "ck3/checkpoint.pt: not a training checkpoint" "$work/err.log" || { cat "$work/err.log"; exit 1; }
cp "$work/ck/checkpoint.pt" "$run/model/"
rm "$run/embedding.json"
"$bin" "${args[@]}" > "$work/ckpt.log" 2> "$work/ckpt.err" || { cat "$work/ckpt.log" "$work/ckpt.err"; exit 1; }
grep -q "checkpoint.pt is for other data or options; removed, training from the start" "$work/ckpt.err" || { echo "the other checkpoint:"; cat "$work/ckpt.err"; exit 1; }
[ ! -e "$run/model/checkpoint.pt" ] || { echo "the checkpoint survived"; exit 1; }
echo "demo.family passed"
