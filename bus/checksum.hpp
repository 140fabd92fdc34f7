#pragma once
// The 64-bit checksum of sample sets and chunks: XXH3-64 (xxHash >= 0.8, whose XXH3 output is
// frozen) over the values' IEEE-754 bit patterns as little-endian bytes, 8 per double. xxHash is
// a well-kept, well-tested library, and on a 50,000 x 4 sample set (1.6 MB) it took 0.055 ms
// against 0.083-0.086 ms for the four-lane word hash this project had before (both measured in
// one run on the project's 2-core VM). It detects corruption and mix-ups, not forgery.
//
// Part of the protocol (sample_chunk_t.set_checksum and chunk_checksum): changing it makes
// coordinators and workers of different builds refuse each other's sample sets.

#include <cstddef>
#include <cstdint>

namespace dempref::bus {

// XXH3-64 with `seed` of count 64-bit words (integers as two's complement).
uint64_t HashWords(const uint64_t* words, std::size_t count, uint64_t seed = 0);

// XXH3-64 with `seed` of count doubles' bit patterns (the sample_chunk_t::set_checksum of a
// row-major set, seed 0).
uint64_t HashDoubles(const double* values, std::size_t count, uint64_t seed = 0);

}  // namespace dempref::bus
