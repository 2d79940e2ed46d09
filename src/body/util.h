// Small helpers shared by the body sources (not part of the public API).
#pragma once
#include <cstdint>
#include <string>

namespace lcol::detail {

// SplitMix64 finaliser: a bijective 64-bit mix (Steele, Lea, Flood 2014).
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace lcol::detail
