// OFF reader and writer, format dispatch, validate_mesh and writer failures.
#include <gtest/gtest.h>

#include <cmath>

#include "mesh/io.h"
#include "test_util.h"

namespace lcol::test {
namespace {

TEST(Off, RoundTripIsBitwiseExact) {
  const TriMesh m = awkward_mesh(60, 90, 19);
  const std::string path = temp_dir() + "/m.off";
  write_off(path, m.V, m.F);
  const TriMesh r = read_off(path);
  EXPECT_TRUE(bitwise_equal(r.V, m.V));
  EXPECT_EQ(r.F, m.F);
}

// The counts may be split over lines in every way, and run into the keyword ("OFF3 1 0");
// each spelling reads as the same mesh, and the line numbers of later errors stay right.
TEST(Off, CountsSplitOverLinesOrGluedToTheKeyword) {
  const std::string body = "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  const std::vector<std::string> heads = {
      "OFF\n3 1 0\n",  "OFF 3\n1 0\n",       "OFF\n3\n1\n0\n",         "OFF\n3 1\n0\n",
      "OFF\n3 1\n",    "OFF 3 1\n",          "OFF3 1 0\n",               "OFF3\n1\n",
      "COFF3 1\n",      "OFF\n# c\n3 # v\n\n1 # f\n0\n"};
  for (std::size_t i = 0; i < heads.size(); ++i) {
    SCOPED_TRACE(heads[i]);
    const std::string text =
        heads[i] + (heads[i][0] == 'C' ? "0 0 0 1 1 1\n1 0 0 1 1 1\n0 1 0 1 1 1\n3 0 1 2\n" : body);
    const TriMesh m = read_off(write_file(temp_dir() + "/s" + std::to_string(i) + ".off", text));
    ASSERT_EQ(m.V.rows(), 3);
    EXPECT_EQ(m.V.row(1), Eigen::RowVector3d(1, 0, 0));
    ASSERT_EQ(m.F.rows(), 1);
    EXPECT_EQ(m.F.row(0), Eigen::RowVector3i(0, 1, 2));
  }
  // A bad vertex after split counts is reported on its own line (6), not on a count's.
  const std::string bad = write_file(temp_dir() + "/sbad.off", "OFF\n3\n1\n0\n0 0 0\n1 0\n");
  expect_parse_error([&] { read_off(bad); }, {"sbad.off:6: ", "expected 3 coordinates, found 2"}, 6);
  const std::string bad2 = write_file(temp_dir() + "/sbad2.off", "OFF\n3\n1\n0 0 0\n1 0 0\n");
  expect_parse_error([&] { read_off(bad2); },
                     {"sbad2.off:5: ", "truncated: expected 3 vertices, file ends after 2"}, 5);
}

TEST(Off, CommentsPolygonsAndCountsOnHeaderLine) {
  const std::string path = write_file(temp_dir() + "/p.off",
                                      "# leading comment\n"
                                      "OFF 5 2 0 # counts on the header line\n"
                                      "\n"
                                      "0 0 0\n"
                                      "1 0 0   # comment\n"
                                      "1 1 0\r\n"
                                      "0 1 0\n"
                                      "2 2 2\n"
                                      "4 0 1 2 3 255 0 0\n"  // quad with a colour
                                      "5 0 1 2 3 4\n"
                                      "# trailing comment\n");
  const TriMesh m = read_off(path);
  ASSERT_EQ(m.V.rows(), 5);
  EXPECT_EQ(m.V.row(4), Eigen::RowVector3d(2, 2, 2));
  Faces F(5, 3);
  F << 0, 1, 2, 0, 2, 3, 0, 1, 2, 0, 2, 3, 0, 3, 4;
  EXPECT_EQ(m.F, F);
}

TEST(Off, ColouredAndNormalVariantsIgnoreExtraValues) {
  const std::string dir = temp_dir();
  const std::string coff = write_file(dir + "/c.off",
                                      "COFF\n3 1 3\n0 0 0 255 0 0 255\n1 0 0 0 255 0 255\n"
                                      "0 1 0 0 0 255 255\n3 0 1 2\n");
  const std::string cnoff = write_file(dir + "/cn.off",
                                       "CNOFF\n3 1\n0 0 0 0 0 1 1 1 1 1\n1 0 0 0 0 1 1 1 1 1\n"
                                       "0 1 0 0 0 1 1 1 1 1\n3 2 1 0\n");
  EXPECT_EQ(read_off(coff).V.row(1), Eigen::RowVector3d(1, 0, 0));
  EXPECT_EQ(read_off(cnoff).F.row(0), Eigen::RowVector3i(2, 1, 0));
  const std::string noff = write_file(dir + "/n.off",
                                      "NOFF\n3 1 0\n0 0 0 0 0 1\n1 0 0 0 0 1\n0 1 0 0 0 1\n"
                                      "3 0 1 2\n");
  EXPECT_EQ(read_off(noff).V.row(2), Eigen::RowVector3d(0, 1, 0));
  const std::string four = write_file(dir + "/4.off", "4OFF\n1 1 0\n0 0 0 0\n3 0 0 0\n");
  expect_parse_error([&] { read_off(four); }, {"4.off:1: ", "unsupported OFF variant '4OFF'"}, 1);
}

TEST(Off, DataErrors) {
  const std::string dir = temp_dir();
  struct Case {
    std::string text, part;
    int line;
  } cases[] = {
      {"PLY\n", "not an OFF file: expected 'OFF', found 'PLY'", 1},
      {"OFF\n3 x 0\n", "invalid face count 'x'", 2},
      {"OFF BINARY\n", "unsupported OFF variant (binary)", 1},
      {"OFF\n3\n", "expected vertex, face and edge counts", 2},
      {"OFF\n", "missing vertex and face counts", 1},
      {"OFF\n3\n1 0 7\n", "unexpected value after the edge count", 3},
      {"OFF\n3\n1\n0\n7\n", "truncated: expected 3 vertices, the 2 bytes left in the file cannot hold them", 4},
      {"OFF\n3\n1\n0\n7\n7\n7\n", "expected 3 coordinates, found 1", 5},
      {"OFF\n3 1\nx\n", "invalid edge count 'x'", 3},
      {"OFFx 1 0\n", "not an OFF file: expected 'OFF', found 'OFFx'", 1},
      // Glued counts are plain OFF too: a wrong vertex count is caught on the first face line
      // (it was read as a vertex: 6 vertices, 2 faces, exit 0), and 4 numbers are refused.
      {"OFF6 2 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 3\n3 0 2 3\n3 1 2 3\n",
       "plain OFF, found 4", 6},
      {"OFF3 1 0\n0 0 0 1\n1 0 0\n0 1 0\n3 0 1 2\n", "plain OFF, found 4", 2},
      // A vertex count the file cannot hold is named as such (it blamed the face lines).
      {"OFF\n999999999999 4 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 3\n3 0 2 3\n3 1 2 3\n",
       "truncated: expected 999999999999 vertices, the 56 bytes left in the file cannot hold them", 2},
      {"OFF\n3 1 0\n0 0 0\n1 0 0\n", "truncated: expected 3 vertices, file ends after 2", 4},
      {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n", "truncated: expected 1 faces, file ends after 0", 5},
      {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1\n3 0 1 2\n", "expected 3 coordinates, found 2", 5},
      {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n", "vertex index 3 out of range [0, 3)", 6},
      {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1\n", "expected 3 vertex indices, found 2", 6},
      {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "face has 2 corners, expected at least 3", 6},
      {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n-3 0 1 2\n", "negative corner count -3", 6},
      {"OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n",
       "unexpected content after the last face", 7},
      {"OFF\n0 0 0\n", "no vertices", 0},
      // Plain OFF: exactly x y z (the variants below carry the extra values).
      {"OFF\n3 1 0\n0 0 0\n1 0 0 5\n0 1 0\n3 0 1 2\n",
       "expected 3 numbers (x y z) on a vertex line of plain OFF, found 4", 4},
      {"OFF\n3 1 0\n0 0 0 255 0 0\n1 0 0\n0 1 0\n3 0 1 2\n", "plain OFF, found 6", 3},
  };
  for (const auto& c : cases) {
    const std::string path = write_file(dir + "/d.off", c.text);
    expect_parse_error([&] { read_off(path); }, {"d.off", c.part}, c.line);
  }
}

TEST(Io, ReadMeshDispatchesOnExtension) {
  const TriMesh m = awkward_mesh(10, 12);
  const std::string dir = temp_dir();
  write_obj(dir + "/a.OBJ", m.V, m.F);
  write_off(dir + "/a.Off", m.V, m.F);
  write_ply(dir + "/a.ply", m.V, m.F);
  for (const char* name : {"a.OBJ", "a.Off", "a.ply"})
    EXPECT_EQ(read_mesh(dir + "/" + name).F, m.F) << name;
  expect_parse_error([&] { read_mesh(dir + "/a.stl"); }, {"a.stl", "unknown mesh format '.stl'"});
  EXPECT_THROW(write_mesh(dir + "/a.stl", m.V, m.F), InvalidArgument);
}

TEST(Io, WritersAreAtomicAndReportFailures) {
  const TriMesh m = awkward_mesh(10, 12);
  const std::string dir = temp_dir();
  const std::string path = write_file(dir + "/m.obj", "old content");
  write_obj(path, m.V, m.F);  // replaces the old file
  EXPECT_EQ(read_obj(path).F, m.F);
  EXPECT_FALSE(fs::exists(path + ".tmp"));
  EXPECT_THROW(write_obj(dir + "/no/such/folder/m.obj", m.V, m.F), IoError);
  EXPECT_THROW(write_ply(dir + "/no/such/folder/m.ply", m.V, m.F), IoError);
  // A folder in the way of the final name: the rename fails, the temporary file is removed.
  fs::create_directory(dir + "/taken.off");
  fs::create_directory(dir + "/taken.off/inside");
  EXPECT_THROW(write_off(dir + "/taken.off", m.V, m.F), IoError);
  EXPECT_FALSE(fs::exists(dir + "/taken.off.tmp"));
}

TEST(Io, ValidateMesh) {
  TriMesh m = awkward_mesh(10, 12);
  EXPECT_NO_THROW(validate_mesh(m.V, m.F, "ok"));
  m.F(5, 1) = 10;
  try {
    validate_mesh(m.V, m.F, "thing.obj");
    FAIL() << "no throw";
  } catch (const InvalidArgument& e) {
    EXPECT_STREQ(e.what(), "thing.obj: face 5 has vertex index 10 outside [0, 10)");
  }
  m.F(5, 1) = -1;
  EXPECT_THROW(validate_mesh(m.V, m.F, "x"), InvalidArgument);
  m.F(5, 1) = 0;
  m.V(3, 2) = std::nan("");
  try {
    validate_mesh(m.V, m.F, "pose 7");
    FAIL() << "no throw";
  } catch (const InvalidArgument& e) {
    EXPECT_NE(std::string(e.what()).find("pose 7: vertex 3 has a non-finite coordinate"),
              std::string::npos)
        << e.what();
  }
  // Writers refuse to produce a file their readers would reject.
  EXPECT_THROW(write_obj(temp_dir() + "/nan.obj", m.V, m.F), InvalidArgument);
}

}  // namespace
}  // namespace lcol::test
