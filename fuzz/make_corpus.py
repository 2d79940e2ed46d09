#!/usr/bin/env python3
"""Writes the seed corpus of the libFuzzer targets (fuzz/corpus/<target>/): small valid meshes
in every variant the readers accept, plus the malformed inputs of tests/data/malformed.

Run from any folder; it only adds or overwrites the seed_* files. Files that fuzzing found
and that were worth keeping are committed next to them as found_*.
"""
import os
import shutil
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
MALFORMED = os.path.join(HERE, "..", "tests", "data", "malformed")


def write(target, name, data):
    d = os.path.join(HERE, "corpus", target)
    os.makedirs(d, exist_ok=True)
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(d, "seed_" + name), "wb") as f:
        f.write(data)


def copy_malformed(target, ext):
    for name in sorted(os.listdir(MALFORMED)):
        p = os.path.join(MALFORMED, name)
        if os.path.isfile(p) and name.endswith(ext):
            with open(p, "rb") as f:
                write(target, "malformed_" + name, f.read())


# A tetrahedron and a quad, the smallest closed and open meshes.
TET_V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
TET_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]

# ---- OBJ ----
obj_tet = "".join(f"v {x} {y} {z}\n" for x, y, z in TET_V) + "".join(
    f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in TET_F)
write("obj", "tet.obj", obj_tet)
write("obj", "quad_slashes.obj",
      "# comment\nmtllib a.mtl\no quad\nv 0 0 0\nv 1 0 0 1\nv 1 1 0 0.5 0.5 0.5\nv 0 1 0\n"
      "vt 0 0\nvn 0 0 1\ng g1\nusemtl m\ns off\nf 1/1/1 2/1/1 3//1 4/1\n")
write("obj", "negative.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\r\nv 0 0 1\nf 1 2 -1\n")
write("obj", "forward.obj", "f 1 2 3\nv 0 0 0\nv 1e-300 0 0\nv 0 1E+3 .5\n")
write("obj", "continued.obj", "v 0 \\\n0 0\nv 1 0 0 \\ # c\n\nv 0 1 0\nf 1 \\\r\n2 3\n")
copy_malformed("obj", ".obj")

# ---- OFF ----
off_tet = f"OFF\n{len(TET_V)} {len(TET_F)} 0\n" + "".join(
    f"{x} {y} {z}\n" for x, y, z in TET_V) + "".join(f"3 {a} {b} {c}\n" for a, b, c in TET_F)
write("off", "tet.off", off_tet)
write("off", "coff.off",
      "COFF # colours\n\n4 1 4\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n1 1 0 0 0 255 255\n"
      "0 1 0 9 9 9 255\n4 0 1 2 3 0.5 0.5 0.5\n")
