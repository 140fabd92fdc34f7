#include "bus/auth.hpp"

#include <fcntl.h>
#include <sodium.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>

namespace dempref::bus {
namespace {

// Names the MAC's construction, so a later change of it cannot verify against this one.
constexpr char kMacContext[] = "dempref-lcm-1";  // hashed with its NUL

void EnsureSodium() {
  static const int status = sodium_init();  // thread-safe, idempotent
  if (status < 0) throw std::runtime_error("libsodium could not initialise");
}

std::string Quoted(const std::string& path) { return "key file '" + path + "'"; }

std::runtime_error KeyError(const std::string& path, const std::string& what) {
  return std::runtime_error(Quoted(path) + " " + what);
}

// Closes a descriptor when it goes out of scope.
struct Fd {
  int fd;
  ~Fd() {
    if (fd >= 0) close(fd);
  }
};

void PutBigEndian(int64_t value, uint8_t* out) {
  const auto v = static_cast<uint64_t>(value);
  for (int i = 0; i < 8; ++i) out[i] = static_cast<uint8_t>(v >> (56 - 8 * i));
}

int64_t GetBigEndian(const uint8_t* in) {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | in[i];
  return static_cast<int64_t>(v);
}

}  // namespace

AuthKey::~AuthKey() { sodium_memzero(bytes_.data(), bytes_.size()); }

AuthKey AuthKey::Generate() {
  EnsureSodium();
  AuthKey key;
  static_assert(kBytes == crypto_auth_hmacsha512256_KEYBYTES, "key size");
  crypto_auth_hmacsha512256_keygen(key.bytes_.data());
  return key;
}

AuthKey AuthKey::ReadFile(const std::string& path) {
  EnsureSodium();
  Fd file{open(path.c_str(), O_RDONLY | O_CLOEXEC)};
  if (file.fd < 0) {
    throw KeyError(path, std::string("cannot be opened: ") + std::strerror(errno) +
                             " (make a key with `dempref keygen PATH`)");
  }
  struct stat st {};
  if (fstat(file.fd, &st) != 0) throw KeyError(path, "cannot be examined");
  if (!S_ISREG(st.st_mode)) throw KeyError(path, "is not a regular file");
  if ((st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    throw KeyError(path, std::string("can be read or written by others (mode ") + mode +
                             "): refusing a key that is not secret; make it owner-only (chmod "
                             "600) or write a new one with `dempref keygen`");
  }
  char text[256];
  const ssize_t n = read(file.fd, text, sizeof text);
  if (n < 0) throw KeyError(path, std::string("cannot be read: ") + std::strerror(errno));
  std::size_t length = static_cast<std::size_t>(n);
  while (length > 0 && (text[length - 1] == '\n' || text[length - 1] == '\r')) --length;
  AuthKey key;
  std::size_t decoded = 0;
  const char* end = nullptr;
  const bool hex_ok =
      length == 2 * kBytes &&
      sodium_hex2bin(key.bytes_.data(), kBytes, text, length, nullptr, &decoded, &end) == 0 &&
      decoded == kBytes && end == text + length;
  sodium_memzero(text, sizeof text);
  if (!hex_ok) {
    throw KeyError(path,
                   "does not hold a key: expected 64 hex digits and a newline, as "
                   "`dempref keygen` writes (" +
                       std::to_string(length) + " characters" +
                       (n == static_cast<ssize_t>(sizeof text) ? " or more" : "") + ")");
  }
  return key;
}

AuthKey AuthKey::WriteNewFile(const std::string& path) {
  AuthKey key = Generate();
  Fd file{open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600)};
  if (file.fd < 0) {
    if (errno == EEXIST) throw KeyError(path, "exists: a key is never overwritten");
    throw KeyError(path, std::string("cannot be created: ") + std::strerror(errno));
  }
  // The umask can only take bits away from 0600; make sure nothing else is left either.
  if (fchmod(file.fd, 0600) != 0) throw KeyError(path, "cannot be made owner-only");
  char hex[2 * kBytes + 1];
  sodium_bin2hex(hex, sizeof hex, key.bytes_.data(), kBytes);
  std::string line(hex, 2 * kBytes);
  line += '\n';
  sodium_memzero(hex, sizeof hex);
  const bool written =
      write(file.fd, line.data(), line.size()) == static_cast<ssize_t>(line.size()) &&
      fsync(file.fd) == 0;
  sodium_memzero(line.data(), line.size());
  if (!written) {
    unlink(path.c_str());
    throw KeyError(path, std::string("could not be written: ") + std::strerror(errno));
  }
  return key;
}

const char* ToString(AuthVerdict verdict) {
  switch (verdict) {
    case AuthVerdict::kAuthentic:
      return "authentic";
    case AuthVerdict::kUnsigned:
      return "unsigned";
    case AuthVerdict::kBadMac:
      return "bad_mac";
  }
  return "?";
}

std::optional<AuthTrailer> ReadAuthTrailer(const uint8_t* data, int size) {
  if (data == nullptr || size < kAuthTrailerBytes) return std::nullopt;
  const uint8_t* trailer = data + size - kAuthTrailerBytes;
  return AuthTrailer{GetBigEndian(trailer), GetBigEndian(trailer + 8)};
}

void MessageAuthenticator::Mac(const std::string& channel, const uint8_t* data, int size,
                               uint8_t mac[kAuthMacBytes]) const {
  static_assert(kAuthMacBytes == crypto_auth_hmacsha512256_BYTES, "MAC size");
  crypto_auth_hmacsha512256_state state;
  crypto_auth_hmacsha512256_init(&state, key_.data(), AuthKey::kBytes);
  crypto_auth_hmacsha512256_update(&state, reinterpret_cast<const unsigned char*>(kMacContext),
                                   sizeof kMacContext);
  crypto_auth_hmacsha512256_update(&state, reinterpret_cast<const unsigned char*>(channel.c_str()),
                                   channel.size() + 1);
  crypto_auth_hmacsha512256_update(&state, data,
                                   static_cast<unsigned long long>(size - kAuthMacBytes));
  crypto_auth_hmacsha512256_final(&state, mac);
  sodium_memzero(&state, sizeof state);
}

void MessageAuthenticator::Sign(const std::string& channel, int64_t sender, int64_t counter,
                                uint8_t* data, int size) const {
  if (size < kAuthTrailerBytes) throw std::invalid_argument("Sign: message shorter than its MAC");
  WriteUnsignedTrailer(sender, counter, data, size);
  Mac(channel, data, size, data + size - kAuthMacBytes);
}

AuthVerdict MessageAuthenticator::Verify(const std::string& channel, const uint8_t* data,
                                         int size) const {
  if (data == nullptr || size < kAuthTrailerBytes) return AuthVerdict::kBadMac;
  const uint8_t* carried = data + size - kAuthMacBytes;
  if (sodium_is_zero(carried, kAuthMacBytes) == 1) return AuthVerdict::kUnsigned;
  uint8_t expected[kAuthMacBytes];
  Mac(channel, data, size, expected);
  return crypto_verify_32(expected, carried) == 0 ? AuthVerdict::kAuthentic : AuthVerdict::kBadMac;
}

void WriteUnsignedTrailer(int64_t sender, int64_t counter, uint8_t* data, int size) {
  if (size < kAuthTrailerBytes) return;
  uint8_t* trailer = data + size - kAuthTrailerBytes;
  PutBigEndian(sender, trailer);
  PutBigEndian(counter, trailer + 8);
  std::memset(trailer + 16, 0, kAuthMacBytes);
}

bool ReplayWindow::Accept(int64_t counter) {
  if (counter < 1) return false;
  if (counter > newest_) {
    const int64_t shift = counter - newest_;
    seen_ = shift >= kSize ? 0 : seen_ << shift;
    seen_ |= 1;
    newest_ = counter;
    return true;
  }
  const int64_t behind = newest_ - counter;
  if (behind >= kSize) return false;
  const uint64_t bit = uint64_t{1} << behind;
  if ((seen_ & bit) != 0) return false;
  seen_ |= bit;
  return true;
}

bool ReplayGuard::Accept(int64_t sender, int64_t counter) {
  auto it = windows_.find(sender);
  if (it == windows_.end()) {
    if (counter < 1) return false;
    if (windows_.size() >= max_senders_) {
      auto oldest = windows_.begin();
      for (auto e = windows_.begin(); e != windows_.end(); ++e) {
        if (e->second.last_used < oldest->second.last_used) oldest = e;
      }
      windows_.erase(oldest);
    }
    it = windows_.emplace(sender, Entry{}).first;
  }
  if (!it->second.window.Accept(counter)) return false;
  it->second.last_used = ++tick_;
  return true;
}

int64_t ReplayGuard::Newest(int64_t sender) const {
  auto it = windows_.find(sender);
  return it == windows_.end() ? 0 : it->second.window.newest();
}

int64_t NewSenderId() {
  EnsureSodium();
  int64_t id = 0;
  while (id == 0) randombytes_buf(&id, sizeof id);
  return id;
}

}  // namespace dempref::bus
