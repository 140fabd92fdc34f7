#pragma once
// TcpqStream: reads what one client sends a tcpq hub (lcm_tcpq.c's side of the protocol) out of the
// bytes as they arrive: the handshake (magic word, version), then publish (type 1, channel length,
// channel, payload length, payload), subscribe (2, channel length, pattern) and unsubscribe (3,
// the same). Pure (no sockets), so that the fuzz target feeds it directly.

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

namespace dempref::hub {

// The tcpq protocol's constants (lcm_tcpq.c).
inline constexpr uint32_t kMagicServer = 0x287617fa;
inline constexpr uint32_t kMagicClient = 0x287617fb;
inline constexpr uint32_t kProtocolVersion = 0x0100;
inline constexpr uint32_t kMessagePublish = 1;
inline constexpr uint32_t kMessageSubscribe = 2;
inline constexpr uint32_t kMessageUnsubscribe = 3;

class TcpqStream {
 public:
  struct Limits {
    std::size_t max_channel_bytes = 1024;
    std::size_t max_message_bytes = 64u << 20;
  };
  enum class Kind { kNone, kHandshake, kPublish, kSubscribe, kUnsubscribe, kError };
  struct Event {
    Kind kind = Kind::kNone;
    std::string_view channel;  // publish, subscribe, unsubscribe
    std::string_view data;     // publish: the payload
    // kError: "bad_magic", "bad_type", "channel_too_long" or "message_too_long", and what it was.
    std::string reason;
    std::string detail;
  };

  explicit TcpqStream(Limits limits) : limits_(limits) {}

  void Append(const uint8_t* data, std::size_t size);
  // The next complete item, or kNone when more bytes are needed. After kError the stream is
  // broken: every further call gives the same error. channel and data stay valid until the next
  // Append().
  Event Next();
  std::size_t buffered() const { return in_.size() - begin_; }

 private:
  Event Fail(std::string reason, std::string detail);

  Limits limits_;
  bool handshaken_ = false;
  bool broken_ = false;
  Event error_;
  std::vector<uint8_t> in_;
  std::size_t begin_ = 0;
};

}  // namespace dempref::hub
