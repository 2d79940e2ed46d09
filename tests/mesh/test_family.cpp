// Mesh families: natural ordering, loading, topology checks.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include "mesh/family.h"
#include "mesh/io.h"
#include "test_util.h"

namespace lcol::test {
namespace {

std::vector<std::string> names_of(const std::vector<std::string>& files) {
  std::vector<std::string> out;
  for (const auto& f : files) out.push_back(fs::path(f).filename().string());
  return out;
}

std::string error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(nothing thrown)";
}

TEST(Family, ListsMeshFilesInNaturalOrder) {
  const std::string dir = temp_dir();
  for (const char* n : {"10.obj", "2.obj", "1.obj", "mesh_0010.ply", "mesh_0002.ply", "mesh_2.ply",
                        "b.OFF", "a1b10.obj", "a1b9.obj", "notes.txt", "obj"})
    write_file(dir + "/" + n, "");
  fs::create_directory(dir + "/folder.obj");  // not a file
  const std::vector<std::string> expected = {"1.obj",         "2.obj",      "10.obj",
                                             "a1b9.obj",      "a1b10.obj",  "b.OFF",
                                             "mesh_0002.ply", "mesh_2.ply", "mesh_0010.ply"};
  const auto files = list_mesh_files(dir);
  EXPECT_EQ(names_of(files), expected);
  EXPECT_EQ(fs::path(files[0]).parent_path(), fs::path(dir));
}

TEST(Family, ListingErrors) {
  const std::string dir = temp_dir();
  EXPECT_THROW(list_mesh_files(dir + "/missing"), IoError);
  write_file(dir + "/readme.txt", "");
  try {
    list_mesh_files(dir);
    FAIL() << "no throw";
  } catch (const IoError&) {
    FAIL() << "an empty folder is not an I/O error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no mesh file"), std::string::npos) << e.what();
  }
  EXPECT_THROW(load_family(dir + "/missing.obj"), IoError);
  // An entry named as a mesh that is no file of the family is named, not silently skipped
  // (a folder is skipped: ListsMeshFilesInNaturalOrder).
  const std::string odd = dir + "/odd";
  fs::create_directories(odd);
  write_file(odd + "/1.obj", "");
  fs::create_symlink(odd + "/gone.obj", odd + "/2.obj");  // dangling
  EXPECT_NE(error_of([&] { list_mesh_files(odd); }).find("2.obj: cannot open"), std::string::npos)
      << error_of([&] { list_mesh_files(odd); });
  fs::remove(odd + "/2.obj");
  ASSERT_EQ(::mkfifo((odd + "/3.obj").c_str(), 0600), 0);
  EXPECT_NE(error_of([&] { load_family(odd); }).find("3.obj: not a regular file, not a mesh file"), std::string::npos)
      << error_of([&] { load_family(odd); });
}

// family_files_hash: FNV-1a 64 over each file's name, 0 byte, size (uint64, little-endian
// here) and bytes; the known value computed independently (Python) for one small file.
TEST(Family, FilesHashMarksNamesSizesAndBytesNotTheFolder) {
  const std::string a = temp_dir(), b = temp_dir();
  write_file(a + "/a.obj", "v 0 0 0\n");
  EXPECT_EQ(family_files_hash({a + "/a.obj"}), "9a1f6f0f4b98df0b");
  EXPECT_EQ(family_files_hash({}), "14650fb0739d0383");  // the offset basis: nothing hashed
  write_file(a + "/b.obj", "v 1 0 0\n");
  const std::string both = family_files_hash({a + "/a.obj", a + "/b.obj"});
  // Another folder with the same files: the same mark.
  write_file(b + "/a.obj", "v 0 0 0\n");
  write_file(b + "/b.obj", "v 1 0 0\n");
  EXPECT_EQ(family_files_hash({b + "/a.obj", b + "/b.obj"}), both);
  EXPECT_NE(family_files_hash({b + "/b.obj", b + "/a.obj"}), both);  // the order
  write_file(b + "/b.obj", "v 2 0 0\n");                              // one byte
  EXPECT_NE(family_files_hash({b + "/a.obj", b + "/b.obj"}), both);
  write_file(b + "/b.obj", "v 1 0 0\n");
  EXPECT_EQ(family_files_hash({b + "/a.obj", b + "/b.obj"}), both);
  fs::rename(b + "/b.obj", b + "/c.obj");                              // a name
  EXPECT_NE(family_files_hash({b + "/a.obj", b + "/c.obj"}), both);
  // Moving bytes between files changes it (the names and sizes delimit them).
  write_file(b + "/a.obj", "v 0 0 0\nv");
  write_file(b + "/b.obj", " 1 0 0\n");
  EXPECT_NE(family_files_hash({b + "/a.obj", b + "/b.obj"}), both);
  EXPECT_THROW(family_files_hash({b + "/missing.obj"}), IoError);
}

TEST(Family, LoadsFirstFiveScapePoses) {
  LCOL_REQUIRE_SCAPE();
  auto files = list_mesh_files(kScape);
  ASSERT_GE(files.size(), 5u);
  EXPECT_EQ(names_of(files).front(), "1.obj");
  EXPECT_EQ(names_of(files)[9], "10.obj");
  files.resize(5);
  const MeshFamily fam = load_family(files);
  ASSERT_EQ(fam.poses.size(), 5u);
  EXPECT_EQ(fam.files, files);
  EXPECT_EQ(fam.num_vertices(), 2161);
  EXPECT_EQ(fam.F.rows(), 4318);
  for (std::size_t i = 0; i < 5; ++i) {
    const TriMesh m = read_obj(files[i]);
    EXPECT_TRUE(bitwise_equal(fam.poses[i], m.V)) << files[i];  // poses keep file order
    EXPECT_EQ(fam.F, m.F);
  }
  EXPECT_FALSE(bitwise_equal(fam.poses[0], fam.poses[1]));
}

