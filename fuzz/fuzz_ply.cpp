// libFuzzer target: lcol::read_ply on arbitrary bytes (see fuzz_util.h for the contract).
// Built twice, as fuzz_ply_ascii and fuzz_ply_binary: the same reader, each run from its own
// corpus (fuzz/corpus/ply_ascii, fuzz/corpus/ply_binary) so that both bodies get explored.
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return lcol::fuzz::read_one(data, size, [](const std::string& p) { return lcol::read_ply(p); });
}
