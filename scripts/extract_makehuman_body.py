#!/usr/bin/env python3
"""Extracts the skin (group `body`) of the CC0 MakeHuman base mesh into a plain OBJ.

The body group uses exactly the base mesh's vertices 1..13380, so vertex indices (and hence
the skin weights of default_weights.mhw, which refer to base mesh vertices) are unchanged.
Quads are split along the diagonal (v0, v2). Usage:
    scripts/extract_makehuman_body.py ../shared/data/makehuman/base.obj assets/makehuman/body.obj
"""
import sys

src, dst = sys.argv[1], sys.argv[2]
verts, faces, group = [], [], None
with open(src) as f:
    for line in f:
        if line.startswith("v "):
            verts.append(line.split()[1:4])
        elif line.startswith("g "):
            group = line.split()[1]
        elif line.startswith("f ") and group == "body":
            idx = [int(c.split("/")[0]) for c in line.split()[1:]]
            for k in range(1, len(idx) - 1):
                faces.append((idx[0], idx[k], idx[k + 1]))
used = max(max(t) for t in faces)
with open(dst, "w") as out:
    out.write("# MakeHuman base body (group 'body'), CC0 1.0, see LICENSE.ASSETS.md\n")
    out.write(f"# {used} vertices, {len(faces)} triangles (quads split)\n")
    for v in verts[:used]:
        out.write("v " + " ".join(v) + "\n")
    for t in faces:
        out.write("f %d %d %d\n" % t)
