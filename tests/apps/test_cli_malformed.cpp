// Every command that reads meshes, fed malformed files: `check` (a file, --json, a folder),
// `acap roundtrip --family` and `train-embedding --family` (the learning executable). Each
// must give exactly one line on stderr, a non-zero exit that is not a crash, within a time
// limit and a memory bound (tests/common/cli.h, expect_bounded_one_line_error). The files
// are written at test time into a temp folder (the multi-megabyte ones are not committed).
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "../common/cli.h"
#include "../common/temp_dir.h"

namespace fs = std::filesystem;
using lcol::test::BoundedResult;
using lcol::test::expect_bounded_one_line_error;
using lcol::test::fresh_temp_dir;
using lcol::test::run_cli_bounded;

namespace {

// Wall-time limit per command, and peak memory. Sanitizer builds run slower and hold
// shadow memory and a quarantine, so they get more of both.
#if defined(__SANITIZE_ADDRESS__)
constexpr double kTimeout = 120;
constexpr long kGeometryMb = 1024, kLearnMb = 2048;
#else
constexpr double kTimeout = 30;
constexpr long kGeometryMb = 64, kLearnMb = 512;
#endif

void write(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), std::streamsize(bytes.size()));
}

std::string le32(std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); }
std::string f32(float v) { return std::string(reinterpret_cast<const char*>(&v), 4); }

std::string ply_header(const std::string& format, const std::string& nv, const std::string& nf) {
  return "ply\nformat " + format + " 1.0\nelement vertex " + nv +
         "\nproperty float x\nproperty float y\nproperty float z\nelement face " + nf +
         "\nproperty list uchar int vertex_indices\nend_header\n";
}

const std::string kTriObj = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";

