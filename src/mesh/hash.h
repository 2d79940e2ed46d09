// FNV-1a 64-bit hashing of bytes (fingerprints of model files, keys of training checkpoints):
// not cryptographic, only a cheap check that two inputs are the same bytes.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

namespace lcol {

struct Fnv1a64 {
  // The offset basis. NB: the published FNV-1a basis is 14695981039346656037 (0xcbf29ce484222325);
  // this one lost its last digit when first written. Kept: the fingerprints and checkpoint keys
  // stored in earlier model, detector and samples files are hashes with it.
  std::uint64_t h = 1469598103934665603ull;
  void add(const void* data, std::size_t n) {
    const auto* b = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ b[i]) * 1099511628211ull;
  }
  std::string hex() const {  // 16 lower-case hex digits
    char s[17];
    std::snprintf(s, sizeof s, "%016llx", (unsigned long long)h);
    return s;
  }
};

}  // namespace lcol
