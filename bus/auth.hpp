#pragma once
// Message authentication (docs/authentication.md): a deployment key, the MAC every message carries
// in its last fields (auth_sender, auth_counter, auth_mac: the last 48 bytes of its encoding) and
// the replay windows receivers keep per sender. The crypto is libsodium's: HMAC-SHA512-256
// (crypto_auth_hmacsha512256) and its constant-time comparison. The Bus uses all of it itself, so
// no caller signs or checks anything.

#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>

namespace dempref::bus {

// The environment variable that names the key file of a process given no --key-file
// (service/service_flags.hpp); the test fixtures set it once for every process they start.
inline constexpr char kKeyFileEnv[] = "DEMPREF_KEY_FILE";

inline constexpr int kAuthMacBytes = 32;
// auth_sender (8), auth_counter (8), auth_mac (32): the end of every dempref_lcm encoding.
inline constexpr int kAuthTrailerBytes = 16 + kAuthMacBytes;

// A deployment key: 32 random bytes. On disk: 64 hex digits and a newline, mode 0600.
class AuthKey {
 public:
  static constexpr std::size_t kBytes = 32;

  // A fresh random key (libsodium's randombytes).
  static AuthKey Generate();
  // Reads a key file. Throws std::runtime_error naming the path and the problem: missing or
  // unreadable, not a regular file, readable or writable by group or others (so a key another
  // user could have read is never used), or not 64 hex digits.
  static AuthKey ReadFile(const std::string& path);
  // Writes a fresh key to a new file with owner-only permissions (0600) and returns it. Throws
  // std::runtime_error when the file exists (a key is never overwritten) or cannot be written.
  static AuthKey WriteNewFile(const std::string& path);

  AuthKey(const AuthKey&) = default;
  AuthKey& operator=(const AuthKey&) = default;
  ~AuthKey();

  const uint8_t* data() const { return bytes_.data(); }

 private:
  AuthKey() = default;
  std::array<uint8_t, kBytes> bytes_{};
};

// What a receiver makes of a message's MAC. The names are the drop reasons the Bus counts.
enum class AuthVerdict {
  kAuthentic,
  kUnsigned,  // "unsigned": MAC all zero, the sender has no key (--insecure)
  kBadMac,    // "bad_mac": another key, altered bytes, or too short to carry a MAC
};
const char* ToString(AuthVerdict verdict);

// The authenticated fields of an encoded message (LCM writes integers big-endian).
struct AuthTrailer {
  int64_t sender = 0;
  int64_t counter = 0;
};
// nullopt when the message is shorter than the trailer.
std::optional<AuthTrailer> ReadAuthTrailer(const uint8_t* data, int size);

// Signs and checks encodings whose last kAuthTrailerBytes are the trailer. The MAC covers a
// version tag, the full channel name (a message does not carry over to another channel or
// prefix) and every byte before auth_mac, so sender and counter are covered too.
class MessageAuthenticator {
 public:
  explicit MessageAuthenticator(const AuthKey& key) : key_(key) {}

  // Writes sender, counter and the MAC into the trailer of data (size >= kAuthTrailerBytes).
  void Sign(const std::string& channel, int64_t sender, int64_t counter, uint8_t* data,
            int size) const;
  // The MAC of data[0, size - kAuthMacBytes) on channel, into mac.
  void Mac(const std::string& channel, const uint8_t* data, int size,
           uint8_t mac[kAuthMacBytes]) const;
  AuthVerdict Verify(const std::string& channel, const uint8_t* data, int size) const;

 private:
  AuthKey key_;
};

// Writes sender and counter into the trailer and zeroes the MAC (a bus without a key).
void WriteUnsignedTrailer(int64_t sender, int64_t counter, uint8_t* data, int size);

// One sender's counters: each is accepted once, and none more than kSize behind the newest
// (the sliding window of IPsec's anti-replay), so reordering within the window is harmless.
class ReplayWindow {
 public:
  static constexpr int64_t kSize = 64;
  // True when counter (>= 1) is new; it is then remembered.
  bool Accept(int64_t counter);
  int64_t newest() const { return newest_; }

 private:
  int64_t newest_ = 0;
  uint64_t seen_ = 0;  // bit k: newest_ - k was accepted
};

// The windows of every sender one subscription has accepted messages from. Only authentic
// messages reach it, so its size is the number of key holders heard; it still keeps at most
// max_senders, forgetting the one heard longest ago.
class ReplayGuard {
 public:
  explicit ReplayGuard(std::size_t max_senders = 1024) : max_senders_(max_senders) {}
  bool Accept(int64_t sender, int64_t counter);
  std::size_t senders() const { return windows_.size(); }
  // The newest counter accepted from sender (0 = none).
  int64_t Newest(int64_t sender) const;

 private:
  struct Entry {
    ReplayWindow window;
    uint64_t last_used = 0;
  };
  std::size_t max_senders_;
  uint64_t tick_ = 0;
  std::map<int64_t, Entry> windows_;
};

// A random non-zero sender id for a Bus.
int64_t NewSenderId();

}  // namespace dempref::bus