write("off", "counts_same_line.off", "OFF 3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
write("off", "counts_split.off", "OFF\n3\n1\n0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
write("off", "counts_glued.off", "OFF3 1\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
copy_malformed("off", ".off")


# ---- PLY ----
def ply_header(fmt, nv, nf, vtype="float", extra_v="", list_t="uchar int", extra_f="",
               extra_elements=""):
    return (f"ply\nformat {fmt} 1.0\ncomment seed\nelement vertex {nv}\n"
            f"property {vtype} x\nproperty {vtype} y\nproperty {vtype} z\n{extra_v}"
            f"element face {nf}\nproperty list {list_t} vertex_indices\n{extra_f}"
            f"{extra_elements}end_header\n").encode()


ascii_tet = ply_header("ascii", 4, 4) + "".join(
    f"{x} {y} {z}\n" for x, y, z in TET_V).encode() + "".join(
    f"3 {a} {b} {c}\n" for a, b, c in TET_F).encode()
write("ply_ascii", "tet.ply", ascii_tet)
write("ply_ascii", "colours_quad.ply",
      ply_header("ascii", 4, 1, "double", "property uchar red\n", "uchar uint",
                 "property uchar red\n", "element edge 1\nproperty int a\nproperty int b\n")
      + b"0 0 0 1\n1 0 0 2\n1 1 0 3\n0 1 0 4\n4 0 1 2 3 7\n0 1\n")
write("ply_ascii", "crlf.ply", ascii_tet.replace(b"\n", b"\r\n"))
for name in ("truncated_ascii.ply", "out_of_range.ply", "bad_header.ply"):
    with open(os.path.join(MALFORMED, name), "rb") as f:
        write("ply_ascii", "malformed_" + name, f.read())


def binary_ply(vtype, vfmt, list_t, cfmt, ifmt, extra_v="", vextra=b"", extra_f="", fextra=b"",
               order="<"):
    body = b"".join(struct.pack(order + "3" + vfmt, *v) + vextra for v in TET_V)
    body += b"".join(struct.pack(order + cfmt, 3) + struct.pack(order + "3" + ifmt, *f) + fextra
                     for f in TET_F)
    fmt = "binary_big_endian" if order == ">" else "binary_little_endian"
    return ply_header(fmt, 4, 4, vtype, extra_v, list_t, extra_f) + body


write("ply_binary", "tet_float.ply", binary_ply("float", "f", "uchar int", "B", "i"))
write("ply_binary", "tet_double_uint.ply", binary_ply("double", "d", "uchar uint", "B", "I"))
write("ply_binary", "tet_short_ushort.ply",
      binary_ply("short", "h", "ushort ushort", "H", "H", "property uchar red\n", b"\x07",
                 "property float q\n", struct.pack("<f", 1.5)))
write("ply_binary", "tet_int8_list.ply", binary_ply("char", "b", "char int", "b", "i"))
write("ply_binary", "tet_big_endian.ply", binary_ply("double", "d", "ushort int", "H", "i", order=">"))
for name in ("truncated_binary.ply", "absurd_count.ply", "truncated_big_endian.ply", "nan.ply",
             "negative_list_count.ply"):
    with open(os.path.join(MALFORMED, name), "rb") as f:
        write("ply_binary", "malformed_" + name, f.read())

# ---- family: files separated by "\n@@@@\n", each prefixed by 'o', 'p' or 'f' ----
SEP = b"\n@@@@\n"
write("family", "two_obj", b"o" + obj_tet.encode() + SEP + b"o" + obj_tet.replace("0 0 1", "0 0 2").encode())
write("family", "mixed", b"o" + obj_tet.encode() + SEP + b"f" + off_tet.encode() + SEP + b"p" + ascii_tet)
write("family", "mismatch",
      b"o" + obj_tet.encode() + SEP + b"o" + obj_tet.replace("f 1 3 2", "f 1 2 3").encode())
write("family", "sizes", b"o" + obj_tet.encode() + SEP + b"ov 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")

# ---- check: OBJ meshes for the detector, degenerate ones included ----
write("check", "tet.obj", obj_tet)
write("check", "crossing.obj",
      "v 0 0 0\nv 2 0 0\nv 0 2 0\nv 0.5 0.5 -1\nv 0.5 0.5 1\nv 1.5 1.5 1\nf 1 2 3\nf 4 5 6\n")
write("check", "degenerate.obj",
      "v 0 0 0\nv 0 0 0\nv 0 0 0\nv 1 1 1\nf 1 2 3\nf 1 2 3\nf 3 2 1\nf 1 4 1\nf 4 4 4\n")
write("check", "coplanar.obj",
      "v 0 0 0\nv 2 0 0\nv 0 2 0\nv 1 0 0\nv 3 0 0\nv 1 2 0\nf 1 2 3\nf 4 5 6\n")
write("check", "fan.obj",
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv -1 0 0\nv 0 -1 0\nv 0 0 1\n"
      "f 1 2 3\nf 1 3 4\nf 1 4 5\nf 1 5 2\nf 1 2 6\nf 1 6 3\nf 2 3 6\n")

# ---- acap: OBJ meshes for the ACAP model (the check seeds and a small open grid) ----
for name in ("tet.obj", "degenerate.obj", "coplanar.obj", "fan.obj"):
    with open(os.path.join(HERE, "corpus", "check", "seed_" + name), "rb") as f:
        write("acap", name, f.read())
N = 4
grid = "".join(f"v {i} {j} {0.1 * ((i * j) % 3)}\n" for j in range(N) for i in range(N))
for j in range(N - 1):
    for i in range(N - 1):
        a = j * N + i + 1
        grid += f"f {a} {a + 1} {a + N + 1}\nf {a} {a + N + 1} {a + N}\n"
write("acap", "grid.obj", grid)
