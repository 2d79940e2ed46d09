// The lcollision executable as a user runs it: `check` output, known collision counts on the
// real families, and a one-line error with a non-zero exit for every malformed input.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../common/cli.h"
#include "../common/temp_dir.h"

namespace fs = std::filesystem;

namespace {

using lcol::test::CmdResult;
using lcol::test::expect_one_line_error;
CmdResult run(const std::string& args) { return lcol::test::run_cli(args); }

std::vector<nlohmann::json> json_lines(const std::string& s) {
  std::vector<nlohmann::json> v;
  std::istringstream in(s);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line[0] == '{') v.push_back(nlohmann::json::parse(line));
  return v;
}

const std::string kData = LCOL_SHARED_DATA;
bool have(const std::string& sub) { return fs::exists(kData + "/" + sub); }


}  // namespace

TEST(CliCheck, HelpOnEveryCommand) {
  // Geometry commands run in lcollision itself, learning commands in lcollision-learn (run
  // by lcollision with the same arguments): every one answers --help through lcollision.
  for (const std::string args :
       {"--help", "check --help", "body --help", "body sample --help", "acap roundtrip --help",
        "train-embedding --help", "sample-poses --help", "domains --help", "augment --help",
        "merge --help", "decode --help", "train-detector --help", "evaluate --help",
        "resolve --help", "report --help", "active --help", "ensemble --help"}) {
    const CmdResult r = run(args);
    EXPECT_EQ(r.status, 0) << args << ": " << r.out;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << args;
  }
  // Usage errors (unknown option, bad number, out of range, missing argument) are one line
  // too, in both executables, with CLI11's non-zero codes.
  for (const std::string args :
       {"check --no-such-option x.obj", "check", "body sample --count abc",
        "train-detector --model m --data d.h5 --out o.pt --epochs abc",
        "evaluate --model m --detector d.pt --data d.h5 --threshold 1.5", "no-such-command"})
    expect_one_line_error(args);
  // The top-level help names the learning commands too.
  const CmdResult top = run("--help");
  for (const char* c : {"train-embedding", "augment", "train-detector", "resolve"})
    EXPECT_NE(top.out.find(c), std::string::npos) << c;
}

TEST(CliCheck, ScapeFamilyHasTwoCollidingPoses) {
  if (!have("scape")) GTEST_SKIP() << "no " << kData << "/scape";
  const CmdResult r = run("check --json " + kData + "/scape");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto rows = json_lines(r.out);
  ASSERT_EQ(rows.size(), 71u);
  int colliding = 0;
  for (const auto& j : rows) {
    EXPECT_EQ(j["vertices"], 2161);
    EXPECT_EQ(j["faces"], 4318);
    EXPECT_EQ(j["colliding"].template get<bool>(), j["pairs"].get<int>() > 0);
    EXPECT_EQ(j["colliding"].template get<bool>(), j["energy"].get<double>() > 0);
    EXPECT_GT(j["ms"].get<double>(), 0.0);
    colliding += j["colliding"].template get<bool>();
  }
  EXPECT_EQ(colliding, 2);
}

TEST(CliCheck, SambaFamilyHas84CollidingFrames) {
  if (!have("vlasic-samba")) GTEST_SKIP() << "no " << kData << "/vlasic-samba";
  const CmdResult r = run("check --json " + kData + "/vlasic-samba");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto rows = json_lines(r.out);
  ASSERT_EQ(rows.size(), 150u);
  int colliding = 0;
  for (const auto& j : rows) colliding += j["colliding"].template get<bool>();
  EXPECT_EQ(colliding, 84);
}

TEST(CliCheck, ColourWritesAPlyWithRedTriangles) {
  if (!have("vlasic-samba")) GTEST_SKIP();
  const std::string out = ::testing::TempDir() + "/lcol_colour.ply";
  const CmdResult r = run("check " + kData + "/vlasic-samba/mesh_0101.obj --colour " + out);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("self-colliding"), std::string::npos) << r.out;
  std::ifstream f(out, std::ios::binary);
  std::string header, line;
  while (std::getline(f, line) && line != "end_header") header += line + "\n";
  EXPECT_NE(header.find("property uchar red"), std::string::npos) << header;
  EXPECT_NE(header.find("element face 19938"), std::string::npos) << header;
  // The file is PLY: another extension is refused before anything is written (it would
  // have held PLY bytes under an .obj name); so is domains --out.
  const std::string obj = ::testing::TempDir() + "/lcol_colour_refused.obj";
  std::filesystem::remove(obj);
  const CmdResult bad = run("check " + kData + "/vlasic-samba/mesh_0101.obj --colour " + obj);
  expect_one_line_error("check " + kData + "/vlasic-samba/mesh_0101.obj --colour " + obj);
  EXPECT_NE(bad.out.find("--colour writes PLY"), std::string::npos) << bad.out;
  EXPECT_FALSE(std::filesystem::exists(obj));
  const CmdResult dom = run("domains --model " + ::testing::TempDir() + "/no_model --out d.obj");
  EXPECT_NE(dom.out.find("--out writes PLY"), std::string::npos) << dom.out;
}

