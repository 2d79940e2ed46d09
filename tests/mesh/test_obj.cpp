// OBJ reader and writer.
#include <gtest/gtest.h>

#include <chrono>

#include "mesh/io.h"
#include "test_util.h"

namespace lcol::test {
namespace {

TEST(Obj, RoundTripIsBitwiseExact) {
  const TriMesh m = awkward_mesh();
  const std::string path = temp_dir() + "/m.obj";
  write_obj(path, m.V, m.F);
  const TriMesh r = read_obj(path);
  EXPECT_TRUE(bitwise_equal(r.V, m.V));
  EXPECT_EQ(r.F, m.F);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  EXPECT_TRUE(std::signbit(r.V(0, 0)));  // -0.0 survives
}

TEST(Obj, FeaturesAndIgnoredStatements) {
  const std::string path = write_file(temp_dir() + "/features.obj",
                                      "# comment\r\n"
                                      "mtllib scene.mtl\r\n"
                                      "o thing\r\n"
                                      "g group1 group2\r\n"
                                      "v 0 0 0\r\n"
                                      "v 1 0 0 1.0\r\n"  // optional w
                                      "v 1 1 0\r\n"
                                      "v 0 1 0  # trailing comment\r\n"
                                      "v 2 0 0 0.5 0.5 0.5\r\n"  // vertex colour extension
                                      "vn 0 0 1\r\n"
                                      "vt 0.5 0.5\r\n"
                                      "\r\n"
                                      "usemtl skin\r\n"
                                      "s 1\r\n"
                                      "f 1/1/1 2/1/1 3/1/1 4/1/1\r\n"  // quad -> 2 triangles
                                      "f -5//1 -3//1 -1//1\r\n"        // relative: 1 3 5
                                      "s off\r\n"
                                      "f 2/1 5/ 3//\r\n"  // empty texture/normal parts
                                      "f\t1 2 3 4 5\r\n"  // pentagon -> 3 triangles
                                      "l 1 2\r\n");
  const TriMesh m = read_obj(path);
  ASSERT_EQ(m.V.rows(), 5);
  EXPECT_EQ(m.V.row(1), Eigen::RowVector3d(1, 0, 0));
  EXPECT_EQ(m.V.row(4), Eigen::RowVector3d(2, 0, 0));
  Faces expected(7, 3);
  expected << 0, 1, 2,  //
      0, 2, 3,          //
      0, 2, 4,          //
      1, 4, 2,          //
      0, 1, 2,          //
      0, 2, 3,          //
      0, 3, 4;
  EXPECT_EQ(m.F, expected);
}

TEST(Obj, ReadsLastLineWithoutNewline) {
  const std::string path = write_file(temp_dir() + "/m.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3");
  EXPECT_EQ(read_obj(path).F.rows(), 1);
}

TEST(Obj, LineOfExactlyOneMebibyteIsAccepted) {
  // The limit is on the line content: 1 MiB is fine, one byte more is not.
  const std::string dir = temp_dir();
  const std::string body = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  const std::string ok =
      write_file(dir + "/ok.obj", "#" + std::string((1 << 20) - 1, 'x') + "\r\n" + body);
  EXPECT_EQ(read_obj(ok).V.rows(), 3);
  const std::string bad =
      write_file(dir + "/bad.obj", body + "#" + std::string(1 << 20, 'x') + "\n");
  expect_parse_error([&] { read_obj(bad); }, {"bad.obj:5:", "line longer than 1048576 bytes"}, 5);
}

// A backslash at the end of a line continues the statement (OBJ specification), also after
// blanks, with CRLF and before a comment; it reads as the joined line would.
TEST(Obj, BackslashContinuesAStatementOnTheNextLine) {
  const std::string dir = temp_dir();
  const std::string one = write_file(dir + "/one.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3 4\n");
  const std::string cont = write_file(
      dir + "/cont.obj", "v 0 \\\n0 0\nv 1\\\r\n 0 0 # x\nv 0 1 \\  # comment after the backslash\n0\nv 0 0 1\n"
                         "f 1 \\\n2 \\\n3 4\n");
  const TriMesh a = read_obj(one), b = read_obj(cont);
  EXPECT_EQ(b.V, a.V);
  EXPECT_EQ(b.F, a.F);
  // Errors name the line where the statement ends.
  const std::string bad = write_file(dir + "/bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 \\\nzz\nf 1 2 3\n");
  expect_parse_error([&] { read_obj(bad); }, {"bad.obj:4:", "expected a number, found 'zz'"}, 4);
  // A continuation may not grow past the 1 MiB line limit.
  std::string longer;
  for (int k = 0; k < 3; ++k) longer += "#" + std::string(1 << 19, 'x') + "\n";  // comments do not count
  std::string huge = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3";
  for (int k = 0; k < 5; ++k) huge += " \\\n" + std::string(1 << 18, ' ') + "1";
  const std::string big = write_file(dir + "/big.obj", longer + huge + "\n");
  expect_parse_error([&] { read_obj(big); }, {"big.obj:", "longer than 1048576 bytes"});
}

TEST(Obj, RelativeIndexBeforeFirstVertex) {
  const std::string path =
      write_file(temp_dir() + "/rel.obj", "v 0 0 0\nv 1 0 0\nf -1 -2 -3\nv 0 1 0\n");
  expect_parse_error([&] { read_obj(path); }, {"rel.obj:3:", "relative vertex index -3"}, 3);
}

TEST(Obj, ForwardReferencesResolveAfterAllVertices) {
  // Faces may name vertices defined later; only the final count decides the range.
  const std::string path =
      write_file(temp_dir() + "/fwd.obj", "f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n");
  EXPECT_EQ(read_obj(path).F.rows(), 1);
}

TEST(Obj, RejectsBadCornersAndStatements) {
  const std::string dir = temp_dir();
  const std::string head = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
  struct Case {
    std::string body, part;
  } cases[] = {
      {"f 1/a 2 3\n", "invalid face corner '1/a'"},
      {"f 1//2.5 2 3\n", "invalid face corner '1//2.5'"},
      {"f 1/2/3/4 2 3\n", "invalid face corner"},
      {"f 1 2 x\n", "invalid face corner 'x'"},
      {"f 1 2 99999999999\n", "vertex index 99999999999 out of range"},
      {"v 1 2 abc\n", "expected a number, found 'abc'"},
      {"v 1 2\n", "expected 3 coordinates, found 2"},
      {"v 1 2 3 4 5\n", "found 5 values"},
      {"v 1 2 -inf\n", "coordinate is not finite (-inf)"},
      {"v 1 2 1e999\n", "coordinate is not finite (1e999)"},
      {"vertex 1 2 3\n", "unknown statement 'vertex'"},
  };
  for (const auto& c : cases) {
    const std::string path = write_file(dir + "/bad.obj", head + c.body);
    expect_parse_error([&] { read_obj(path); }, {"bad.obj:4: ", c.part}, 4);
  }
}

TEST(Obj, MissingFileIsIoError) {
  EXPECT_THROW(read_obj(temp_dir() + "/missing.obj"), IoError);
  EXPECT_THROW(read_obj(temp_dir()), IoError);  // a folder
}

TEST(Obj, ReadsScape) {
  LCOL_REQUIRE_SCAPE();
  const TriMesh m = read_obj(kScape + "/1.obj");
  EXPECT_EQ(m.V.rows(), 2161);
  EXPECT_EQ(m.F.rows(), 4318);
  EXPECT_EQ(m.V.row(0), Eigen::RowVector3d(0.0176488, -0.0854527, 0.270707));
  EXPECT_GE(m.F.minCoeff(), 0);
  EXPECT_EQ(m.F.maxCoeff(), 2160);
  EXPECT_NO_THROW(validate_mesh(m.V, m.F, "scape"));
}

TEST(Obj, ScapeRoundTripThroughEveryFormat) {
  LCOL_REQUIRE_SCAPE();
  const TriMesh m = read_obj(kScape + "/1.obj");
  const std::string dir = temp_dir();
  for (const char* name : {"s.obj", "s.off", "s.ply", "S.PLY"}) {
    const std::string path = dir + "/" + name;
    write_mesh(path, m.V, m.F);
    const TriMesh r = read_mesh(path);
    EXPECT_TRUE(bitwise_equal(r.V, m.V)) << name;
    EXPECT_EQ(r.F, m.F) << name;
  }
}

}  // namespace
}  // namespace lcol::test
