// Inputs found by fuzzing (fuzz/, scripts/fuzz.sh) that once got past the readers and broke
// what came after them; each is in tests/data/malformed and must now be a typed error.
#include <gtest/gtest.h>

#include "collision/self_collision.h"
#include "mesh/io.h"
#include "test_util.h"

namespace lcol::test {
namespace {

std::string malformed(const std::string& name) { return kMalformed + "/" + name; }

// fuzz_obj: `f -3 -9223372036854775808` negated INT64_MIN in the relative-index check (UBSan:
// signed overflow). It is an out-of-range relative index like any other.
TEST(FuzzRegression, MostNegativeRelativeObjIndexIsAnOrdinaryRangeError) {
  expect_parse_error([] { read_mesh(malformed("int64_min_index.obj")); },
                     {"int64_min_index.obj:4: ", "relative vertex index -9223372036854775808 out of range"}, 4);
}

// fuzz_check: `f 1 4 1` (a face repeating a vertex) was read, and the exact detector's
// shared-edge test then indexed vertex -1 (an out-of-bounds read; an Eigen assertion in the
// fuzzing build). The readers reject such faces, in every format.
TEST(FuzzRegression, FaceRepeatingAVertexIsRejectedInEveryFormat) {
  expect_parse_error([] { read_mesh(malformed("repeated_index.obj")); },
                     {"repeated_index.obj:8: ", "face repeats vertex index 1"}, 8);
  expect_parse_error([] { read_mesh(malformed("repeated_index.off")); },
                     {"repeated_index.off:8: ", "face repeats vertex index 3"}, 8);
  expect_parse_error([] { read_mesh(malformed("repeated_index.ply")); },
                     {"repeated_index.ply: ", "face 1 (byte offset 230)",
                      "face repeats vertex index 2"},
                     0);
  // The ASCII PLY body and long polygons (sorted check) too.
  const std::string dir = temp_dir();
  const std::string ply = write_file(
      dir + "/rep.ply",
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n3 0 1 1\n");
  expect_parse_error([&] { read_ply(ply); }, {"rep.ply:13: ", "face repeats vertex index 1"}, 13);
  std::string obj;
  for (int i = 0; i < 40; ++i) obj += "v " + std::to_string(i) + " " + std::to_string(i % 7) + " 0\n";
  obj += "f";
  for (int i = 1; i <= 40; ++i) obj += " " + std::to_string(i);
  obj += " 17\n";
  const std::string long_face = write_file(dir + "/long_face.obj", obj);
  expect_parse_error([&] { read_obj(long_face); }, {"long_face.obj:41: ", "repeats vertex index 17"},
                     41);
}

// The same faces built in memory: the detector refuses them with the typed error instead of
// reading out of bounds (validate_mesh checks distinct corners).
TEST(FuzzRegression, DetectorRejectsAFaceRepeatingAVertex) {
  Vertices V(4, 3);
  V << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 1;
  Faces F(2, 3);
  F << 0, 1, 2, 0, 3, 0;
  try {
    SelfCollisionDetector det(F, V);
    FAIL() << "no InvalidArgument";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("face 1 repeats vertex index 0"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace lcol::test