// name -> content of every malformed single file.
std::vector<std::pair<std::string, std::string>> malformed_files() {
  std::vector<std::pair<std::string, std::string>> f;
  // Empty.
  f.emplace_back("empty.obj", "");
  f.emplace_back("empty.ply", "");
  f.emplace_back("empty.off", "");
  f.emplace_back("blank_lines.obj", "\n\n  \n\r\n");
  // Binary garbage (fixed seed), also behind a valid-looking start.
  std::mt19937 rng(12345);
  std::string garbage(64 * 1024, '\0');
  for (char& c : garbage) c = char(rng());
  f.emplace_back("garbage.obj", garbage);
  f.emplace_back("garbage.ply", garbage);
  f.emplace_back("garbage.off", garbage);
  f.emplace_back("garbage_after_header.ply", ply_header("binary_little_endian", "3", "1") + garbage);
  f.emplace_back("garbage_after_header.off", "OFF\n3 1 0\n" + garbage);
  // Zero, out-of-range and negative indices.
  f.emplace_back("zero_index.obj", kTriObj + "f 0 1 2\n");
  f.emplace_back("out_of_range.obj", kTriObj + "f 1 2 4\n");
  f.emplace_back("relative_out_of_range.obj", kTriObj + "f -1 -2 -4\n");
  f.emplace_back("huge_index.obj", kTriObj + "f 1 2 99999999999999999999\n");
  f.emplace_back("out_of_range.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  f.emplace_back("negative_index.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n");
  f.emplace_back("out_of_range_ascii.ply",
                 ply_header("ascii", "3", "1") + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  f.emplace_back("out_of_range_binary.ply",
                 ply_header("binary_little_endian", "3", "1") + std::string(36, '\0') + "\x03" +
                     le32(0) + le32(1) + le32(0xffffffffu));
  f.emplace_back("repeated_index.obj", kTriObj + "f 1 2 2\n");
  // NaN and infinite coordinates.
  f.emplace_back("nan.obj", "v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n");
  f.emplace_back("inf.obj", "v 0 0 0\nv 1 0 -inf\nv 0 1 0\nf 1 2 3\n");
  f.emplace_back("overflow.obj", "v 0 0 0\nv 1e999 0 0\nv 0 1 0\nf 1 2 3\n");
  f.emplace_back("nan.off", "OFF\n3 1 0\n0 0 0\n1 NaN 0\n0 1 0\n3 0 1 2\n");
  f.emplace_back("nan_ascii.ply", ply_header("ascii", "3", "1") + "0 0 0\n1 nan 0\n0 1 0\n3 0 1 2\n");
  f.emplace_back("nan_binary.ply", ply_header("binary_little_endian", "3", "1") + f32(0) + f32(0) +
                                       f32(0) + f32(1) + f32(std::nanf("")) + f32(0) + f32(0) +
                                       f32(1) + f32(0) + "\x03" + le32(0) + le32(1) + le32(2));
  // Truncated PLY, ASCII and binary (in the vertices, in the faces, mid-value).
  const std::string ascii_body = "0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 1 2\n3 0 1 3\n";
  const std::string ascii = ply_header("ascii", "4", "2") + ascii_body;
  f.emplace_back("truncated_vertices_ascii.ply", ascii.substr(0, ascii.find("0 1 0\n")));
  f.emplace_back("truncated_faces_ascii.ply", ascii.substr(0, ascii.rfind("3 0 1 3")));
  f.emplace_back("truncated_in_header.ply", ascii.substr(0, ascii.find("end_header") + 3));
  std::string binary = ply_header("binary_little_endian", "4", "2");
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 1.f}) binary += f32(v);
  binary += "\x03" + le32(0) + le32(1) + le32(2) + "\x03" + le32(0) + le32(1) + le32(3);
  const std::size_t body = binary.size() - 48 - 26;
  f.emplace_back("truncated_vertices_binary.ply", binary.substr(0, body + 30));
  f.emplace_back("truncated_faces_binary.ply", binary.substr(0, binary.size() - 3));
  f.emplace_back("truncated_list_binary.ply", binary.substr(0, binary.size() - 13));
  // Absurd header counts (the file cannot hold them: rejected before allocating).
  f.emplace_back("absurd_vertices_binary.ply",
                 ply_header("binary_little_endian", "4000000000", "1") + binary.substr(body));
  f.emplace_back("absurd_faces_binary.ply",
                 ply_header("binary_little_endian", "4", "4000000000") + binary.substr(body));
  f.emplace_back("absurd_vertices_ascii.ply", ply_header("ascii", "4000000000", "1") + ascii_body);
  f.emplace_back("absurd_faces_ascii.ply", ply_header("ascii", "4", "4000000000") + ascii_body);
  f.emplace_back("count_overflows_int64.ply",
                 ply_header("ascii", "99999999999999999999999", "1") + ascii_body);
  f.emplace_back("absurd_list_binary.ply",
                 ply_header("binary_little_endian", "3", "1") + std::string(36, '\0') + "\xff" +
                     le32(0) + le32(1) + le32(2));
  f.emplace_back("absurd_counts.off", "OFF\n4000000000 4000000000 0\n0 0 0\n1 0 0\n0 1 0\n");
  f.emplace_back("absurd_corners.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n4000000000 0 1 2\n");
  f.emplace_back("negative_count.ply", ply_header("ascii", "-3", "1") + ascii_body);
  // Not this format at all / unsupported variants.
  f.emplace_back("big_endian.ply", "ply\nformat binary_big_endian 1.0\nelement vertex 1\n"
                                   "property float x\nend_header\n");
  f.emplace_back("obj_named.ply", kTriObj + "f 1 2 3\n");
  f.emplace_back("no_faces.obj", kTriObj);
  return f;
}

// Meshes that every reader accepts but whose geometry or topology is degenerate. A command
// may succeed or refuse them, but with one line, never a crash or a hang.
std::vector<std::pair<std::string, std::string>> degenerate_meshes() {
  return {
      {"single_triangle.obj", kTriObj + "f 1 2 3\n"},
      {"coincident_vertices.obj", "v 0 0 0\nv 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\nf 1 3 4\n"},
      {"collinear.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 2 3 4\n"},
      {"unused_vertex.obj", kTriObj + "v 5 5 5\nf 1 2 3\n"},
      {"duplicate_faces.obj", kTriObj + "f 1 2 3\nf 1 2 3\nf 3 2 1\n"},
      {"non_manifold_edge.obj",
       "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n"},
      {"huge_coordinates.obj",
       "v 1e308 1e308 1e308\nv -1e308 1e308 0\nv 0 -1e308 1e308\nv 1e-320 0 0\nf 1 2 3\nf 1 2 4\n"},
  };
}

