#include "bus/checksum.hpp"

// Header-only mode: XXH3 inlined and compiled with this build's flags took 0.055 ms per 1.6 MB
// sample set here, Debian's libxxhash.so 0.098 ms.
#define XXH_INLINE_ALL
#include <xxhash.h>

#if XXH_VERSION_NUMBER < 800
#error "the sample-set checksum needs xxHash 0.8 or newer (XXH3's output is frozen from 0.8.0)"
#endif

// The checksum is defined on little-endian bytes; a big-endian port must swap them first.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "bus/checksum.cpp hashes the in-memory bytes of words and doubles: little-endian "
              "only");

namespace dempref::bus {

uint64_t HashWords(const uint64_t* words, std::size_t count, uint64_t seed) {
  return XXH3_64bits_withSeed(words, count * sizeof(uint64_t), seed);
}

uint64_t HashDoubles(const double* values, std::size_t count, uint64_t seed) {
  static_assert(sizeof(double) == sizeof(uint64_t), "a double is one 64-bit word");
  return XXH3_64bits_withSeed(values, count * sizeof(double), seed);
}

}  // namespace dempref::bus