TEST(Family, SingleFileIsAFamilyOfOne) {
  const TriMesh m = awkward_mesh(12, 20);
  const std::string path = temp_dir() + "/one.ply";
  write_ply(path, m.V, m.F);
  const MeshFamily fam = load_family(path);
  ASSERT_EQ(fam.poses.size(), 1u);
  EXPECT_EQ(fam.F, m.F);
  EXPECT_TRUE(bitwise_equal(fam.poses[0], m.V));
}

TEST(Family, ReferencePoseByPathOrFileName) {
  const TriMesh m = awkward_mesh(12, 20);
  const std::string dir = temp_dir();
  for (const char* name : {"p1.obj", "p2.obj", "p10.obj"}) write_obj(dir + "/" + name, m.V, m.F);
  const MeshFamily fam = load_family(dir);
  EXPECT_EQ(reference_pose(fam, ""), 0);
  EXPECT_EQ(reference_pose(fam, "p10.obj"), 2);  // by name, in natural order
  EXPECT_EQ(reference_pose(fam, dir + "/p2.obj"), 1);
  EXPECT_EQ(reference_pose(fam, dir + "/./p2.obj"), 1);  // the same path spelt otherwise
  const std::string e = error_of([&] { reference_pose(fam, "p3.obj"); });
  EXPECT_NE(e.find("--reference p3.obj is not a file of the family (3 files)"), std::string::npos) << e;
}

TEST(Family, MixedFormatsWithOneTopologyLoad) {
  const TriMesh m = awkward_mesh(12, 20);
  const std::string dir = temp_dir();
  write_obj(dir + "/p1.obj", m.V, m.F);
  write_off(dir + "/p2.off", 0.5 * m.V, m.F);
  write_ply(dir + "/p10.ply", 0.25 * m.V, m.F, {}, true);
  const MeshFamily fam = load_family(dir);
  ASSERT_EQ(fam.poses.size(), 3u);
  EXPECT_TRUE(bitwise_equal(fam.poses[2], Vertices(0.25 * m.V)));  // p10 sorts last
}

TEST(Family, ChangedFaceListNamesTheFileAndTheFace) {
  LCOL_REQUIRE_SCAPE();
  const std::string dir = temp_dir();
  TriMesh m2 = read_obj(kScape + "/2.obj");
  const Eigen::RowVector3i original = m2.F.row(100);
  std::swap(m2.F(100, 1), m2.F(100, 2));  // same vertices, other orientation
  write_obj(dir + "/2_changed.obj", m2.V, m2.F);
  const std::vector<std::string> files = {kScape + "/1.obj", dir + "/2_changed.obj",
                                          kScape + "/3.obj"};
  try {
    load_family(files);
    FAIL() << "no TopologyError";
  } catch (const TopologyError& e) {
    const std::string what = e.what();
    const std::string expected =
        dir + "/2_changed.obj: face 100 is (" + std::to_string(original(0)) + ", " +
        std::to_string(original(2)) + ", " + std::to_string(original(1)) + "), expected (" +
        std::to_string(original(0)) + ", " + std::to_string(original(1)) + ", " +
        std::to_string(original(2)) + ") as in " + kScape + "/1.obj (faces and vertices counted from 0)";
    EXPECT_EQ(what, expected);
  }
}

TEST(Family, VertexAndFaceCountMismatches) {
  const std::string dir = temp_dir();
  const TriMesh m = awkward_mesh(12, 20);
  write_obj(dir + "/a.obj", m.V, m.F);
  Vertices more(13, 3);
  more << m.V, Eigen::RowVector3d(1, 2, 3);
  write_obj(dir + "/b.obj", more, m.F);
  EXPECT_NE(error_of([&] {
              load_family({dir + "/a.obj", dir + "/b.obj"});
            }).find(dir + "/b.obj: 13 vertices, expected 12 as in " + dir + "/a.obj"),
            std::string::npos);
  const Faces fewer = m.F.topRows(19);
  write_obj(dir + "/c.obj", m.V, fewer);
  EXPECT_NE(error_of([&] {
              load_family({dir + "/a.obj", dir + "/c.obj"});
            }).find("c.obj: 19 faces, expected 20"),
            std::string::npos);
  EXPECT_THROW(load_family({dir + "/a.obj", dir + "/c.obj"}), TopologyError);
}

TEST(Family, FirstBadFileInOrderIsReported) {
  // Several files fail; the error must not depend on which thread finished first.
  const std::string dir = temp_dir();
  const TriMesh m = awkward_mesh(12, 20);
  std::vector<std::string> files;
  for (int i = 0; i < 16; ++i) {
    files.push_back(dir + "/p" + std::to_string(i) + ".obj");
    if (i == 5 || i == 9 || i == 14)
      write_file(files.back(), "v 0 0 0\nv 1 0 0\nf 1 2 3\n");
    else
      write_obj(files.back(), m.V, m.F);
  }
  for (int run = 0; run < 5; ++run)
    expect_parse_error([&] { load_family(files); },
                       {"p5.obj:3: ", "vertex index 3 out of range [1, 2]"}, 3);
}

}  // namespace
}  // namespace lcol::test
