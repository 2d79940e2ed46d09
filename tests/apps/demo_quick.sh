#!/usr/bin/env bash
# ctest demo.quick: `lcollision demo --quick` end to end on the built-in body, then checks its
# outputs and that a rerun resumes (every stage kept, nothing recomputed).
# Usage: demo_quick.sh LCOLLISION_BINARY RUN_DIR
set -euo pipefail
bin="$1"
run="$2"
rm -rf "$run"
"$bin" demo --quick --out "$run" > "$run.log" 2>&1 || { cat "$run.log"; exit 1; }
cat "$run.log"
for f in run.json embedding.json domains.ply samples.h5 detector.pt evaluate.json \
         bench_detect.json resolve/summary.json resolve/poses.json report/index.html; do
  [ -s "$run/$f" ] || { echo "missing $run/$f"; exit 1; }
done
/usr/bin/python3 - "$run" <<'PY'
import json, sys, os
run = sys.argv[1]
r = json.load(open(os.path.join(run, "run.json")))
s = r["summary"]
ev = json.load(open(os.path.join(run, "evaluate.json")))
rs = json.load(open(os.path.join(run, "resolve", "summary.json")))
poses = json.load(open(os.path.join(run, "resolve", "poses.json")))
assert set(r["stages"]) >= {"poses", "stage1", "augment", "stage2", "evaluate", "response", "report"}, r["stages"]
assert 0 <= ev["classify"] <= 1 and ev["samples"] > 0, ev
# The classifier must beat always answering the majority class on its validation split.
assert ev["classify"] > max(ev["collision_share"], 1 - ev["collision_share"]) - 0.02, ev
assert rs["poses"] == len(poses) == 10, rs
# Certified means the exact detector found no pair in the output.
for p in poses:
    if p["certified"]:
        assert p["pairs_after"] == 0 and p["energy_after"] == 0, p
    assert p["pairs_before"] > 0, p
assert s["certified_rate"] == rs["certified_rate"]
# Stage-1 errors in mm of the decimetre body (--unit-mm 100), not as if it were in metres.
emb = json.load(open(os.path.join(run, "embedding.json")))
assert emb["unit_mm"] == 100, emb
html = open(os.path.join(run, "report", "index.html")).read()
assert "<html" in html.lower() and "three" in html.lower()
print("demo outputs ok: classify %.3f, certified %.2f" % (ev["classify"], rs["certified_rate"]))
PY
# Resume: every stage is kept.
"$bin" demo --quick --out "$run" > "$run.rerun.log" 2>&1 || { cat "$run.rerun.log"; exit 1; }
kept=$(grep -c "(done, kept)" "$run.rerun.log" || true)
[ "$kept" -ge 7 ] || { echo "rerun recomputed stages:"; cat "$run.rerun.log"; exit 1; }
# A stage whose output was deleted since is run again (not reported as kept), to the same bytes.
sum_before=$(sha256sum < "$run/detector.pt")
rm "$run/detector.pt"
"$bin" demo --quick --out "$run" > "$run.rerun2.log" 2>&1 || { cat "$run.rerun2.log"; exit 1; }
grep -q "detector.pt is missing: again" "$run.rerun2.log" || { echo "a missing detector.pt was kept:"; cat "$run.rerun2.log"; exit 1; }
[ "$(sha256sum < "$run/detector.pt")" = "$sum_before" ] || { echo "stage 2 rerun gave another detector"; exit 1; }
# An edited pose file is written again by the poses stage (body sample --check), so stage 1,
# kept only for the files it was trained on (their mark), is kept.
pose_sum=$(sha256sum < "$run/poses/pose_00003.obj")
sed -i '0,/^v /s/^v /v 1/' "$run/poses/pose_00003.obj"
"$bin" demo --quick --out "$run" > "$run.edited.log" 2>&1 || { cat "$run.edited.log"; exit 1; }
[ "$(sha256sum < "$run/poses/pose_00003.obj")" = "$pose_sum" ] || { echo "the edited pose was kept"; exit 1; }
kept=$(grep -c "(done, kept)" "$run.edited.log" || true)
[ "$kept" -ge 7 ] || { echo "a restored pose recomputed stages:"; cat "$run.edited.log"; exit 1; }
# A mesh of another topology among the poses: stage 1 would train on the folder as it is now,
# which it refuses; the demo says so before removing any record.
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' > "$run/poses/zz.obj"
if "$bin" demo --quick --out "$run" > "$run.foreign.log" 2> "$run.foreign.err"; then echo "a foreign mesh trained"; exit 1; fi
grep -q "(again: the meshes of $run/poses changed since it was trained)" "$run.foreign.log" || { cat "$run.foreign.log"; exit 1; }
grep -q "stage 1 cannot train on $run/poses: .*zz.obj.*; nothing in $run was removed" "$run.foreign.err" || { cat "$run.foreign.err"; exit 1; }
for f in embedding.json augment.json samples.h5 detector.pt evaluate.json; do
  [ -e "$run/$f" ] || { echo "$f was removed by a refused stage 1"; exit 1; }
done
rm "$run/poses/zz.obj"
"$bin" demo --quick --out "$run" > "$run.back.log" 2>&1 || { cat "$run.back.log"; exit 1; }
kept=$(grep -c "(done, kept)" "$run.back.log" || true)
[ "$kept" -ge 7 ] || { echo "the restored poses recomputed stages:"; cat "$run.back.log"; exit 1; }
# Other settings in the same folder are refused with one line.
if "$bin" demo --out "$run" > "$run.other.log" 2>&1; then echo "other settings accepted"; exit 1; fi
[ "$(wc -l < "$run.other.log")" -eq 1 ] || { cat "$run.other.log"; exit 1; }
echo "demo.quick passed"
