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
#include <string>

#include "mesh/errors.h"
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

// Reads an archive; a file that is not one throws Error "PATH: not WHAT (...)".
inline void load_archive(torch::serialize::InputArchive& ar, const std::string& path,
                         const std::string& what) {
  try {
    ar.load_from(path);
  } catch (const c10::Error& e) {
    throw Error(path + ": not " + what + " (" + e.what_without_backtrace() + ")");
  }
}

}  // namespace lcol::nn_detail
