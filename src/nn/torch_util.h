// Internal helpers shared by the libtorch translation units of src/nn (never included by a
// public header: it pulls in libtorch).
#pragma once
#include <dlfcn.h>
#include <torch/torch.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <iterator>
#include <string>
#include <zlib.h>

#include "mesh/errors.h"
#include "mesh/input_file.h"
#include "nn/embedding.h"

namespace lcol::nn_detail {

// The threads of the networks: n libtorch intra-op (OpenMP) threads and a single-threaded
// OpenBLAS. libtorch's setting does not reach OpenBLAS's own pool, and two pools on the same
// cores starve each other: train-detector (batch 256, 2 cores) took 73 s with 2 + 2 threads
// against 38 s with 1 + 1 on an idle machine, and OpenBLAS's pool alone collapses when the
// cores are busy (2 BLAS threads under two busy loops: > 150 s; 1 thread: 65 s). OpenMP's
// threads must also sleep rather than spin between regions on busy cores: `lcollision`
// starts lcollision-learn with OMP_WAIT_POLICY=PASSIVE (libgomp reads it at load time, so a
// program that links the library sets it in its own environment): 68 s with 2 threads
// against 63 s with one under the same load, where spinning threads took several times longer. The BLAS is found at run time, so any libblas.so.3 works.
inline void set_torch_threads(int n) {
  torch::set_num_threads(std::max(1, n));
  using Fn = void (*)(int);
  if (auto f = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) f(1);
}

// Row-major float matrix <-> 2-D float32 tensor (copies).
inline torch::Tensor to_tensor(const MatrixXfR& X) {
  return torch::from_blob(const_cast<float*>(X.data()), {X.rows(), X.cols()}, torch::kFloat32)
      .clone();
}
inline MatrixXfR to_eigen(const torch::Tensor& t) {
  const torch::Tensor c = t.contiguous().to(torch::kFloat32);
  MatrixXfR M(c.size(0), c.size(1));
  std::memcpy(M.data(), c.data_ptr<float>(), sizeof(float) * size_t(M.size()));
  return M;
}

// Writes an archive to PATH.tmp and renames it over PATH (a reader never sees half a file).
inline void atomic_save(torch::serialize::OutputArchive& ar, const std::string& path) {
  // Serialised in memory first: libtorch's file writer finishes the archive in its
  // destructor, which on a full disk threw during unwinding (std::terminate, exit 134).
  std::ostringstream bytes;
  try {
    ar.save_to(bytes);
  } catch (const c10::Error& e) {
    throw IoError(path, std::string("cannot write: ") + e.what_without_backtrace());
  }
  const std::string tmp = path + ".tmp";
  std::error_code ec;
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    const std::string& b = bytes.str();
    f.write(b.data(), std::streamsize(b.size()));
    f.flush();
    if (!f) {
      const int err = errno;
      f.close();
      std::filesystem::remove(tmp, ec);
      throw IoError(path, "cannot write " + tmp + ": " + std::strerror(err ? err : EIO));
    }
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw IoError(path, "cannot rename " + tmp + ": " + ec.message());
  }
}

// Checks every record of a libtorch archive (a zip file, records stored uncompressed; `b`
// its bytes) against the CRC-32 its central directory holds: libtorch itself never does, so
// a detector with damaged bytes loaded and answered wrong. Returns "" or what is wrong.
// Archives it cannot walk (zip64 directories, compressed records) are left to libtorch.
inline std::string archive_crc_problem(const std::string& b) {
  auto u16 = [&](size_t o) { return o + 2 <= b.size() ? uint32_t(uint8_t(b[o])) | uint32_t(uint8_t(b[o + 1])) << 8 : 0u; };
  auto u32 = [&](size_t o) { return o + 4 <= b.size() ? u16(o) | u16(o + 2) << 16 : 0u; };
  if (b.size() < 22) return "";
  size_t eocd = std::string::npos;
  for (size_t o = b.size() - 22 + 1; o-- > 0 && b.size() - o <= 22 + 65535;)
    if (u32(o) == 0x06054b50u) {
      eocd = o;
      break;
    }
  if (eocd == std::string::npos) return "";
  const uint32_t entries = u16(eocd + 10), dir_size = u32(eocd + 12), dir_at = u32(eocd + 16);
  if (entries == 0xffff || dir_at == 0xffffffffu || size_t(dir_at) + dir_size > b.size()) return "";
  size_t o = dir_at;
  for (uint32_t k = 0; k < entries; ++k) {
    if (u32(o) != 0x02014b50u) return "";
    const uint32_t method = u16(o + 10), crc = u32(o + 16), csize = u32(o + 20);
    const uint32_t nlen = u16(o + 28), xlen = u16(o + 30), clen = u16(o + 32), local = u32(o + 42);
    const std::string name = b.substr(std::min(b.size(), o + 46), nlen);
    o += 46 + size_t(nlen) + xlen + clen;
    if (method != 0 || csize == 0xffffffffu || local == 0xffffffffu) continue;
    if (u32(local) != 0x04034b50u) return "record " + name + ": damaged local header";
    const size_t data = size_t(local) + 30 + u16(local + 26) + u16(local + 28);
    if (data + csize > b.size()) return "record " + name + ": truncated";
    const uLong got = crc32(crc32(0L, Z_NULL, 0), reinterpret_cast<const Bytef*>(b.data() + data), uInt(csize));
    if (got != crc) return "record " + name + ": CRC mismatch (damaged bytes)";
  }
  return "";
}

// Reads an archive (the file once, through InputFile: checked, then parsed from memory); a file
// that is not one throws ParseError "PATH: not WHAT (...)", a damaged one "PATH: damaged, not
// readable as WHAT (record ...: CRC mismatch ...)"; a folder, a special file (refused at once,
// never waited on) or an unreadable file throws IoError (mesh/input_file.h).
inline void load_archive(torch::serialize::InputArchive& ar, const std::string& path,
                         const std::string& what) {
  const std::string bytes = read_input_file(path, what);
  if (const std::string bad = archive_crc_problem(bytes); !bad.empty())
    throw ParseError(path, 0, "damaged, not readable as " + what + " (" + bad + ")");
  try {
    ar.load_from(bytes.data(), bytes.size());
  } catch (const c10::Error& e) {
    throw ParseError(path, 0, "not " + what + " (" + e.what_without_backtrace() + ")");
  }
}

}  // namespace lcol::nn_detail