class CliMalformed : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(fresh_temp_dir("cli_malformed"));
    for (const auto& [name, bytes] : malformed_files()) write(*dir_ + "/" + name, bytes);
    // A multi-megabyte single line in every format (5 MiB, no newline before the end).
    const std::string line(5 << 20, '1');
    write(*dir_ + "/long_line.obj", "v 0 0 0\nv " + line + " 0 0\n");
    write(*dir_ + "/long_line.off", "OFF\n3 1 0\n0 0 " + line + "\n");
    write(*dir_ + "/long_line.ply", "ply\ncomment " + line + "\n");
    write(*dir_ + "/long_line_no_newline.obj", std::string(6 << 20, 'v'));
    // Families: same vertex count, different faces; different vertex counts; one bad file.
    const std::string quad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";
    fs::create_directories(*dir_ + "/family_faces");
    write(*dir_ + "/family_faces/1.obj", quad + "f 1 2 3\nf 1 3 4\n");
    write(*dir_ + "/family_faces/2.obj", quad + "f 1 2 4\nf 2 3 4\n");
    fs::create_directories(*dir_ + "/family_sizes");
    write(*dir_ + "/family_sizes/1.obj", quad + "f 1 2 3\nf 1 3 4\n");
    write(*dir_ + "/family_sizes/2.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
    fs::create_directories(*dir_ + "/family_one_bad");
    write(*dir_ + "/family_one_bad/1.obj", quad + "f 1 2 3\nf 1 3 4\n");
    write(*dir_ + "/family_one_bad/2.obj", quad + "f 1 2 3\nf 1 3 4\n");
    write(*dir_ + "/family_one_bad/3.ply", ply_header("ascii", "4000000000", "1"));
    fs::create_directories(*dir_ + "/family_empty");
    write(*dir_ + "/family_empty/notes.txt", "no meshes here\n");
    fs::create_directories(*dir_ + "/dir_named.obj");
    fs::create_directories(*dir_ + "/degenerate");
    for (const auto& [name, bytes] : degenerate_meshes()) write(*dir_ + "/degenerate/" + name, bytes);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }

  static std::vector<std::string> files() {
    std::vector<std::string> out;
    for (const auto& e : fs::directory_iterator(*dir_))
      if (e.is_regular_file()) out.push_back(e.path().string());
    std::sort(out.begin(), out.end());
    return out;
  }
  static std::vector<std::string> families() {
    return {*dir_ + "/family_faces", *dir_ + "/family_sizes", *dir_ + "/family_one_bad",
            *dir_ + "/family_empty", *dir_ + "/dir_named.obj"};
  }
  static std::string* dir_;
};
std::string* CliMalformed::dir_ = nullptr;

TEST_F(CliMalformed, CheckGivesOneLineOnEveryFile) {
  const auto all = files();
  ASSERT_GE(all.size(), 45u);
  for (const std::string& f : all) {
    const BoundedResult r =
        expect_bounded_one_line_error("check " + f, fs::path(f).filename().string(), kTimeout,
                                      kGeometryMb);
    // The message names the file.
    EXPECT_NE(r.err.find(fs::path(f).filename().string()), std::string::npos) << r.err;
  }
}

// A file name with a newline or a tab in it: the one-line message names it completely, with
// the control characters escaped (it was cut at the newline, so it named no file).
TEST_F(CliMalformed, ControlCharactersInAFileNameAreEscapedInTheOneLine) {
  const std::string d = fresh_temp_dir("control_names");
  write(d + "/bad\nname.obj", "v 0 0 0\nf 1 2 3\n");
  for (const auto& [name, shown] : std::vector<std::pair<std::string, std::string>>{
           {"bad\nname.obj", "bad\\nname.obj:"}, {"no\tsuch\x01.obj", "no\\tsuch\\x01.obj: no such file"}}) {
    const BoundedResult r =
        expect_bounded_one_line_error("check '" + d + "/" + name + "'", shown, kTimeout, kGeometryMb);
    EXPECT_NE(r.err.find(d + "/" + shown), std::string::npos) << r.err;
  }
}

