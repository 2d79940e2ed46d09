// Skeleton (.mhskel), skin weights (.mhw) and the base-mesh vertex reader.
#include <gtest/gtest.h>

#include "body/skeleton.h"
#include "body_fixture.h"
#include "mesh/errors.h"

namespace lcol {
namespace {

using test::asset;
using test::full_body;
using test::temp_file;

TEST(Skeleton, DefaultSkeletonStructure) {
  const Skeleton& s = full_body().skeleton();
  EXPECT_EQ(s.num_bones(), 163);
  int roots = 0;
  for (int b = 0; b < s.num_bones(); ++b) {
    const Bone& bone = s.bone(b);
    EXPECT_LT(bone.parent, b) << bone.name;  // parents first
    if (bone.parent < 0) ++roots;
    EXPECT_EQ(s.find(bone.name), b);
    // Orthonormal right-handed rest frame with y along the bone.
    EXPECT_LT((bone.frame.transpose() * bone.frame - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(bone.frame.determinant(), 1.0, 1e-12);
    const Vec3 d = bone.tail - bone.head;
    if (d.norm() > 0) {
      EXPECT_NEAR(d.normalized().dot(bone.frame.col(1)), 1.0, 1e-12) << bone.name;
    }
  }
  EXPECT_EQ(roots, 1);
  EXPECT_EQ(s.bone(0).name, "root");
  // Joints are means of base-mesh vertices: the elbow lies between shoulder and wrist.
  const Bone& fore = s.bone(s.index("lowerarm01.L"));
  EXPECT_GT(fore.head.x(), 2.5);
  EXPECT_LT(fore.head.x(), 3.5);
  EXPECT_EQ(s.bone(s.index("lowerarm01.L")).parent, s.index("upperarm02.L"));
  EXPECT_TRUE(s.is_descendant(s.index("finger3-3.L"), s.index("lowerarm01.L")));
  EXPECT_FALSE(s.is_descendant(s.index("finger3-3.R"), s.index("lowerarm01.L")));
  EXPECT_EQ(s.find("no such bone"), -1);
  EXPECT_THROW(s.index("no such bone"), InvalidArgument);
}

TEST(Skeleton, WeightsAreNormalisedSparseRows) {
  const SkinWeights& w = full_body().weights();
  ASSERT_EQ(w.num_vertices, 13380);
  ASSERT_EQ(w.offset.size(), size_t(w.num_vertices) + 1);
  int most = 0;
  for (int v = 0; v < w.num_vertices; ++v) {
    double sum = 0;
    ASSERT_GE(w.influences(v), 1);
    most = std::max(most, w.influences(v));
    for (int k = w.offset[size_t(v)]; k < w.offset[size_t(v) + 1]; ++k) {
      EXPECT_GT(w.weight[size_t(k)], 0);
      if (k > w.offset[size_t(v)]) {
        EXPECT_LT(w.bone[size_t(k) - 1], w.bone[size_t(k)]);
      }
      sum += w.weight[size_t(k)];
    }
    ASSERT_NEAR(sum, 1.0, 1e-12) << "vertex " << v;
  }
  EXPECT_LE(most, 12);
}

TEST(Skeleton, BaseMeshStartsWithTheBody) {
  const Vertices base = read_obj_vertex_positions(asset("base.obj"));
  EXPECT_EQ(base.rows(), 19158);
  EXPECT_EQ(base.topRows(13380), full_body().rest());
}

// --- malformed input -------------------------------------------------------------------

Vertices tiny_base() {
  Vertices V(4, 3);
  V << 0, 0, 0, 0, 1, 0, 0, 2, 0, 1, 2, 0;
  return V;
}

const char* kTinySkel = R"({"bones": {
  "a": {"head": "j0", "tail": "j1", "parent": null, "rotation_plane": "p"},
  "b": {"head": "j1", "tail": "j2", "parent": "a", "rotation_plane": "p"}},
  "joints": {"j0": [0], "j1": [1], "j2": [2, 3]},
  "planes": {"p": ["j0", "j1", "j2"]}})";

TEST(Skeleton, TinySkeletonParses) {
  const Skeleton s = Skeleton::from_mhskel(temp_file("tiny.mhskel", kTinySkel), tiny_base());
  ASSERT_EQ(s.num_bones(), 2);
  EXPECT_EQ(s.bone(1).parent, 0);
  EXPECT_NEAR((s.bone(1).tail - Vec3(0.5, 2, 0)).norm(), 0, 1e-15);  // mean of vertices 2, 3
}

void expect_parse_error(const std::string& name, const std::string& text, std::int64_t line = -1) {
  try {
    Skeleton::from_mhskel(temp_file(name, text), tiny_base());
    ADD_FAILURE() << name << ": no exception";
  } catch (const ParseError& e) {
    EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    if (line >= 0) {
      EXPECT_EQ(e.line(), line) << e.what();
    }
  }
}

TEST(Skeleton, MalformedSkeletonsThrowParseError) {
  expect_parse_error("garbage.mhskel", "{\n\"bones\": {\n  oops\n}}", 3);
  expect_parse_error("empty.mhskel", "");
  expect_parse_error("array.mhskel", "[1, 2]");
  expect_parse_error("nobones.mhskel", R"({"joints": {"j0": [0]}})");
  expect_parse_error("badjoint.mhskel",
                     R"({"bones": {"a": {"head": "j0", "tail": "zz"}}, "joints": {"j0": [0]}})");
  expect_parse_error("range.mhskel",
                     R"({"bones": {"a": {"head": "j0", "tail": "j0"}}, "joints": {"j0": [99]}})");
  expect_parse_error("negative.mhskel",
                     R"({"bones": {"a": {"head": "j0", "tail": "j0"}}, "joints": {"j0": [-1]}})");
  expect_parse_error("notint.mhskel",
                     R"({"bones": {"a": {"head": "j0", "tail": "j0"}}, "joints": {"j0": [0.5]}})");
  expect_parse_error("parent.mhskel",
                     R"({"bones": {"a": {"head": "j0", "tail": "j0", "parent": "x"}}, "joints": {"j0": [0]}})");
  expect_parse_error("cycle.mhskel", R"({"bones": {
      "a": {"head": "j0", "tail": "j0", "parent": "b"},
      "b": {"head": "j0", "tail": "j0", "parent": "a"}}, "joints": {"j0": [0]}})");
  EXPECT_THROW(Skeleton::from_mhskel("/nonexistent/x.mhskel", tiny_base()), IoError);
}

