#pragma once
// 64-bit FNV-1a, the checksum of sample sets and chunks. Each step h <- (h ^ byte) * prime is a
// bijection of h, so changing any single byte (hence any flipped bit) always changes the hash.
// Doubles are hashed as their IEEE-754 bit patterns in little-endian byte order on every host.

#include <cstddef>
#include <cstdint>

namespace dempref::bus {

inline constexpr uint64_t kFnv1a64OffsetBasis = 0xcbf29ce484222325ULL;
inline constexpr uint64_t kFnv1a64Prime = 0x100000001b3ULL;

// Incremental FNV-1a 64.
class Fnv1a64 {
 public:
  // Hashes raw bytes in memory order.
  void AddBytes(const void* data, std::size_t size);
  // Hashes the 8 little-endian bytes of value.
  void AddUint64(uint64_t value);
  void AddInt64(int64_t value) { AddUint64(static_cast<uint64_t>(value)); }
  // Hashes each double's bit pattern as a little-endian uint64.
  void AddDoubles(const double* values, std::size_t count);

  uint64_t value() const { return hash_; }

 private:
  uint64_t hash_ = kFnv1a64OffsetBasis;
};

// FNV-1a 64 of count doubles (the sample_chunk_t::set_checksum of a row-major set).
uint64_t HashDoubles(const double* values, std::size_t count);

}  // namespace dempref::bus
