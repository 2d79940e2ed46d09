// InputFile, read_input_file and require_regular_file (mesh/input_file.h): the one way every
// reader opens its inputs. A FIFO must be refused at once (plain open() waits for a writer),
// a folder and a missing file named, and a regular file read byte for byte.
#include "mesh/input_file.h"

#include <gtest/gtest.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <future>
#include <random>
#include <string>

#include "../common/temp_dir.h"
#include "mesh/errors.h"
#include "mesh/family.h"
#include "mesh/json_file.h"

namespace {

using namespace lcol;

// Runs f() on another thread; if it is still running after 10 s, a writer is opened on the
// FIFO to release it, and the test fails (the call waited for a writer).
template <class F>
std::string error_of(const std::string& fifo, F f) {
  auto call = std::async(std::launch::async, [&]() -> std::string {
    try {
      f();
    } catch (const IoError& e) {
      return e.what();
    }
    return "no IoError";
  });
  if (call.wait_for(std::chrono::seconds(10)) == std::future_status::timeout) {
    const int fd = ::open(fifo.c_str(), O_WRONLY | O_NONBLOCK);
    if (fd >= 0) ::close(fd);
    call.wait();
    return "waited for a writer";
  }
  return call.get();
}

TEST(InputFile, RegularFileReadsByteForByte) {
  const std::string dir = test::fresh_temp_dir("input_file_bytes");
  std::string bytes(200000, '\0');  // over several 64 KiB chunks, with NULs and every byte value
  std::mt19937 rng(7);
  for (char& c : bytes) c = char(rng() & 0xff);
  const std::string path = dir + "/data.bin";
  std::ofstream(path, std::ios::binary).write(bytes.data(), std::streamsize(bytes.size()));
  EXPECT_EQ(read_input_file(path), bytes);
  InputFile f(path, "a test file");
  EXPECT_EQ(f.size(), bytes.size());
  char head[5];
  ASSERT_EQ(f.read(head, 5), 5u);
  EXPECT_EQ(std::string(head, 5), bytes.substr(0, 5));
  EXPECT_EQ(f.read_all(), bytes.substr(5));  // the rest
  EXPECT_EQ(f.read(head, 5), 0u);            // at the end
  InputFile moved = std::move(f);            // ownership moves; no double close
  EXPECT_EQ(moved.path(), path);
  const std::string empty = dir + "/empty";
  std::ofstream(empty).flush();
  EXPECT_EQ(read_input_file(empty), "");
  EXPECT_NO_THROW(require_regular_file(path));
}

TEST(InputFile, FifoIsRefusedAtOnceByEveryReader) {
  const std::string dir = test::fresh_temp_dir("input_file_fifo");
  const std::string fifo = dir + "/pipe.json";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const std::vector<std::pair<std::string, std::function<void()>>> readers = {
      {"InputFile", [&] { InputFile f(fifo, "a thing"); }},
      {"read_input_file", [&] { read_input_file(fifo); }},
      {"require_regular_file", [&] { require_regular_file(fifo); }},
      {"read_json_file", [&] { read_json_file(fifo); }},
      {"family_files_hash", [&] { family_files_hash({fifo}); }},
  };
  for (const auto& [name, read] : readers) {
    const std::string what = error_of(fifo, read);
    EXPECT_NE(what.find(fifo + ": not a regular file"), std::string::npos) << name << ": " << what;
  }
  EXPECT_NE(error_of(fifo, [&] { InputFile f(fifo, "a thing"); }).find("not a regular file, not a thing"),
            std::string::npos);
}

TEST(InputFile, FolderAndMissingFileAreNamed) {
  const std::string dir = test::fresh_temp_dir("input_file_folder");
  try {
    InputFile f(dir, "a mesh file");
    FAIL() << "a folder was opened";
  } catch (const IoError& e) {
    EXPECT_EQ(std::string(e.what()), dir + ": is a folder, not a mesh file");
    EXPECT_EQ(e.file(), dir);
    EXPECT_EQ(e.detail(), "is a folder, not a mesh file");
  }
  try {
    read_input_file(dir + "/missing");
    FAIL() << "a missing file was read";
  } catch (const IoError& e) {
    EXPECT_EQ(std::string(e.what()), dir + "/missing: cannot open: No such file or directory");
  }
  EXPECT_THROW(require_regular_file(dir), IoError);
}

}  // namespace