TEST_F(CliMalformed, CheckJsonAndSeveralInputsGiveOneLine) {
  const std::string d = *dir_;
  expect_bounded_one_line_error("check --json " + d + "/absurd_vertices_binary.ply", "json",
                                kTimeout, kGeometryMb);
  // A good mesh first, then a bad one: nothing is printed before the error.
  expect_bounded_one_line_error(
      "check " + d + "/degenerate/single_triangle.obj " + d + "/truncated_faces_binary.ply",
      "good then bad", kTimeout, kGeometryMb);
  expect_bounded_one_line_error("check --threads 1 " + d + "/long_line.obj", "one thread", kTimeout,
                                kGeometryMb);
}

TEST_F(CliMalformed, CheckGivesOneLineOnEveryBadFamily) {
  for (const std::string& fam : families())
    expect_bounded_one_line_error("check " + fam, fs::path(fam).filename().string(), kTimeout,
                                  kGeometryMb);
  const BoundedResult r = run_cli_bounded("check " + *dir_ + "/family_faces", kTimeout);
  EXPECT_NE(r.err.find("face 0 is (0, 1, 3), expected (0, 1, 2)"), std::string::npos) << r.err;
}

TEST_F(CliMalformed, AcapRoundtripGivesOneLineOnEveryFileAndFamily) {
  for (const std::string& f : files())
    expect_bounded_one_line_error("acap roundtrip --json --family " + f,
                                  "acap " + fs::path(f).filename().string(), kTimeout, kGeometryMb);
  for (const std::string& fam : families())
    expect_bounded_one_line_error("acap roundtrip --json --family " + fam,
                                  "acap " + fs::path(fam).filename().string(), kTimeout,
                                  kGeometryMb);
}

// The learning executable (libtorch) reads the family before anything else: a subset of the
// cases (each start loads libtorch, about a second).
TEST_F(CliMalformed, TrainEmbeddingGivesOneLineOnBadFamilies) {
  const std::string d = *dir_;
  const std::string out = fresh_temp_dir("cli_malformed_model");
  for (const std::string& in :
       {d + "/empty.obj", d + "/garbage.ply", d + "/nan_binary.ply", d + "/truncated_faces_ascii.ply",
        d + "/absurd_vertices_binary.ply", d + "/long_line.off", d + "/zero_index.obj",
        d + "/family_faces", d + "/family_one_bad"})
    expect_bounded_one_line_error("train-embedding --family " + in + " --out " + out,
                                  "train-embedding " + fs::path(in).filename().string(), kTimeout,
                                  kLearnMb);
  EXPECT_FALSE(fs::exists(out + "/checkpoint.pt"));
}

