#include "hub/tcpq_stream.hpp"

#include <arpa/inet.h>

#include <cstdio>
#include <cstring>
#include <utility>

namespace dempref::hub {
namespace {

uint32_t ReadU32(const uint8_t* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return ntohl(v);
}

std::string Hex(uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}

}  // namespace

void TcpqStream::Append(const uint8_t* data, std::size_t size) {
  // Drop what was read once it is most of the buffer, so the buffer holds about one message.
  if (begin_ > 0 && begin_ * 2 >= in_.size()) {
    in_.erase(in_.begin(), in_.begin() + static_cast<std::ptrdiff_t>(begin_));
    begin_ = 0;
  }
  in_.insert(in_.end(), data, data + size);
}

TcpqStream::Event TcpqStream::Fail(std::string reason, std::string detail) {
  broken_ = true;
  error_.kind = Kind::kError;
  error_.reason = std::move(reason);
  error_.detail = std::move(detail);
  return error_;
}

TcpqStream::Event TcpqStream::Next() {
  if (broken_) return error_;
  const uint8_t* p = in_.data() + begin_;
  const std::size_t have = in_.size() - begin_;
  Event e;
  if (!handshaken_) {
    if (have < 8) return e;
    const uint32_t magic = ReadU32(p);
    if (magic != kMagicClient) {
      return Fail("bad_magic", "first word " + Hex(magic) + ", expected " + Hex(kMagicClient));
    }
    // The version word is not checked: lcm_tcpq.c sends 0x0100 and nothing else exists.
    begin_ += 8;
    handshaken_ = true;
    e.kind = Kind::kHandshake;
    return e;
  }
  if (have < 8) return e;
  const uint32_t type = ReadU32(p);
  const uint32_t channel_len = ReadU32(p + 4);
  if (type != kMessagePublish && type != kMessageSubscribe && type != kMessageUnsubscribe) {
    return Fail("bad_type", "message type " + std::to_string(type) + " (1, 2 or 3 expected)");
  }
  if (channel_len > limits_.max_channel_bytes) {
    return Fail("channel_too_long", "channel of " + std::to_string(channel_len) +
                                        " bytes (at most " +
                                        std::to_string(limits_.max_channel_bytes) + ")");
  }
  if (have < 8 + std::size_t{channel_len}) return e;
  const std::string_view channel(reinterpret_cast<const char*>(p + 8), channel_len);
  if (type != kMessagePublish) {
    begin_ += 8 + std::size_t{channel_len};
    e.kind = type == kMessageSubscribe ? Kind::kSubscribe : Kind::kUnsubscribe;
    e.channel = channel;
    return e;
  }
  if (have < 12 + std::size_t{channel_len}) return e;
  const uint32_t data_len = ReadU32(p + 8 + channel_len);
  if (data_len > limits_.max_message_bytes) {
    return Fail("message_too_long", "message of " + std::to_string(data_len) + " bytes on " +
                                        std::string(channel) + " (at most " +
                                        std::to_string(limits_.max_message_bytes) + ")");
  }
  const std::size_t total = 12 + std::size_t{channel_len} + data_len;
  if (have < total) return e;
  begin_ += total;
  e.kind = Kind::kPublish;
  e.channel = channel;
  e.data = std::string_view(reinterpret_cast<const char*>(p + 12 + channel_len), data_len);
  return e;
}

}  // namespace dempref::hub