TEST(CliCheck, MalformedInputsGiveOneLineErrors) {
  const std::string dir = std::string(LCOL_TEST_DATA) + "/malformed";
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string ext = e.path().extension().string();
    if (ext != ".obj" && ext != ".ply" && ext != ".off") continue;
    expect_one_line_error("check " + e.path().string(), e.path().filename().string());
    ++n;
  }
  EXPECT_GE(n, 15);
  expect_one_line_error("check " + dir + "/family_mismatch", "family_mismatch");
  expect_one_line_error("check /no/such/file.obj", "missing file");
  expect_one_line_error("check " + dir + "/make_corpus.py", "unknown extension");
  // A 5 MB single line.
  const std::string big = ::testing::TempDir() + "/lcol_bigline.obj";
  {
    std::ofstream f(big);
    f << "v ";
    for (int i = 0; i < 5 * 1024 * 1024 / 8; ++i) f << "1.000000 ";
    f << "\n";
  }
  expect_one_line_error("check " + big, "5 MB line");
}

TEST(CliStageOne, BadInputsGiveOneLineErrors) {
  const std::string dir = std::string(LCOL_TEST_DATA) + "/malformed";
  expect_one_line_error("acap roundtrip --family " + dir + "/family_mismatch", "acap mismatch");
  expect_one_line_error("train-embedding --family " + dir + "/family_mismatch --out " +
                            ::testing::TempDir() + "/lcol_bad_model",
                        "train-embedding mismatch");
  expect_one_line_error("sample-poses --model /no/such/model --out " + ::testing::TempDir(),
                        "missing model");
  expect_one_line_error("domains --model " + dir + " --out " + ::testing::TempDir() + "/d.ply",
                        "not a model folder");
}

TEST(CliStageOne, AcapRoundTripOnScapeIsExact) {
  if (!have("scape")) GTEST_SKIP();
  const CmdResult r = run("acap roundtrip --json --family " + kData + "/scape");
  ASSERT_EQ(r.status, 0) << r.out;
  const auto rows = json_lines(r.out);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0]["meshes"], 71);
  EXPECT_EQ(rows[0]["vertices"], 2161);
  EXPECT_LE(rows[0]["max_rel_error"].get<double>(), 1e-9);
}

TEST(CliCheck, OneThreadFamilyCheckFinishes) {
  if (!have("scape")) GTEST_SKIP();
  // Regression: the progress loop used to starve the only worker thread.
  const CmdResult r = run("check --threads 1 --json " + kData + "/scape");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(json_lines(r.out).size(), 71u);
}

// ---- robustness of check's outputs and of usage errors ----

namespace {

const std::string kTriangle = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
const std::string kQuad = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n";

void write_text(const std::string& path, const std::string& text) {
  fs::create_directories(fs::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

// The PLY files of a folder, by name, with their "element vertex N" line.
std::map<std::string, std::string> ply_vertex_lines(const std::string& dir) {
  std::map<std::string, std::string> m;
  for (const auto& e : fs::directory_iterator(dir)) {
    std::ifstream f(e.path(), std::ios::binary);
    std::string line;
    while (std::getline(f, line) && line != "end_header")
      if (line.rfind("element vertex", 0) == 0) m[e.path().filename().string()] = line;
  }
  return m;
}

}  // namespace

TEST(CliCheck, ColourNamesOfInputsWithOneStemNeverClash) {
  const std::string d = lcol::test::fresh_temp_dir("colour_names");
  write_text(d + "/a/x.obj", kTriangle);
  write_text(d + "/b/x.obj", kQuad);
  write_text(d + "/a/y.obj", kQuad);
  write_text(d + "/c/x.obj", kTriangle);
  write_text(d + "/c/x.off", "OFF\n3 1 0\n0 0 0\n2 0 0\n0 2 0\n3 0 1 2\n");  // a folder: one topology
  // Same name in two folders: the parent folder tells them apart, each output is its input.
  CmdResult r = run("check --colour " + d + "/out1 " + d + "/a/x.obj " + d + "/b/x.obj");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(ply_vertex_lines(d + "/out1"),
            (std::map<std::string, std::string>{{"a_x.obj.ply", "element vertex 3"},
                                                {"b_x.obj.ply", "element vertex 4"}}));
  // x.obj and x.off in one folder: the full input name, and two different files.
  r = run("check --colour " + d + "/out2 " + d + "/c");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(ply_vertex_lines(d + "/out2"),
            (std::map<std::string, std::string>{{"x.obj.ply", "element vertex 3"},
                                                {"x.off.ply", "element vertex 3"}}));
  auto bytes = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(f), {});
  };
  EXPECT_NE(bytes(d + "/out2/x.obj.ply"), bytes(d + "/out2/x.off.ply"));
  // Distinct stems keep STEM.ply.
  r = run("check --colour " + d + "/out3 " + d + "/a/y.obj " + d + "/b/x.obj");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(ply_vertex_lines(d + "/out3"),
            (std::map<std::string, std::string>{{"y.ply", "element vertex 4"},
                                                {"x.ply", "element vertex 4"}}));
  // One file twice cannot get two names: refused before anything is written.
  expect_one_line_error("check --colour " + d + "/out4 " + d + "/a/x.obj " + d + "/a/x.obj",
                        "one file twice");
  EXPECT_FALSE(fs::exists(d + "/out4"));
}