TEST(Skeleton, MalformedWeightsThrowParseError) {
  const Skeleton s = Skeleton::from_mhskel(temp_file("tiny2.mhskel", kTinySkel), tiny_base());
  const SkinWeights w = read_mhw(
      temp_file("ok.mhw", R"({"weights": {"a": [[0, 0.5], [1, 2.0]], "b": [[0, 1.5], [7, 1]],
                              "unknown": [[1, 1]]}})"),
      s, 2);
  ASSERT_EQ(w.num_vertices, 2);
  EXPECT_EQ(w.influences(0), 2);
  EXPECT_DOUBLE_EQ(w.weight[0], 0.25);  // 0.5 / (0.5 + 1.5), bone a
  EXPECT_EQ(w.influences(1), 1);        // the unknown bone is dropped, vertex 7 ignored
  EXPECT_DOUBLE_EQ(w.weight[2], 1.0);

  for (const auto& [name, text] : std::vector<std::pair<std::string, std::string>>{
           {"garbage.mhw", "{\"weights\": {\"a\": [[0, 1]"},
           {"noweights.mhw", R"({"w": {}})"},
           {"negative.mhw", R"({"weights": {"a": [[0, -1], [1, 1]]}})"},
           {"negvertex.mhw", R"({"weights": {"a": [[-3, 1], [0, 1], [1, 1]]}})"},
           {"pair.mhw", R"({"weights": {"a": [[0, 1, 2], [1, 1]]}})"},
           {"missing.mhw", R"({"weights": {"a": [[0, 1]]}})"},  // vertex 1 has no weight
       }) {
    EXPECT_THROW(read_mhw(temp_file(name, text), s, 2), ParseError) << name;
  }
}

TEST(Skeleton, MalformedBaseMeshThrowsParseError) {
  EXPECT_THROW(read_obj_vertex_positions(temp_file("bad.obj", "v 1 2\n")), ParseError);
  EXPECT_THROW(read_obj_vertex_positions(temp_file("nan.obj", "v 1 2 nan\n")), ParseError);
  EXPECT_THROW(read_obj_vertex_positions(temp_file("none.obj", "f 1 2 3\n")), ParseError);
  try {
    read_obj_vertex_positions(temp_file("line.obj", "v 0 0 0\n# c\nv 1 x 2\n"));
    ADD_FAILURE();
  } catch (const ParseError& e) {
    EXPECT_EQ(e.line(), 3);
  }
}

}  // namespace
}  // namespace lcol
