// PLY reader (ASCII, binary little- and big-endian) and writer (ASCII, binary little-endian).
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdint>

#include "mesh/io.h"
#include "test_util.h"

namespace lcol::test {
namespace {

std::vector<std::array<unsigned char, 3>> colours(int n) {
  std::vector<std::array<unsigned char, 3>> c(static_cast<std::size_t>(n));
  for (int f = 0; f < n; ++f)
    c[std::size_t(f)] = {static_cast<unsigned char>(f), static_cast<unsigned char>(255 - f),
                         static_cast<unsigned char>(f * 7)};
  return c;
}

// Little-endian byte string of a value.
template <class T>
std::string le(T v) {
  std::string s(sizeof(T), '\0');
  std::memcpy(s.data(), &v, sizeof(T));  // the test machine is little-endian (x86-64)
  return s;
}

TEST(Ply, BinaryRoundTripIsBitwiseExact) {
  const TriMesh m = awkward_mesh();
  const std::string path = temp_dir() + "/m.ply";
  write_ply(path, m.V, m.F);
  const std::string bytes = read_file(path);
  EXPECT_NE(bytes.find("format binary_little_endian 1.0\n"), std::string::npos);
  const TriMesh r = read_ply(path);
  EXPECT_TRUE(bitwise_equal(r.V, m.V));
  EXPECT_EQ(r.F, m.F);
}

TEST(Ply, AsciiRoundTripIsBitwiseExact) {
  const TriMesh m = awkward_mesh(40, 60, 11);
  const std::string path = temp_dir() + "/m.ply";
  write_ply(path, m.V, m.F, {}, /*ascii=*/true);
  EXPECT_NE(read_file(path).find("format ascii 1.0\n"), std::string::npos);
  const TriMesh r = read_ply(path);
  EXPECT_TRUE(bitwise_equal(r.V, m.V));
  EXPECT_EQ(r.F, m.F);
}

TEST(Ply, BinaryWithColoursRoundTripsAndStoresColours) {
  const TriMesh m = awkward_mesh(30, 40, 3);
  const auto c = colours(40);
  const std::string path = temp_dir() + "/c.ply";
  write_ply(path, m.V, m.F, c);
  const TriMesh r = read_ply(path);
  EXPECT_TRUE(bitwise_equal(r.V, m.V));
  EXPECT_EQ(r.F, m.F);
  // The colours are the last three bytes of each 16-byte face record.
  const std::string bytes = read_file(path);
  const std::string header_end = "end_header\n";
  const std::size_t body = bytes.find(header_end) + header_end.size();
  EXPECT_NE(bytes.find("property uchar red\nproperty uchar green\nproperty uchar blue\n"),
            std::string::npos);
  ASSERT_EQ(bytes.size(), body + 30 * 24 + 40 * 16);
  for (int f = 0; f < 40; ++f)
    for (int k = 0; k < 3; ++k)
      EXPECT_EQ(static_cast<unsigned char>(
                    bytes[body + 30 * 24 + std::size_t(f) * 16 + 13 + std::size_t(k)]),
                c[std::size_t(f)][std::size_t(k)]);
}

TEST(Ply, AsciiWithColoursRoundTripsAndStoresColours) {
  const TriMesh m = awkward_mesh(30, 40, 5);
  const auto c = colours(40);
  const std::string path = temp_dir() + "/c.ply";
  write_ply(path, m.V, m.F, c, /*ascii=*/true);
  const TriMesh r = read_ply(path);
  EXPECT_TRUE(bitwise_equal(r.V, m.V));
  EXPECT_EQ(r.F, m.F);
  const std::string text = read_file(path);
  const std::string last_face = "3 " + std::to_string(m.F(39, 0)) + " " +
                                std::to_string(m.F(39, 1)) + " " + std::to_string(m.F(39, 2)) +
                                " 39 216 17\n";
  EXPECT_EQ(text.substr(text.size() - last_face.size()), last_face);
}

TEST(Ply, WrongNumberOfColoursIsInvalidArgument) {
  const TriMesh m = awkward_mesh(10, 5);
  EXPECT_THROW(write_ply(temp_dir() + "/c.ply", m.V, m.F, colours(4)), InvalidArgument);
}

TEST(Ply, AsciiSkipsOtherPropertiesAndElements) {
  const std::string path = write_file(temp_dir() + "/extra.ply",
                                      "ply\r\n"
                                      "format ascii 1.0\r\n"
                                      "comment made by hand\r\n"
                                      "obj_info nothing\r\n"
                                      "element material 1\r\n"
                                      "property list uchar float coefficients\r\n"
                                      "property int id\r\n"
                                      "element vertex 4\r\n"
                                      "property float nx\r\n"
                                      "property float32 x\r\n"
                                      "property double y\r\n"
                                      "property uchar red\r\n"
                                      "property int16 z\r\n"
                                      "element face 2\r\n"
                                      "property uchar flags\r\n"
                                      "property list int uint vertex_index\r\n"
                                      "property list uchar float texcoord\r\n"
                                      "element edge 1\r\n"
                                      "property int vertex1\r\n"
                                      "property int vertex2\r\n"
                                      "end_header\r\n"
                                      "3 0.5 0.25 0.125 7\r\n"
                                      "nan 0 0 255 0\r\n"  // NaN in a skipped property is fine
                                      "0 1 0 0 1\r\n"
                                      "0 1 1 0 -2\r\n"
                                      "0 0 1 0 3\r\n"
                                      "1 4 0 1 2 3 2 0.5 0.5\r\n"  // quad
                                      "0 3 3 2 1 0\r\n"
                                      "0 1\r\n");
  const TriMesh m = read_ply(path);
  Vertices V(4, 3);
  V << 0, 0, 0, 1, 0, 1, 1, 1, -2, 0, 1, 3;
  Faces F(3, 3);
  F << 0, 1, 2, 0, 2, 3, 3, 2, 1;
  EXPECT_EQ(m.V, V);
  EXPECT_EQ(m.F, F);
}

// Byte string of a value in either byte order.
template <class T>
std::string bytes(T v, bool big) {
  std::string s = le(v);
  if (big) std::reverse(s.begin(), s.end());
  return s;
}

TEST(Ply, BinaryAllScalarTypesAndSkippedListsInBothByteOrders) {
  // Face element first, vertex element later, an extra list element in between; x, y, z
  // stored as int8, uint16 and double; indices as uint16 with an int8 count. The same data
  // as binary_little_endian and as binary_big_endian reads to the same known values.
  for (const bool big : {false, true}) {
    SCOPED_TRACE(big ? "big-endian" : "little-endian");
    const auto b = [big](auto v) { return bytes(v, big); };
    std::string header =
        std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") + " 1.0\n" +
        "element face 1\nproperty list char ushort vertex_indices\nproperty list uint8 int32 junk\n"
        "element extra 2\nproperty list ushort double values\nproperty short s\n"
        "element vertex 3\nproperty int8 x\nproperty uint16 y\nproperty double z\n"
        "property uint w\nproperty float32 f\n"
        "end_header\n";
    std::string body;
    body += b(std::int8_t(3)) + b(std::uint16_t(2)) + b(std::uint16_t(0)) + b(std::uint16_t(1));
    body += b(std::uint8_t(2)) + b(std::int32_t(-1)) + b(std::int32_t(-2));
    body += b(std::uint16_t(1)) + b(9.5) + b(std::int16_t(-3));
    body += b(std::uint16_t(0)) + b(std::int16_t(4));
    const double z[3] = {0.1, -0.2, 1e-310};
    for (int i = 0; i < 3; ++i)
      body += b(std::int8_t(-i)) + b(std::uint16_t(60000 + i)) + b(z[i]) + b(std::uint32_t(7)) + b(0.5f);
    const std::string path = write_file(temp_dir() + "/types.ply", header + body);
    const TriMesh m = read_ply(path);
    ASSERT_EQ(m.V.rows(), 3);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(m.V(i, 0), -i);
      EXPECT_EQ(m.V(i, 1), 60000 + i);
      EXPECT_EQ(m.V(i, 2), z[i]);
    }
    ASSERT_EQ(m.F.rows(), 1);
    EXPECT_EQ(m.F.row(0), Eigen::RowVector3i(2, 0, 1));
  }
}

TEST(Ply, BigEndianFloatMeshEqualsItsLittleEndianTwin) {
  // A mesh written little-endian by write_ply, its body byte-swapped value by value into a
  // binary_big_endian file: read_ply gives the same vertices and faces, bit for bit.
  const TriMesh m = awkward_mesh();
  std::string header = "ply\nformat binary_big_endian 1.0\nelement vertex " + std::to_string(m.V.rows()) +
                       "\nproperty double x\nproperty double y\nproperty double z\nelement face " +
                       std::to_string(m.F.rows()) + "\nproperty list uchar uint vertex_indices\nend_header\n";
  std::string body;
  for (int i = 0; i < m.V.rows(); ++i)
    for (int k = 0; k < 3; ++k) body += bytes(m.V(i, k), true);
  for (int f = 0; f < m.F.rows(); ++f) {
    body += bytes(std::uint8_t(3), true);
    for (int k = 0; k < 3; ++k) body += bytes(std::uint32_t(m.F(f, k)), true);
  }
  const TriMesh r = read_ply(write_file(temp_dir() + "/be.ply", header + body));
  EXPECT_TRUE(r.V.cwiseEqual(m.V).all());
  EXPECT_EQ(r.F, m.F);
  // A newline after the data is accepted; other trailing bytes (here a face more than the
  // header counts, which would be left out silently) are refused.
  const TriMesh nl = read_ply(write_file(temp_dir() + "/be_nl.ply", header + body + "\n"));
  EXPECT_EQ(nl.F, m.F);
  std::string face = bytes(std::uint8_t(3), true);
  for (int k = 0; k < 3; ++k) face += bytes(std::uint32_t(k), true);
  const std::string more = write_file(temp_dir() + "/be_more.ply", header + body + face);
  expect_parse_error([&] { read_ply(more); },
                     {"be_more.ply: ", "unexpected 13 bytes after the last element"}, 0);
}

TEST(Ply, BinaryFloatCoordinatesAndPolygons) {
  std::string header =
      "ply\nformat binary_little_endian 1.0\nelement nothing 0\nelement vertex 5\n"
      "property float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  std::string body;
  for (int i = 0; i < 5; ++i)
    body += le<float>(float(i) * 0.1f) + le<float>(1.0f) + le<float>(-2.0f);
  body += le<std::uint8_t>(5);
  for (int i = 0; i < 5; ++i) body += le<std::int32_t>(4 - i);
  const std::string path = write_file(temp_dir() + "/f.ply", header + body);
  const TriMesh m = read_ply(path);
  EXPECT_EQ(m.V(3, 0), double(0.3f));
  Faces F(3, 3);
  F << 4, 3, 2, 4, 2, 1, 4, 1, 0;
  EXPECT_EQ(m.F, F);
}

TEST(Ply, BinaryIndexOutOfRangeAndBadCounts) {
  const std::string dir = temp_dir();
  std::string header =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\n"
      "property float x\nproperty float y\nproperty float z\n"
      "element face 1\nproperty list uchar uint vertex_indices\nend_header\n";
  std::string verts;
  for (int i = 0; i < 9; ++i) verts += le<float>(float(i));
  const std::string oor =
      write_file(dir + "/oor.ply", header + verts + le<std::uint8_t>(3) + le<std::uint32_t>(0) +
                                       le<std::uint32_t>(1) + le<std::uint32_t>(3000000000u));
  expect_parse_error([&] { read_ply(oor); },
                     {"oor.ply: ", "face 0", "vertex index 3000000000 out of range [0, 3)"}, 0);
  const std::string two =
      write_file(dir + "/two.ply", header + verts + le<std::uint8_t>(2) + le<std::uint32_t>(0) +
                                       le<std::uint32_t>(1));
  expect_parse_error([&] { read_ply(two); },
                     {"two.ply: ", "face has 2 corners, expected at least 3"}, 0);
  const std::string big =
      write_file(dir + "/big.ply", header + verts + le<std::uint8_t>(200) + le<std::uint32_t>(0));
  expect_parse_error([&] { read_ply(big); }, {"big.ply: ", "truncated", "list of 200 items"}, 0);
}

// A table of malformed files: each text (after `prefix`) written to DIR/NAME and read, the
// ParseError naming NAME:LINE and containing `part`.
struct PlyErrorCase {
  std::string text, part;
  int line;
};
void expect_ply_errors(const std::string& dir, const std::string& name, const std::string& prefix,
                       const std::vector<PlyErrorCase>& cases) {
  for (const auto& c : cases) {
    const std::string path = write_file(dir + "/" + name, prefix + c.text);
    expect_parse_error([&] { read_ply(path); }, {name + ":" + std::to_string(c.line) + ": ", c.part},
                       c.line);
  }
}

TEST(Ply, HeaderErrors) {
  const std::string dir = temp_dir();
  const std::string good_tail =
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::vector<PlyErrorCase> cases = {
      {"plyx\n", "not a PLY file", 1},
      {"ply\nformat ascii 2.0\n", "unsupported PLY version '2.0'", 2},
      {"ply\nformat ascii 1.0\nelement vertex -3\n", "negative element count -3", 3},
      {"ply\nformat ascii 1.0\nproperty float x\n", "'property' before any 'element'", 3},
      {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n" + good_tail,
       "element vertex has no scalar property 'z'", 8},
      {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty "
       "float z\n",
       "header ends without 'end_header'", 6},
      {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty "
       "float z\n"
       "element face 1\nproperty int vertex_indices\n",
       "must be a list", 8},
      {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty "
       "float z\n"
       "end_header\n",
       "no 'element face'", 7},
      {"ply\nformat ascii 1.0\nbogus line\n", "unknown header keyword 'bogus'", 3},
      {"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float x\n",
       "duplicate property 'x'", 5},
      {"ply\nformat ascii 1.0\nelement nothing 2\n" + good_tail,
       "element 'nothing' has no properties", 6},
  };
  expect_ply_errors(dir, "h.ply", "", cases);
}

TEST(Ply, AsciiDataErrors) {
  const std::string dir = temp_dir();
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float "
      "z\n"
      "element face 1\nproperty list uchar int vertex_indices\nend_header\n";
  const std::vector<PlyErrorCase> cases = {
      {"0 0 0\n1 0\n", "expected a value for property 'z' of vertex", 11},
      {"0 0 0\n1 0 0 5\n", "unexpected value '5'", 11},
      {"0 0 0\n1 0 0\n0 1 0\n-1 0 1 2\n", "negative list count -1", 13},
      {"0 0 0\n1 0 0\n0 1 0\n3 0 1 -2\n", "vertex index -2 out of range [0, 3)", 13},
      {"0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n3 0 1 2\n", "unexpected content after the last element", 14},
      {"0 0 0\n1 0 NaN\n", "coordinate is not finite (NaN)", 11},
  };
  expect_ply_errors(dir, "d.ply", header, cases);
}

// ASCII values are checked against their declared type, as binary values are by theirs.
TEST(Ply, AsciiIntegerPropertiesRespectTheirType) {
  const std::string dir = temp_dir();
  // Vertex x: char, y: uchar, z: int, flag: ushort (skipped); face: a uchar-counted list of
  // int indices and a char-counted list of short values (skipped).
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty char x\nproperty uchar y\n"
      "property int z\nproperty ushort flag\nelement face 1\n"
      "property list uchar int vertex_indices\nproperty list char short extra\nend_header\n";
  const std::string v12 = "1 0 0 0\n0 1 0 0\n";  // vertices 1 and 2 (lines 13, 14)
  // In range: read as the integers they are (negative char, the uchar maximum, a '+' sign).
  {
    const std::string path =
        write_file(dir + "/ok.ply", header + "-128 255 +7 65535\n" + v12 + "3 0 1 2 2 -32768 7\n");
    const TriMesh m = read_ply(path);
    ASSERT_EQ(m.V.rows(), 3);
    EXPECT_EQ(m.V.row(0), Eigen::RowVector3d(-128, 255, 7));
    EXPECT_EQ(m.F.row(0), Eigen::RowVector3i(0, 1, 2));
  }
  const std::vector<PlyErrorCase> cases = {
      {"1.5 0 0 0\n" + v12 + "3 0 1 2 0\n",
       "property 'x' of vertex has type char: expected an integer in [-128, 127], found '1.5'", 12},
      {"0 300 0 0\n" + v12 + "3 0 1 2 0\n",
       "property 'y' of vertex has type uchar: expected an integer in [0, 255], found '300'", 12},
      {"0 -1 0 0\n" + v12 + "3 0 1 2 0\n", "property 'y' of vertex has type uchar", 12},
      {"128 0 0 0\n" + v12 + "3 0 1 2 0\n", "property 'x' of vertex has type char", 12},
      {"0 0 1e3 0\n" + v12 + "3 0 1 2 0\n",
       "property 'z' of vertex has type int: expected an integer in [-2147483648, 2147483647], "
       "found '1e3'",
       12},
      // A skipped property is typed too.
      {"0 0 0 nan\n" + v12 + "3 0 1 2 0\n", "property 'flag' of vertex has type ushort", 12},
      {"0 0 0 65536\n" + v12 + "3 0 1 2 0\n", "property 'flag' of vertex has type ushort", 12},
      {"0 0 0 0\n" + v12 + "3 0 1 2 1 40000\n",
       "property 'extra' (list item) of face has type short: expected an integer in [-32768, "
       "32767], found '40000'",
       15},
      {"0 0 0 0\n" + v12 + "3 0 1 2 1 0.5\n", "property 'extra' (list item) of face has type short",
       15},
      {"0 0 0 0\n" + v12 + "3 0 1 2 200 1\n",
       "property 'extra' (list count) of face has type char: expected an integer in [-128, 127], "
       "found '200'",
       15},
  };
  expect_ply_errors(dir, "t.ply", header, cases);
  // The face index list's own count type bounds the corners: 300 does not fit a uchar.
  std::string many = "ply\nformat ascii 1.0\nelement vertex 300\nproperty float x\n"
                     "property float y\nproperty float z\nelement face 1\n"
                     "property list uchar int vertex_indices\nend_header\n";
  for (int i = 0; i < 300; ++i) many += std::to_string(i) + " " + std::to_string(i % 7) + " 0\n";
  many += "300";
  for (int i = 0; i < 300; ++i) many += " " + std::to_string(i);
  const std::string path = write_file(dir + "/many.ply", many + "\n");
  expect_parse_error([&] { read_ply(path); },
                     {"many.ply:310: ", "property 'vertex_indices' (list count) of face has type "
                                        "uchar: expected an integer in [0, 255], found '300'"},
                     310);
}

}  // namespace
}  // namespace lcol::test