// A reference pose with a zero-area triangle (a scan's collapsed triangle) is a valid
// reference; one the ACAP model cannot use (a vertex on top of its whole 1-ring) is named
// with the remedy, and choosing another pose as --reference works.
TEST_F(CliMalformed, AcapReferenceWithACollapsedRingNamesTheFile) {
  const std::string dir = fresh_temp_dir("cli_malformed_reference");
  // An octahedron; in p0 vertex 0 sits on the segment between vertices 2 and 4, so face 0
  // (0 2 4 in OBJ's 1-based indices 1 3 5) has zero area.
  const std::string faces = "f 1 3 5\nf 3 2 5\nf 2 4 5\nf 4 1 5\nf 3 1 6\nf 2 3 6\nf 4 2 6\nf 1 4 6\n";
  write(dir + "/p0.obj", "v 0 0.5 0.5\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n" + faces);
  write(dir + "/p1.obj", "v 1 0 0\nv -1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nv 0 0 -1\n" + faces);
  const BoundedResult flat = run_cli_bounded("acap roundtrip --json --family " + dir, kTimeout);
  EXPECT_EQ(flat.status, 0) << flat.err;
  EXPECT_NE(flat.out.find("\"reference\":\"" + dir + "/p0.obj\""), std::string::npos) << flat.out;
  // A closed tube of 4 rings of 6 with two cap centres (vertices 24, 25); in p2 vertex 7
  // (ring 1) and its six neighbours sit at one point, while the far end keeps its area.
  // p2 < p3 in name order, so p2 is the default reference.
  std::string tube_faces;
  auto face = [&](int a, int b, int c) {
    tube_faces += "f " + std::to_string(a + 1) + " " + std::to_string(b + 1) + " " + std::to_string(c + 1) + "\n";
  };
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 6; ++k) {
      const int a0 = 6 * r + k, a1 = 6 * r + (k + 1) % 6;
      face(a0, a1, a1 + 6);
      face(a0, a1 + 6, a0 + 6);
    }
  for (int k = 0; k < 6; ++k) face(24, (k + 1) % 6, k), face(25, 18 + k, 18 + (k + 1) % 6);
  std::set<int> ring = {7};
  for (int r = 0; r < 3; ++r)  // the neighbours of 7 from the face list above
    for (int k = 0; k < 6; ++k) {
      const int a0 = 6 * r + k, a1 = 6 * r + (k + 1) % 6;
      for (const std::array<int, 3> t : {std::array<int, 3>{a0, a1, a1 + 6}, std::array<int, 3>{a0, a1 + 6, a0 + 6}})
        if (t[0] == 7 || t[1] == 7 || t[2] == 7) ring.insert(t.begin(), t.end());
    }
  auto tube_pose = [&](bool collapse) {
    std::string v;
    for (int i = 0; i < 26; ++i) {
      double x = i < 24 ? std::cos(M_PI / 3 * (i % 6)) : 0, y = i < 24 ? std::sin(M_PI / 3 * (i % 6)) : 0;
      double z = i < 24 ? i / 6 : (i == 24 ? -0.5 : 3.5);
      if (collapse && ring.count(i)) x = std::cos(M_PI / 3), y = std::sin(M_PI / 3), z = 1;
      v += "v " + std::to_string(x) + " " + std::to_string(y) + " " + std::to_string(z) + "\n";
    }
    return v + tube_faces;
  };
  ASSERT_EQ(ring.size(), 7u);
  const std::string bad_dir = fresh_temp_dir("cli_malformed_reference_ring");
  write(bad_dir + "/p2.obj", tube_pose(true));
  write(bad_dir + "/p3.obj", tube_pose(false));
  const BoundedResult r = expect_bounded_one_line_error("acap roundtrip --family " + bad_dir,
                                                        "coincides with every vertex", kTimeout, kGeometryMb);
  EXPECT_NE(r.err.find("p2.obj: DeformationModel reference: vertex 7 (from 0) coincides with every vertex of "
                       "its 1-ring (choose another pose with --reference"),
            std::string::npos)
      << r.err;
  const BoundedResult ok = run_cli_bounded("acap roundtrip --json --family " + bad_dir + " --reference p3.obj", kTimeout);
  EXPECT_EQ(ok.status, 0) << ok.err;
  EXPECT_NE(ok.out.find("\"meshes\":2"), std::string::npos) << ok.out;
  expect_bounded_one_line_error("acap roundtrip --family " + dir + " --reference p7.obj",
                                "not a file of the family", kTimeout, kGeometryMb);
}

// Readable but degenerate meshes: success or one line, never a crash, a hang or a flood.
TEST_F(CliMalformed, DegenerateMeshesNeverCrash) {
  for (const auto& [name, bytes] : degenerate_meshes()) {
    const std::string f = *dir_ + "/degenerate/" + name;
    for (const std::string& cmd : {"check --adjacent " + f, "acap roundtrip --json --family " + f}) {
      SCOPED_TRACE(cmd);
      const BoundedResult r = run_cli_bounded(cmd, kTimeout);
      EXPECT_FALSE(r.timed_out);
      EXPECT_LT(r.status, 128) << "crashed (signal " << r.status - 128 << "): " << r.err;
      if (r.status != 0) {
        EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
        EXPECT_EQ(r.err.rfind("lcollision: error: ", 0), 0u) << r.err;
      }
      EXPECT_LE(r.max_rss_mb, kGeometryMb);
    }
  }
}

}  // namespace
