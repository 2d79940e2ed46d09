// The malformed-input corpus (tests/data/malformed, rebuilt by make_corpus.py): every file
// must be rejected with a ParseError naming the file, the line where there is one, and
// what was wrong, quickly and without large allocations.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <future>
#include <new>

#include "mesh/family.h"
#include "mesh/io.h"
#include "test_util.h"

// ---- allocation probe: the largest single operator-new request while armed ----
// Replacing the global operator new is incompatible with AddressSanitizer's own, so the
// probe is compiled out in sanitizer builds (the tests then only check the errors).
#if defined(__SANITIZE_ADDRESS__)
#define LCOL_ALLOC_PROBE 0
#else
#define LCOL_ALLOC_PROBE 1
namespace {
std::atomic<bool> g_probe_armed{false};
std::atomic<std::size_t> g_probe_max{0};
}  // namespace
void* operator new(std::size_t n) {
  if (g_probe_armed.load(std::memory_order_relaxed)) {
    std::size_t prev = g_probe_max.load(std::memory_order_relaxed);
    while (n > prev && !g_probe_max.compare_exchange_weak(prev, n)) {
    }
  }
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#endif

namespace lcol::test {
namespace {

// Largest single allocation made by fn (0 when the probe is compiled out).
std::size_t largest_allocation(const std::function<void()>& fn) {
#if LCOL_ALLOC_PROBE
  g_probe_max = 0;
  g_probe_armed = true;
  try {
    fn();
  } catch (...) {
    g_probe_armed = false;
    throw;
  }
  g_probe_armed = false;
  return g_probe_max;
#else
  fn();
  return 0;
#endif
}

std::string corpus(const std::string& name) { return kMalformed + "/" + name; }

struct Case {
  const char* file;
  int line;  // 0: the error has no line (binary data, whole-file problems)
  const char* detail;
};

const Case kCases[] = {
    {"empty.obj", 0, "file is empty"},
    {"garbage.obj", 1, "unknown statement '\\x00\\x01\\x02"},
    {"zero_index.obj", 5, "face index 0 (OBJ indices start at 1)"},
    {"out_of_range.obj", 5, "vertex index 5 out of range [1, 3]"},
    {"nan.obj", 2, "coordinate is not finite (nan)"},
    {"short_face.obj", 5, "face has 2 corners, expected at least 3"},
    {"no_faces.obj", 0, "no faces"},
    {"inf.off", 4, "coordinate is not finite (inf)"},
    {"absurd_count.off", 2, "truncated: expected 1000000000000 vertices, the 6 bytes left in the file cannot hold them"},
    {"negative_count.off", 2, "negative vertex count -3"},
    {"truncated_binary.ply", 0, "truncated: expected 10 vertices, file ends after 4"},
    {"truncated_ascii.ply", 11, "truncated: expected 4 vertices, file ends after 2"},
    {"absurd_count.ply", 0, "truncated: expected 1000000000000 vertices, file ends after 1"},
    {"truncated_big_endian.ply", 0, "truncated: expected 3 vertices, file ends after 2"},
    {"bad_header.ply", 4, "unknown property type 'flaot'"},
    {"out_of_range.ply", 14, "vertex index 3 out of range [0, 3)"},
    {"nan.ply", 0, "vertex 1 (byte offset"},
    {"negative_list_count.ply", 0, "negative list count -1"},
};

TEST(Malformed, EveryCorpusFileIsRejectedPrecisely) {
  for (const Case& c : kCases) {
    SCOPED_TRACE(c.file);
    const std::string path = corpus(c.file);
    ASSERT_TRUE(fs::exists(path)) << "missing corpus file; run tests/data/malformed/make_corpus.py";
    const std::string prefix =
        c.line > 0 ? path + ":" + std::to_string(c.line) + ": " : path + ": ";
    const std::string what =
        expect_parse_error([&] { read_mesh(path); }, {prefix, c.detail}, c.line);
    EXPECT_EQ(what.rfind(prefix, 0), 0u) << what;  // "FILE:LINE: DETAIL"
  }
}

TEST(Malformed, NanPlyNamesTheCoordinate) {
  expect_parse_error([&] { read_ply(corpus("nan.ply")); }, {"coordinate z is not finite (nan)"}, 0);
}

TEST(Malformed, AbsurdCountsFailFastWithoutBigAllocations) {
  for (const char* name : {"absurd_count.ply", "absurd_count.off"}) {
    SCOPED_TRACE(name);
    const std::size_t biggest =
        largest_allocation([&] { EXPECT_THROW(read_mesh(corpus(name)), ParseError); });
    EXPECT_LT(biggest, std::size_t(1) << 20) << "largest allocation " << biggest << " bytes";
  }
}

TEST(Malformed, HugeBinaryListCountIsRejectedBeforeAllocating) {
  // A face claiming 4 billion corners in a tiny file.
  std::string bytes =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uint int vertex_indices\nend_header\n";
  bytes += std::string(36, '\0');
  bytes += std::string("\xff\xff\xff\xff", 4) + std::string(12, '\0');
  const std::string path = write_file(temp_dir() + "/huge_list.ply", bytes);
  const std::size_t biggest = largest_allocation([&] {
    expect_parse_error([&] { read_ply(path); }, {"huge_list.ply: ", "list of 4294967295 items"}, 0);
  });
  EXPECT_LT(biggest, std::size_t(1) << 20);
}

TEST(Malformed, FiveMegabyteLineIsRejectedWithBoundedMemory) {
  // Not committed (too big): a valid start, then one 5 MB line of coordinates.
  const std::string path = temp_dir() + "/long_line.obj";
  {
    std::ofstream f(path, std::ios::binary);
    f << "v 0 0 0\nv 1 0 0\nv ";
    const std::string chunk(1 << 16, '1');
    for (int i = 0; i < 80; ++i) f << chunk;  // 5 MiB without a newline
    f << " 0 0\nf 1 2 3\n";
  }
  ASSERT_GT(fs::file_size(path), 5u << 20);
  const std::size_t biggest = largest_allocation([&] {
    expect_parse_error([&] { read_obj(path); },
                       {"long_line.obj:3: ", "line longer than 1048576 bytes"}, 3);
  });
  EXPECT_LT(biggest, std::size_t(3) << 20) << "the reader buffered " << biggest << " bytes";
}

TEST(Malformed, FamilyWithDifferentFaceListsNamesTheFile) {
  try {
    load_family(corpus("family_mismatch"));
    FAIL() << "no TopologyError";
  } catch (const TopologyError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("family_mismatch/b.obj"), std::string::npos) << what;
    EXPECT_NE(what.find("face 0 is (0, 1, 3), expected (0, 1, 2)"), std::string::npos) << what;
    EXPECT_NE(what.find("family_mismatch/a.obj"), std::string::npos) << what;
  }
}

}  // namespace
TEST(Malformed, FifoNamedAsAMeshIsRefusedAtOnce) {
  // Opening a FIFO for reading waits for a writer: a reader that did so hung forever on
  // `check y.obj` with y.obj a FIFO (session-27 audit). It must be refused without waiting.
  const std::string path = temp_dir() + "/fifo_mesh.obj";
  ::unlink(path.c_str());
  ASSERT_EQ(::mkfifo(path.c_str(), 0600), 0);
  auto read = std::async(std::launch::async, [&] { return read_mesh(path); });
  if (read.wait_for(std::chrono::seconds(10)) == std::future_status::timeout) {
    const int fd = ::open(path.c_str(), O_WRONLY | O_NONBLOCK);  // release the blocked reader
    if (fd >= 0) ::close(fd);
    read.wait();
    FAIL() << "read_mesh waited for a writer on a FIFO";
  }
  try {
    read.get();
    FAIL() << "a FIFO was read as a mesh";
  } catch (const IoError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("fifo_mesh.obj"), std::string::npos) << what;
    EXPECT_NE(what.find("not a regular file"), std::string::npos) << what;
  }
  ::unlink(path.c_str());
}

}  // namespace
