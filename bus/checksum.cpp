#include "bus/checksum.hpp"

#include <cstring>

namespace dempref::bus {

void Fnv1a64::AddBytes(const void* data, std::size_t size) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  uint64_t h = hash_;
  for (std::size_t i = 0; i < size; ++i) {
    h ^= bytes[i];
    h *= kFnv1a64Prime;
  }
  hash_ = h;
}

void Fnv1a64::AddUint64(uint64_t value) {
  uint64_t h = hash_;
  // Explicit little-endian order so big-endian hosts agree with x86.
  for (int shift = 0; shift < 64; shift += 8) {
    h ^= (value >> shift) & 0xffU;
    h *= kFnv1a64Prime;
  }
  hash_ = h;
}

void Fnv1a64::AddDoubles(const double* values, std::size_t count) {
  for (std::size_t i = 0; i < count; ++i) {
    uint64_t bits;
    std::memcpy(&bits, &values[i], sizeof bits);
    AddUint64(bits);
  }
}

uint64_t HashDoubles(const double* values, std::size_t count) {
  Fnv1a64 hash;
  hash.AddDoubles(values, count);
  return hash.value();
}

}  // namespace dempref::bus
