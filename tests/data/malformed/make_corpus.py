#!/usr/bin/env python3
"""Regenerates the malformed-input corpus used by tests/mesh/test_malformed.cpp.

Every file here is small and committed; run this script from any folder to rebuild them.
The multi-megabyte single-line file is not committed: the test generates it in a temp dir.
"""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def write(name, data):
    if isinstance(data, str):
        data = data.encode()
    with open(os.path.join(HERE, name), "wb") as f:
        f.write(data)


TRI = "v 0 0 0\nv 1 0 0\nv 0 1 0\n"

write("empty.obj", b"")
write("garbage.obj", bytes(range(256)) * 4)
write("zero_index.obj", "# zero index\n" + TRI + "f 0 1 2\n")                  # line 5
write("out_of_range.obj",
      TRI + "f 1 2 3\nf 1 3 5\n")                                               # line 5
write("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n")                     # line 2
write("short_face.obj", TRI + "\nf 1 2\n")                                      # line 5
write("no_faces.obj", "# only vertices\n" + TRI)

write("inf.off", "OFF\n3 1 0\n0 0 0\n1 0 inf\n0 1 0\n3 0 1 2\n")              # line 4
write("absurd_count.off", "OFF\n1000000000000 1000000000000 0\n0 0 0\n")
write("negative_count.off", "OFF\n-3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")     # line 2


def ply_header(fmt, nv, nf, vtype="float"):
    return (f"ply\nformat {fmt} 1.0\nelement vertex {nv}\n"
            f"property {vtype} x\nproperty {vtype} y\nproperty {vtype} z\n"
            f"element face {nf}\nproperty list uchar int vertex_indices\nend_header\n").encode()


write("truncated_binary.ply",
      ply_header("binary_little_endian", 10, 1) + struct.pack("<12f", *range(12)))
write("truncated_ascii.ply",
      ply_header("ascii", 4, 1) + b"0 0 0\n1 0 0\n")                            # ends at line 11
write("absurd_count.ply",
      ply_header("binary_little_endian", 1000000000000, 1) + struct.pack("<3f", 0, 0, 0))
write("truncated_big_endian.ply",
      ply_header("binary_big_endian", 3, 1) + struct.pack(">6f", 0, 0, 0, 1, 0, 0))
write("bad_header.ply",
      b"ply\nformat ascii 1.0\nelement vertex 3\nproperty flaot x\n"            # line 4
      b"property float y\nproperty float z\nelement face 1\n"
      b"property list uchar int vertex_indices\nend_header\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
write("out_of_range.ply",
      ply_header("ascii", 3, 2) + b"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 2 3\n")  # line 14
write("nan.ply",
      ply_header("binary_little_endian", 3, 1)
      + struct.pack("<9f", 0, 0, 0, 1, 0, float("nan"), 0, 1, 0) + struct.pack("<B3i", 3, 0, 1, 2))
write("negative_list_count.ply",
      ply_header("binary_little_endian", 3, 1).replace(b"list uchar", b"list char")
      + struct.pack("<9f", 0, 0, 0, 1, 0, 0, 0, 1, 0) + struct.pack("<b3i", -1, 0, 1, 2))

# Two meshes with the same vertex count and different face lists.
QUAD = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
write("family_mismatch/a.obj", QUAD + "f 1 2 3\nf 1 3 4\n")
write("family_mismatch/b.obj", QUAD + "f 1 2 4\nf 2 3 4\n")
