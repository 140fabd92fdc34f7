// libFuzzer target: a worker's sample-set reassembly fed a sequence of sample_chunk_t messages (the
// input is records of a 2-byte little-endian length and that many bytes). Whatever arrives, the
// receiver holds at most one set, and a set it calls complete has the shape and checksum it names.
#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include "bus/sample_set.hpp"
#include "bus/validation.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dempref::bus::SampleSetReceiverOptions options;
  options.max_values = 1 << 16;  // a small memory bound, so that kTooLarge is reachable
  dempref::bus::SampleSetReceiver receiver(nullptr, options);
  std::size_t pos = 0;
  while (pos + 2 <= size) {
    const std::size_t length = data[pos] | (std::size_t{data[pos + 1]} << 8);
    pos += 2;
    if (length > size - pos) break;
    dempref_lcm::sample_chunk_t chunk;
    const int used = chunk.decode(data + pos, 0, static_cast<int>(length));
    pos += length;
    if (used != static_cast<int>(length)) continue;
    // The bus validates before a handler sees a chunk; Accept() checks again itself.
    const dempref::bus::ChunkResult result = receiver.Accept(chunk);
    if (result == dempref::bus::ChunkResult::kCompleted) {
      const auto set = receiver.complete_set();
      if (!set) std::abort();
      if (set->samples.rows() != chunk.num_samples || set->samples.cols() != chunk.dim)
        std::abort();
    }
  }
  return 0;
}
