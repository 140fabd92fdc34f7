// TcpqStream: the client side of the tcpq protocol read out of bytes however they arrive.

#include "hub/tcpq_stream.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>

#include <string>
#include <vector>

namespace dempref::hub {
namespace {

std::string U32(uint32_t v) {
  const uint32_t n = htonl(v);
  return std::string(reinterpret_cast<const char*>(&n), 4);
}
std::string Handshake() { return U32(kMagicClient) + U32(kProtocolVersion); }
std::string Publish(const std::string& channel, const std::string& data) {
  return U32(kMessagePublish) + U32(channel.size()) + channel + U32(data.size()) + data;
}
std::string Subscribe(uint32_t type, const std::string& pattern) {
  return U32(type) + U32(pattern.size()) + pattern;
}

// Feeds `bytes` `piece` bytes at a time and writes down every item as "kind channel data".
std::vector<std::string> Items(const std::string& bytes, std::size_t piece,
                               TcpqStream::Limits limits = {}) {
  TcpqStream stream(limits);
  std::vector<std::string> items;
  for (std::size_t at = 0; at <= bytes.size(); at += piece) {
    const std::string part = bytes.substr(at, piece);
    stream.Append(reinterpret_cast<const uint8_t*>(part.data()), part.size());
    for (TcpqStream::Event e = stream.Next(); e.kind != TcpqStream::Kind::kNone;
         e = stream.Next()) {
      if (e.kind == TcpqStream::Kind::kError) {
        items.push_back("error " + e.reason + ": " + e.detail);
        return items;
      }
      items.push_back(std::to_string(static_cast<int>(e.kind)) + " " + std::string(e.channel) +
                      " " + std::string(e.data));
    }
  }
  return items;
}

TEST(TcpqStream, ReadsTheSameItemsWhicheverWayTheBytesArrive) {
  const std::string bytes = Handshake() + Subscribe(kMessageSubscribe, "FOO.*") +
                            Publish("FOOBAR", std::string(3000, 'x')) + Publish("E", "") +
                            Subscribe(kMessageUnsubscribe, "FOO.*");
  const std::vector<std::string> expected = {
      "1  ", "3 FOO.* ", "2 FOOBAR " + std::string(3000, 'x'), "2 E ", "4 FOO.* "};
  for (std::size_t piece : {std::size_t{1}, std::size_t{3}, std::size_t{7}, bytes.size()}) {
    EXPECT_EQ(Items(bytes, piece), expected) << "pieces of " << piece;
  }
}

TEST(TcpqStream, NamesWhatBreaksTheProtocolAndStaysBroken) {
  EXPECT_EQ(
      Items(U32(0xdeadbeef) + U32(1), 2),
      std::vector<std::string>{"error bad_magic: first word 0xdeadbeef, expected 0x287617fb"});
  EXPECT_EQ(
      Items(Handshake() + U32(7) + U32(0), 1),
      (std::vector<std::string>{"1  ", "error bad_type: message type 7 (1, 2 or 3 expected)"}));
  TcpqStream::Limits small{4, 10};
  EXPECT_EQ(
      Items(Handshake() + Publish("LONGER", "x"), 5, small),
      (std::vector<std::string>{"1  ", "error channel_too_long: channel of 6 bytes (at most 4)"}));
  EXPECT_EQ(Items(Handshake() + Publish("C", std::string(11, 'x')), 5, small),
            (std::vector<std::string>{
                "1  ", "error message_too_long: message of 11 bytes on C (at most 10)"}));
  // Refused as soon as the length is read, before the payload would be buffered.
  TcpqStream stream(small);
  const std::string head = Handshake() + U32(kMessagePublish) + U32(1) + "C" + U32(1u << 31);
  stream.Append(reinterpret_cast<const uint8_t*>(head.data()), head.size());
  EXPECT_EQ(stream.Next().kind, TcpqStream::Kind::kHandshake);
  EXPECT_EQ(stream.Next().reason, "message_too_long");
  EXPECT_EQ(stream.Next().reason, "message_too_long");
}

}  // namespace
}  // namespace dempref::hub
