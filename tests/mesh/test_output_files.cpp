// Output files: the atomic writer leaves the old file or the new one and never a .tmp, and the
// output lock refuses a second writer of the same folder or file until the first lets go.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>

#include "mesh/atomic_file.h"
#include "mesh/errors.h"
#include "mesh/output_lock.h"
#include "test_util.h"

namespace lcol::test {
namespace {

namespace fs = std::filesystem;

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(OutputFiles, AtomicWriteReplacesOrLeavesTheFileAsItWas) {
  const std::string dir = temp_dir();
  const std::string f = dir + "/a.json";
  write_file_atomic(f, "one");
  write_file_atomic(f, "two");
  EXPECT_EQ(slurp(f), "two");
  EXPECT_FALSE(fs::exists(f + ".tmp"));
  // No such folder: IoError naming the file, nothing left behind.
  try {
    write_file_atomic(dir + "/no/such/b.json", "x");
    ADD_FAILURE() << "no error";
  } catch (const IoError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/no/such/b.json"), std::string::npos) << e.what();
  }
  // A folder in the way of the rename: the old contents stay, the .tmp goes.
  fs::create_directories(dir + "/c.json/inside");
  EXPECT_THROW(write_file_atomic(dir + "/c.json", "x"), IoError);
  EXPECT_FALSE(fs::exists(dir + "/c.json.tmp"));
  EXPECT_TRUE(fs::is_directory(dir + "/c.json/inside"));
}

TEST(OutputFiles, LockRefusesASecondWriterUntilReleased) {
  const std::string dir = temp_dir();
  // A folder is locked itself (flock locks are per open file, so one process shows it).
  {
    const OutputLock a(dir);
    try {
      const OutputLock b(dir);
      ADD_FAILURE() << "second lock taken";
    } catch (const IoError& e) {
      EXPECT_NE(std::string(e.what()).find("in use by another run"), std::string::npos) << e.what();
    }
  }
  { const OutputLock again(dir); }
  // A file through a hidden sidecar beside it, removed on release; the file itself untouched.
  const std::string f = dir + "/det.pt";
  write_file_atomic(f, "bytes");
  {
    std::optional<OutputLock> a;
    a.emplace(f);
    EXPECT_TRUE(fs::exists(dir + "/.det.pt.lock"));
    EXPECT_THROW(OutputLock{f}, IoError);
    a.reset();
    EXPECT_FALSE(fs::exists(dir + "/.det.pt.lock"));
    const OutputLock b(f);  // free again
  }
  EXPECT_EQ(slurp(f), "bytes");
  // A stale sidecar (a killed run's) is reused.
  write_file_atomic(dir + "/.det.pt.lock", "");
  { const OutputLock c(f); }
  EXPECT_FALSE(fs::exists(dir + "/.det.pt.lock"));
  // Another file, or a file in a folder that is itself locked, is not affected.
  const OutputLock d(dir);
  const OutputLock e(dir + "/other.pt");
  const OutputLock g(f);
  // A missing folder: IoError, not a crash.
  EXPECT_THROW(OutputLock{dir + "/missing/x.pt"}, IoError);
}

}  // namespace
}  // namespace lcol::test
