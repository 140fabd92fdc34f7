#pragma once
// The 64-bit checksum of sample sets and chunks: a word-at-a-time hash of 64-bit words (doubles as
// their IEEE-754 bit patterns, integers as two's complement), with four independent lanes so that
// a 1.6 MB sample set hashes in about 0.1 ms instead of the 1.8 ms a byte-wise FNV-1a took (it was
// a quarter of a Driver query's service overhead, hashed twice on each side).
//
// Word i goes to lane i mod 4: lane <- rotl(lane + word * K1, 31) * K2. For a fixed lane value
// this is a bijection of the word, and for a fixed word a bijection of the lane, so changing any
// one word (any flipped bit) always changes its lane and hence the result; the rotation carries
// high bits down, so differences in two words' top bits cannot cancel. The lanes, the word count
// and a final avalanche give the value. It detects corruption and mix-ups, not forgery.
//
// Part of the protocol (sample_chunk_t.set_checksum and chunk_checksum): changing it makes
// coordinators and workers of different builds refuse each other's sample sets.

#include <cstddef>
#include <cstdint>

namespace dempref::bus {

// Incremental checksum over 64-bit words; the value depends only on the sequence of words.
class Checksum64 {
 public:
  void AddUint64(uint64_t word);
  void AddInt64(int64_t word) { AddUint64(static_cast<uint64_t>(word)); }
  // Each double's bit pattern as one word.
  void AddDoubles(const double* values, std::size_t count);

  uint64_t value() const;

 private:
  uint64_t lanes_[4] = {0x9e3779b97f4a7c15ULL, 0xc2b2ae3d27d4eb4fULL, 0x165667b19e3779f9ULL,
                        0x27d4eb2f165667c5ULL};
  uint64_t words_ = 0;
};

// Checksum64 of count doubles (the sample_chunk_t::set_checksum of a row-major set).
uint64_t HashDoubles(const double* values, std::size_t count);

}  // namespace dempref::bus
