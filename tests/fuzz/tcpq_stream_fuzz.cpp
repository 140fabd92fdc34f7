// libFuzzer target: the bytes a client sends dempref-hub (hub/tcpq_stream.hpp), cut into pieces as
// sockets deliver them (the first byte seeds the cut points). Whatever the bytes and the cuts, the
// stream gives the same items, never reads past what it was given, and every item is consistent
// with the protocol and the limits.
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "hub/tcpq_stream.hpp"

namespace {

using dempref::hub::TcpqStream;

struct Item {
  TcpqStream::Kind kind;
  std::string channel, data, reason;
  bool operator==(const Item& o) const {
    return kind == o.kind && channel == o.channel && data == o.data && reason == o.reason;
  }
};

std::vector<Item> Read(const uint8_t* data, std::size_t size, unsigned cut_seed) {
  const TcpqStream::Limits limits{64, 4096};
  TcpqStream stream(limits);
  std::vector<Item> items;
  std::size_t at = 0;
  unsigned state = cut_seed | 1u;
  for (;;) {
    for (;;) {
      const TcpqStream::Event e = stream.Next();
      if (e.kind == TcpqStream::Kind::kNone) break;
      if (e.channel.size() > limits.max_channel_bytes) std::abort();
      if (e.data.size() > limits.max_message_bytes) std::abort();
      if (e.kind == TcpqStream::Kind::kError && e.reason.empty()) std::abort();
      items.push_back({e.kind, std::string(e.channel), std::string(e.data), e.reason});
      if (e.kind == TcpqStream::Kind::kError) {
        if (stream.Next().kind != TcpqStream::Kind::kError) std::abort();  // stays broken
        return items;
      }
    }
    if (at == size) return items;
    state = state * 1103515245u + 12345u;
    const std::size_t piece = cut_seed == 0 ? size - at : 1 + (state >> 16) % (size - at);
    stream.Append(data + at, piece);
    at += piece;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const std::vector<Item> whole = Read(data + 1, size - 1, 0);
  const std::vector<Item> pieces = Read(data + 1, size - 1, data[0]);
  if (!(whole == pieces)) std::abort();  // how the bytes arrive must not matter
  return 0;
}
