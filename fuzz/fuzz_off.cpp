// libFuzzer target: lcol::read_off on arbitrary bytes (see fuzz_util.h for the contract).
#include "fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  return lcol::fuzz::read_one(data, size, [](const std::string& p) { return lcol::read_off(p); });
}