TEST(CliCheck, JsonOfAFileNameThatIsNotUtf8) {
  const std::string d = lcol::test::fresh_temp_dir("bad_utf8");
  write_text(d + "/bad\xff.obj", kTriangle);
  write_text(d + "/good.obj", kTriangle);
  const CmdResult r = run("check --json " + d);
  ASSERT_EQ(r.status, 0) << r.out;
  const auto rows = json_lines(r.out);
  ASSERT_EQ(rows.size(), 2u) << r.out;
  // The invalid byte is replaced by U+FFFD; the rest of the name and the results are kept.
  EXPECT_EQ(rows[0]["file"].get<std::string>(), d + "/bad\xef\xbf\xbd.obj");
  EXPECT_EQ(rows[0]["faces"], 1);
  EXPECT_EQ(rows[1]["file"].get<std::string>(), d + "/good.obj");
}

TEST(CliCheck, OutputFolderThatIsAFileIsOneLineError) {
  const std::string d = lcol::test::fresh_temp_dir("out_is_file");
  write_text(d + "/a.obj", kTriangle);
  write_text(d + "/b.obj", kQuad);
  write_text(d + "/afile", "x");
  for (const std::string& args :
       {"check --colour " + d + "/afile " + d + "/a.obj " + d + "/b.obj",
        "body sample --count 1 --seed 1 --out " + d + "/afile"}) {
    expect_one_line_error(args);
    const CmdResult r = run(args);
    EXPECT_NE(r.out.find("cannot create the output folder"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("a file of that name exists"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find("filesystem error"), std::string::npos) << r.out;
  }
  // A file on the way to the folder.
  const CmdResult r = run("check --colour " + d + "/afile/sub " + d + "/a.obj " + d + "/b.obj");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.out.find("is a file, not a folder"), std::string::npos) << r.out;
}

TEST(CliCheck, UnknownCommandIsNamed) {
  expect_one_line_error("nosuch");
  const CmdResult r = run("nosuch --json x.obj");
  EXPECT_NE(r.status, 0);
  EXPECT_EQ(r.out, "lcollision: error: unknown command 'nosuch' (see lcollision --help)\n");
  // Known commands and the top-level options still work.
  EXPECT_EQ(run("--version").status, 0);
  EXPECT_EQ(run("check --help").status, 0);
}

TEST(CliCheck, NumericOptionsSayWhatTheyExpect) {
  const struct {
    std::string args, message;
  } cases[] = {
      {"check --threads abc x.obj", "--threads: expected a non-negative integer, got 'abc'"},
      {"check --threads -1 x.obj", "--threads: expected a non-negative integer, got '-1'"},
      {"check --threads 1.5 x.obj", "--threads: expected a non-negative integer, got '1.5'"},
      {"check --threads 99999999999 x.obj",
       "--threads: expected a non-negative integer of at most 2147483647, got '99999999999'"},
      {"body sample --count -1 --seed 1 --out o", "--count: expected a non-negative integer"},
      {"demo --contact-regions 300", "--contact-regions: expected an integer from 0 to 256"},
      // The learning commands' number validators (checked before any file is read).
      {"augment --model m --samples 0 --seed 1 --out o.h5", "--samples: expected a positive number, got '0'"},
      {"train-detector --model m --data d.h5 --out o.pt --clearance-weight inf",
       "--clearance-weight: expected a non-negative number, got 'inf'"},
      {"evaluate --model m --detector d.pt --data d.h5 --threshold 1.5",
       "--threshold: expected a number from 0 to 1, got '1.5'"},
      {"augment --model m --samples 5 --seed -1 --out o.h5",
       "--seed: expected a seed, an integer from 0 to 18446744073709551615, got '-1'"},
      // Range checks that the commands made after parsing (exit 1, no range in --help) until
      // session 25: now the parser's, like the rest.
      {"bench-detect --model m --detector d.pt --samples 0", "--samples: expected a positive integer, got '0'"},
      {"bench-detect --model m --detector d.pt --fcl-samples -1", "--fcl-samples: expected a non-negative integer"},
      {"bench-detect --model m --detector d.pt --repeats 0", "--repeats: expected a positive integer"},
      {"report --run r --poses -1", "--poses: expected a non-negative integer, got '-1'"},
      {"active --model m --budget 10 --rounds 1 --seed 1 --out a.pt --ensemble 1",
       "--ensemble: expected an integer from 2 to 1024, got '1'"},
      {"active --model m --budget 10 --rounds 1 --seed 1 --out a.pt --uniform-share 2",
       "--uniform-share: expected a number from 0 to 1, got '2'"},
      {"resolve --model m --detector d.pt --random 3 --out o --unit-mm -5",
       "--unit-mm: expected a positive number, got '-5'"},
      // Decimal numbers only: strtod alone read hex (0x10 as 16) and skipped leading blanks.
      {"resolve --model m --detector d.pt --random 3 --out o --unit-mm 0x10",
       "--unit-mm: expected a positive number, got '0x10'"},
      {"resolve --model m --detector d.pt --random 3 --out o --unit-mm ' 5'",
       "--unit-mm: expected a positive number, got ' 5'"},
  };
  for (const auto& c : cases) {
    expect_one_line_error(c.args);
    const CmdResult r = run(c.args);
    EXPECT_GT(r.status, 100) << c.args << ": the parser's exit code";
    EXPECT_NE(r.out.find(c.message), std::string::npos) << c.args << ": " << r.out;
    EXPECT_EQ(r.out.find("not in range"), std::string::npos) << c.args << ": " << r.out;
  }
}

// body sample: pose i depends only on (seed, i, resolution); a rerun keeps what is there, adds
// what is missing and removes the poses beyond a smaller --count, so the folder read as a family
// always holds --count poses; another seed in the same folder is refused, leaving it as it was.
TEST(CliCheck, BodySampleFolderHoldsExactlyCountPoses) {
  const std::string d = lcol::test::fresh_temp_dir("body_sample");
  const std::string out = d + "/poses";
  auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  auto listing = [&] {
    std::vector<std::string> v;
    for (const auto& e : fs::directory_iterator(out)) v.push_back(e.path().filename().string());
    std::sort(v.begin(), v.end());
    return v;
  };
  CmdResult r = run("body sample --count 3 --seed 5 --out " + out + " --threads 1");
  ASSERT_EQ(r.status, 0) << r.out;
  const std::vector<std::string> three = {"body_sample.json", "pose_00000.obj", "pose_00001.obj", "pose_00002.obj"};
  EXPECT_EQ(listing(), three);
  const std::string p2 = bytes(out + "/pose_00002.obj");
  write_text(out + "/notes.txt", "mine");
  r = run("body sample --count 2 --seed 5 --out " + out);
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("0 written, 2 already there, 1 beyond --count removed"), std::string::npos) << r.out;
  EXPECT_EQ(listing(), (std::vector<std::string>{"body_sample.json", "notes.txt", "pose_00000.obj", "pose_00001.obj"}));
  EXPECT_EQ(nlohmann::json::parse(bytes(out + "/body_sample.json"))["count"], 2);
  r = run("body sample --count 3 --seed 5 --out " + out + " --threads 2");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(bytes(out + "/pose_00002.obj"), p2);  // the same pose again, whatever the threads
  // A kept pose file damaged since: --check (which makes every pose anyway) writes it again.
  const std::string p1 = bytes(out + "/pose_00001.obj");
  write_text(out + "/pose_00001.obj", p1.substr(0, p1.size() / 2));
  r = run("body sample --count 3 --seed 5 --out " + out + " --check");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("1 written, 2 already there, 1 of them damaged or changed and written again"),
            std::string::npos) << r.out;
  EXPECT_EQ(bytes(out + "/pose_00001.obj"), p1);
  const std::string manifest = bytes(out + "/body_sample.json");
  expect_one_line_error("body sample --count 1 --seed 6 --out " + out);
  EXPECT_EQ(bytes(out + "/body_sample.json"), manifest);
  EXPECT_EQ(listing().size(), 5u);
  // A decimation target above the full body's 13,380 vertices is refused (it gave the full body).
  expect_one_line_error("body sample --count 1 --seed 5 --vertices 13381 --out " + d + "/big");
  EXPECT_FALSE(fs::exists(d + "/big"));
}
