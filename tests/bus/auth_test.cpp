// Message authentication: key files (owner-only, strict format), the MAC over an encoding, the
// replay windows, and the Bus over memq:// with a key: what it signs, and that it hands a handler
// nothing unsigned, signed with another key, altered, moved to another channel or replayed.

#include "bus/auth.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "../error_of.hpp"
#include "bus/bus.hpp"
#include "bus/sample_set.hpp"
#include "valid_messages.hpp"

namespace dempref::bus {
namespace {

using dempref::testing::ErrorOf;
using namespace dempref::bus::testing;

class KeyDir : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = "/tmp/dempref-auth-test.XXXXXX";
    ASSERT_NE(mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  void Write(const std::string& path, const std::string& text, mode_t mode) {
    std::ofstream(path, std::ios::trunc) << text;
    ASSERT_EQ(chmod(path.c_str(), mode), 0);
  }
  std::string dir_;
};

// The MAC a key gives one fixed message: two keys are the same exactly when these agree.
std::vector<uint8_t> Fingerprint(const AuthKey& key) {
  std::vector<uint8_t> message(64, 7);
  MessageAuthenticator(key).Sign("CHANNEL", 1, 1, message.data(), static_cast<int>(message.size()));
  return message;
}

TEST_F(KeyDir, KeygenWritesAnOwnerOnlyKeyThatReadsBackAndIsNeverOverwritten) {
  const std::string path = Path("session.key");
  const AuthKey written = AuthKey::WriteNewFile(path);
  struct stat st {};
  ASSERT_EQ(stat(path.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600U);
  EXPECT_EQ(std::filesystem::file_size(path), 65U);  // 64 hex digits and a newline
  EXPECT_EQ(Fingerprint(AuthKey::ReadFile(path)), Fingerprint(written));
  EXPECT_NE(Fingerprint(AuthKey::Generate()), Fingerprint(written));
  EXPECT_NE(ErrorOf([&] { AuthKey::WriteNewFile(path); }).find("exists"), std::string::npos);
  EXPECT_EQ(Fingerprint(AuthKey::ReadFile(path)), Fingerprint(written));  // still the same key
}

TEST_F(KeyDir, AKeyOthersCanReadIsRefusedNamingTheFileAndTheMode) {
  const std::string path = Path("open.key");
  AuthKey::WriteNewFile(path);
  for (mode_t mode : {0644, 0640, 0604, 0602, 0620}) {
    ASSERT_EQ(chmod(path.c_str(), mode), 0);
    const std::string error = ErrorOf([&] { AuthKey::ReadFile(path); });
    EXPECT_NE(error.find(path), std::string::npos) << error;
    EXPECT_NE(error.find("read or written by others"), std::string::npos) << error;
    EXPECT_NE(error.find("chmod 600"), std::string::npos) << error;
  }
  ASSERT_EQ(chmod(path.c_str(), 0400), 0);
  EXPECT_EQ(ErrorOf([&] { AuthKey::ReadFile(path); }), "");
}

TEST_F(KeyDir, MalformedMissingAndNonRegularKeyFilesAreClearErrors) {
  const std::string hex(64, 'a');
  Write(Path("short.key"), std::string(63, 'a') + "\n", 0600);
  Write(Path("long.key"), hex + "00\n", 0600);
  Write(Path("nothex.key"), std::string(63, 'a') + "g\n", 0600);
  Write(Path("spaces.key"), " " + hex + "\n", 0600);
  Write(Path("empty.key"), "", 0600);
  for (const char* name : {"short.key", "long.key", "nothex.key", "spaces.key", "empty.key"}) {
    const std::string error = ErrorOf([&] { AuthKey::ReadFile(Path(name)); });
    EXPECT_NE(error.find(Path(name)), std::string::npos) << error;
    EXPECT_NE(error.find("expected 64 hex digits"), std::string::npos) << error;
  }
  Write(Path("ok.key"), hex + "\n", 0600);
  EXPECT_EQ(ErrorOf([&] { AuthKey::ReadFile(Path("ok.key")); }), "");
  Write(Path("crlf.key"), hex + "\r\n", 0600);
  EXPECT_EQ(ErrorOf([&] { AuthKey::ReadFile(Path("crlf.key")); }), "");
  const std::string missing = ErrorOf([&] { AuthKey::ReadFile(Path("missing.key")); });
  EXPECT_NE(missing.find("cannot be opened"), std::string::npos) << missing;
  EXPECT_NE(missing.find("dempref keygen"), std::string::npos) << missing;
  ASSERT_EQ(chmod(dir_.c_str(), 0700), 0);
  EXPECT_NE(ErrorOf([&] { AuthKey::ReadFile(dir_); }).find("not a regular file"),
            std::string::npos);
}

TEST(MessageAuthenticator, AnyChangedByteAnotherChannelOrAnotherKeyFailsTheMac) {
  const AuthKey key = AuthKey::Generate();
  const MessageAuthenticator auth(key);
  std::vector<uint8_t> message(100);
  for (std::size_t i = 0; i < message.size(); ++i) message[i] = static_cast<uint8_t>(i * 31);
  const int size = static_cast<int>(message.size());
  auth.Sign("DEMPREF_ANSWER", 42, 9, message.data(), size);
  EXPECT_EQ(auth.Verify("DEMPREF_ANSWER", message.data(), size), AuthVerdict::kAuthentic);
  const auto trailer = ReadAuthTrailer(message.data(), size);
  ASSERT_TRUE(trailer.has_value());
  EXPECT_EQ(trailer->sender, 42);
  EXPECT_EQ(trailer->counter, 9);
  for (int i = 0; i < size; ++i) {
    auto altered = message;
    altered[static_cast<std::size_t>(i)] ^= 0x01;
    EXPECT_EQ(auth.Verify("DEMPREF_ANSWER", altered.data(), size), AuthVerdict::kBadMac)
        << "byte " << i;
  }
  EXPECT_EQ(auth.Verify("OTHER_ANSWER", message.data(), size), AuthVerdict::kBadMac);
  EXPECT_EQ(auth.Verify("DEMPREF_ANSWE", message.data(), size), AuthVerdict::kBadMac);
  EXPECT_EQ(
      MessageAuthenticator(AuthKey::Generate()).Verify("DEMPREF_ANSWER", message.data(), size),
      AuthVerdict::kBadMac);
  EXPECT_EQ(auth.Verify("DEMPREF_ANSWER", message.data(), kAuthTrailerBytes - 1),
            AuthVerdict::kBadMac);
  EXPECT_EQ(auth.Verify("DEMPREF_ANSWER", nullptr, 0), AuthVerdict::kBadMac);
  WriteUnsignedTrailer(42, 9, message.data(), size);
  EXPECT_EQ(auth.Verify("DEMPREF_ANSWER", message.data(), size), AuthVerdict::kUnsigned);
}

TEST(ReplayWindow, EachCounterOnceReorderingInsideTheWindowNothingOlder) {
  ReplayWindow w;
  EXPECT_FALSE(w.Accept(0));
  EXPECT_FALSE(w.Accept(-5));
  EXPECT_TRUE(w.Accept(1));
  EXPECT_FALSE(w.Accept(1));
  EXPECT_TRUE(w.Accept(5));  // 2..4 lost or late
  EXPECT_TRUE(w.Accept(3));  // late: accepted once
  EXPECT_FALSE(w.Accept(3));
  EXPECT_FALSE(w.Accept(5));
  EXPECT_TRUE(w.Accept(5 + ReplayWindow::kSize - 1));
  EXPECT_FALSE(w.Accept(5));  // kSize - 1 behind: inside the window, and seen
  EXPECT_TRUE(w.Accept(6));   // inside, never seen
  EXPECT_FALSE(w.Accept(4));  // kSize behind: too old
  EXPECT_TRUE(w.Accept(1000));
  EXPECT_FALSE(w.Accept(1000 - ReplayWindow::kSize));  // too old, even though never seen
  EXPECT_TRUE(w.Accept(1000 - ReplayWindow::kSize + 1));
  EXPECT_EQ(w.newest(), 1000);
}

TEST(ReplayGuard, SendersHaveWindowsOfTheirOwnAndTheirNumberIsBounded) {
  ReplayGuard guard(3);
  EXPECT_TRUE(guard.Accept(10, 1));
  EXPECT_TRUE(guard.Accept(20, 1));
  EXPECT_FALSE(guard.Accept(10, 1));
  EXPECT_TRUE(guard.Accept(10, 2));
  EXPECT_TRUE(guard.Accept(30, 7));
  EXPECT_EQ(guard.senders(), 3U);
  EXPECT_TRUE(guard.Accept(40, 1));  // forgets 20, heard longest ago
  EXPECT_EQ(guard.senders(), 3U);
  EXPECT_EQ(guard.Newest(20), 0);
  EXPECT_EQ(guard.Newest(10), 2);
  EXPECT_FALSE(guard.Accept(10, 2));
  EXPECT_FALSE(guard.Accept(50, 0));
}

BusOptions Memq(std::shared_ptr<const AuthKey> key) {
  BusOptions options;
  options.url = "memq://";
  options.key = std::move(key);
  return options;
}

template <class T>
std::vector<uint8_t> Encoded(T msg) {
  if constexpr (internal::HasSetLengths<T>::value) SetLengths(&msg);
  std::vector<uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  EXPECT_EQ(msg.encode(bytes.data(), 0, static_cast<int>(bytes.size())),
            static_cast<int>(bytes.size()));
  return bytes;
}

// Every message type ends with its auth fields, so the bus can sign any encoding in place.
template <class T>
void ExpectTrailerLast(T msg) {
  msg.auth_sender = 0x0102030405060708LL;
  msg.auth_counter = 77;
  for (int i = 0; i < kAuthMacBytes; ++i) msg.auth_mac[i] = static_cast<uint8_t>(200 + i);
  const auto bytes = Encoded(msg);
  const int size = static_cast<int>(bytes.size());
  const auto trailer = ReadAuthTrailer(bytes.data(), size);
  ASSERT_TRUE(trailer.has_value()) << T::getTypeName();
  EXPECT_EQ(trailer->sender, msg.auth_sender) << T::getTypeName();
  EXPECT_EQ(trailer->counter, 77) << T::getTypeName();
  EXPECT_EQ(bytes[bytes.size() - 1], 200 + kAuthMacBytes - 1) << T::getTypeName();
  EXPECT_EQ(bytes[bytes.size() - kAuthMacBytes], 200) << T::getTypeName();
}

TEST(BusAuthentication, EveryMessageTypeEndsWithItsAuthFields) {
  ExpectTrailerLast(ValidHeartbeat());
  ExpectTrailerLast(MakeSampleChunks(kSession, 0, 10, 4, std::vector<double>(40, 0.5))[0]);
  ExpectTrailerLast(ValidResend());
  ExpectTrailerLast(ValidQueryRequest());
  ExpectTrailerLast(ValidWorkRequest());
  ExpectTrailerLast(ValidWorkGrant());
  ExpectTrailerLast(ValidCandidate());
  ExpectTrailerLast(ValidQuery());
  ExpectTrailerLast(ValidAnswer());
  ExpectTrailerLast(ValidAnswerAck());
  ExpectTrailerLast(ValidSessionStatus());
}

// A keyed bus on memq:// that records the answers its handler gets, with their raw encodings.
struct KeyedBus {
  explicit KeyedBus(std::shared_ptr<const AuthKey> key) : bus(Memq(std::move(key))) {
    bus.Subscribe<dempref_lcm::answer_t>([this](const dempref_lcm::answer_t& m) {
      got.push_back(m);
      raw.push_back(Encoded(m));
    });
  }
  int64_t Drops(const char* reason) const {
    const auto c = bus.Counters(kAnswerChannel);
    auto it = c.drops.find(reason);
    return it == c.drops.end() ? 0 : it->second;
  }
  Bus bus;
  std::vector<dempref_lcm::answer_t> got;
  std::vector<std::vector<uint8_t>> raw;
};

TEST(BusAuthentication, SignedMessagesArriveWithSenderAndGrowingCounters) {
  KeyedBus k(std::make_shared<const AuthKey>(AuthKey::Generate()));
  EXPECT_TRUE(k.bus.authenticated());
  k.bus.Publish(ValidAnswer());
  k.bus.Publish(ValidHeartbeat());  // counters are per bus, over every channel
  k.bus.Publish(ValidAnswer());
  k.bus.HandleFor(0);
  ASSERT_EQ(k.got.size(), 2U);
  EXPECT_EQ(k.got[0].auth_sender, k.bus.sender_id());
  EXPECT_EQ(k.got[0].auth_counter, 1);
  EXPECT_EQ(k.got[1].auth_counter, 3);
  const auto c = k.bus.Counters(kAnswerChannel);
  EXPECT_EQ(c.unauthenticated, 0);
  EXPECT_EQ(c.authenticated_senders, 1);
  EXPECT_EQ(c.handled, 2);
}

TEST(BusAuthentication, ReplaysUnsignedOtherKeysAlteredAndMovedMessagesAreDroppedAndCounted) {
  auto key = std::make_shared<const AuthKey>(AuthKey::Generate());
  KeyedBus k(key);
  k.bus.Publish(ValidAnswer());
  k.bus.Publish(ValidAnswer());
  k.bus.HandleFor(0);
  ASSERT_EQ(k.got.size(), 2U);
  const auto first = k.raw[0];
  const auto second = k.raw[1];
  const int size = static_cast<int>(first.size());

  // Byte-identical replays of real messages, newest and older.
  k.bus.PublishRaw(kAnswerChannel, second.data(), size);
  k.bus.PublishRaw(kAnswerChannel, first.data(), size);
  // Unsigned (a bus without a key), and signed with another key (a bus with the wrong one).
  auto plain = first;
  WriteUnsignedTrailer(99, 1000, plain.data(), size);
  k.bus.PublishRaw(kAnswerChannel, plain.data(), size);
  auto other = first;
  MessageAuthenticator(AuthKey::Generate())
      .Sign(k.bus.Channel(kAnswerChannel), 99, 1000, other.data(), size);
  k.bus.PublishRaw(kAnswerChannel, other.data(), size);
  // A real message with one field changed (the query id), and one moved from another channel.
  auto altered = first;
  altered[28] ^= 0x01;
  k.bus.PublishRaw(kAnswerChannel, altered.data(), size);
  auto moved = first;
  MessageAuthenticator(*key).Sign(k.bus.Channel("OTHER"), k.bus.sender_id(), 1000, moved.data(),
                                  size);
  k.bus.PublishRaw(kAnswerChannel, moved.data(), size);
  // Too short to carry a MAC at all.
  k.bus.PublishRaw(kAnswerChannel, first.data(), 10);
  k.bus.HandleFor(0);

  EXPECT_EQ(k.got.size(), 2U);  // nothing more reached the handler
  EXPECT_EQ(k.Drops("replay"), 2);
  EXPECT_EQ(k.Drops("unsigned"), 1);
  EXPECT_EQ(k.Drops("bad_mac"), 4);
  const auto c = k.bus.Counters(kAnswerChannel);
  EXPECT_EQ(c.unauthenticated, 7);
  EXPECT_EQ(c.decode_failures, 0);  // dropped before decoding
  EXPECT_EQ(c.received, 9);
  EXPECT_EQ(c.authenticated_senders, 1);

  // The next real message still gets through.
  k.bus.Publish(ValidAnswer());
  k.bus.HandleFor(0);
  EXPECT_EQ(k.got.size(), 3U);
}

TEST(BusAuthentication, PublishRawSignedSignsHostileBytesSoTheDecoderSeesThem) {
  KeyedBus k(std::make_shared<const AuthKey>(AuthKey::Generate()));
  std::vector<uint8_t> garbage(200, 0x5a);
  k.bus.PublishRawSigned(kAnswerChannel, garbage.data(), static_cast<int>(garbage.size()));
  k.bus.HandleFor(0);
  const auto c = k.bus.Counters(kAnswerChannel);
  EXPECT_EQ(c.unauthenticated, 0);
  EXPECT_EQ(c.decode_failures, 1);
  EXPECT_EQ(garbage[199], 0x5a);  // the caller's buffer is left alone
}

TEST(BusAuthentication, ABusWithoutAKeyBelievesEverythingAndSendsZeroMacs) {
  KeyedBus plain(nullptr);
  EXPECT_FALSE(plain.bus.authenticated());
  plain.bus.Publish(ValidAnswer());
  plain.bus.HandleFor(0);
  ASSERT_EQ(plain.got.size(), 1U);
  EXPECT_EQ(plain.got[0].auth_sender, plain.bus.sender_id());
  EXPECT_EQ(plain.got[0].auth_counter, 1);
  for (uint8_t b : plain.got[0].auth_mac) EXPECT_EQ(b, 0);
  const auto bytes = plain.raw[0];
  plain.bus.PublishRaw(kAnswerChannel, bytes.data(), static_cast<int>(bytes.size()));
  plain.bus.HandleFor(0);
  EXPECT_EQ(plain.got.size(), 2U);  // a replay too: nothing is checked
}

}  // namespace
}  // namespace dempref::bus
