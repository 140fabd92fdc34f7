#include "hub/tcpq_hub.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <deque>
#include <regex>
#include <stdexcept>
#include <unordered_map>
#include <utility>

namespace dempref::hub {

namespace {

constexpr std::size_t kReadChunk = 64 * 1024;
// Per client and round, so that one fast publisher cannot starve the others' reads.
constexpr std::size_t kReadBudget = 4u << 20;
constexpr int kMaxIov = 64;

void AppendU32(std::string* s, uint32_t v) {
  const uint32_t n = htonl(v);
  s->append(reinterpret_cast<const char*>(&n), 4);
}

bool SetNonBlocking(int fd) {
  const int flags = fcntl(fd, F_GETFL, 0);
  return flags >= 0 && fcntl(fd, F_SETFL, flags | O_NONBLOCK) == 0;
}

}  // namespace

bool HubOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& what) {
    if (why) *why = what;
    return false;
  };
  in_addr addr{};
  if (host != "localhost" && inet_pton(AF_INET, host.c_str(), &addr) != 1) {
    return fail("host '" + host + "' is not an IPv4 address");
  }
  if (port < 0 || port > 65535) return fail("port " + std::to_string(port) + " is not 0..65535");
  if (max_message_bytes < 1) return fail("max_message_bytes must be >= 1");
  if (max_channel_bytes < 1) return fail("max_channel_bytes must be >= 1");
  if (max_queued_bytes < max_message_bytes) {
    return fail("max_queued_bytes must be >= max_message_bytes");
  }
  if (max_clients < 1) return fail("max_clients must be >= 1");
  return true;
}

// One message as clients receive it: type, channel length, channel, payload length, payload.
struct TcpqHub::Frame {
  std::string bytes;
};

struct TcpqHub::Client {
  explicit Client(TcpqStream::Limits limits) : stream(limits) {}
  int fd = -1;
  std::string name;  // "address:port" for log lines
  bool handshaken = false;
  bool closed = false;
  TcpqStream stream;  // what the client sent, read as it comes
  struct Pattern {
    std::string text;
    std::regex regex;
  };
  std::vector<Pattern> patterns;
  std::unordered_map<std::string, bool> matches;  // channel -> any pattern matches (cache)
  std::deque<std::pair<std::shared_ptr<const Frame>, std::size_t>> out;  // frame, bytes sent
  std::size_t queued = 0;

  bool Wants(const std::string& channel) {
    auto it = matches.find(channel);
    if (it != matches.end()) return it->second;
    bool any = false;
    for (const Pattern& p : patterns) {
      if (std::regex_match(channel, p.regex)) {
        any = true;
        break;
      }
    }
    matches.emplace(channel, any);
    return any;
  }
};

TcpqHub::TcpqHub(HubOptions options) : options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("TcpqHub: " + why);
  const std::string where = options_.host + ":" + std::to_string(options_.port);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(static_cast<uint16_t>(options_.port));
  inet_pton(AF_INET, options_.host == "localhost" ? "127.0.0.1" : options_.host.c_str(),
            &sa.sin_addr);
  listen_fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) throw std::runtime_error("TcpqHub: socket: " + std::string(strerror(errno)));
  const int one = 1;
  setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (bind(listen_fd_, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0 ||
      listen(listen_fd_, 128) != 0 || !SetNonBlocking(listen_fd_)) {
    const std::string error = strerror(errno);
    close(listen_fd_);
    throw std::runtime_error("TcpqHub: cannot listen on " + where + ": " + error);
  }
  socklen_t len = sizeof sa;
  getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&sa), &len);
  port_ = ntohs(sa.sin_port);
  if (pipe2(wake_fd_, O_CLOEXEC | O_NONBLOCK) != 0) {
    close(listen_fd_);
    throw std::runtime_error("TcpqHub: pipe: " + std::string(strerror(errno)));
  }
}

TcpqHub::~TcpqHub() {
  for (auto& c : clients_) {
    if (c->fd >= 0) close(c->fd);
  }
  if (listen_fd_ >= 0) close(listen_fd_);
  for (int fd : wake_fd_) {
    if (fd >= 0) close(fd);
  }
}

void TcpqHub::RequestStop() {
  stop_ = true;
  const char byte = 1;
  [[maybe_unused]] ssize_t n = write(wake_fd_[1], &byte, 1);
}

HubStats TcpqHub::Stats() const {
  std::lock_guard<std::mutex> lock(stats_mutex_);
  return stats_;
}

void TcpqHub::Note(const std::string& problem) {
  spdlog::warn("hub: {}", problem);
  std::lock_guard<std::mutex> lock(stats_mutex_);
  stats_.last_problem = problem;
}

void TcpqHub::Serve() {
  while (PollOnce(1000)) {
  }
}

bool TcpqHub::PollOnce(int timeout_ms) {
  if (stop_) return false;
  std::vector<pollfd> fds;
  fds.reserve(clients_.size() + 2);
  fds.push_back({listen_fd_, POLLIN, 0});
  fds.push_back({wake_fd_[0], POLLIN, 0});
  for (auto& c : clients_) {
    fds.push_back({c->fd, static_cast<short>(POLLIN | (c->out.empty() ? 0 : POLLOUT)), 0});
  }
  const int ready = poll(fds.data(), fds.size(), timeout_ms);
  if (ready < 0) {
    if (errno == EINTR) return !stop_;
    throw std::runtime_error("TcpqHub: poll: " + std::string(strerror(errno)));
  }
  if (stop_) return false;
  // Clients first (their fds[i + 2] match clients_[i]); accepting appends to clients_ after.
  const std::size_t polled = clients_.size();
  for (std::size_t i = 0; i < polled; ++i) {
    Client& c = *clients_[i];
    const short revents = fds[i + 2].revents;
    if (c.closed || revents == 0) continue;
    if (revents & (POLLIN | POLLHUP | POLLERR)) ReadFrom(c);
    if (!c.closed && (revents & POLLOUT)) Flush(c);
  }
  if (fds[0].revents & POLLIN) Accept();
  const std::size_t before = clients_.size();
  clients_.erase(std::remove_if(clients_.begin(), clients_.end(),
                                [](const std::unique_ptr<Client>& c) { return c->closed; }),
                 clients_.end());
  if (clients_.size() != before) {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    stats_.clients_now = static_cast<int64_t>(clients_.size());
  }
  return !stop_;
}

void TcpqHub::Accept() {
  for (;;) {
    sockaddr_in peer{};
    socklen_t len = sizeof peer;
    const int fd =
        accept4(listen_fd_, reinterpret_cast<sockaddr*>(&peer), &len, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
        Note("accept: " + std::string(strerror(errno)));
      }
      return;
    }
    char address[INET_ADDRSTRLEN] = "?";
    inet_ntop(AF_INET, &peer.sin_addr, address, sizeof address);
    auto c = std::make_unique<Client>(
        TcpqStream::Limits{options_.max_channel_bytes, options_.max_message_bytes});
    c->fd = fd;
    c->name = std::string(address) + ":" + std::to_string(ntohs(peer.sin_port));
    const int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    if (static_cast<int>(clients_.size()) >= options_.max_clients) {
      Close(*c, "too_many_clients", std::to_string(options_.max_clients) + " connected already");
      continue;
    }
    spdlog::info("hub: client {} connected", c->name);
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.clients_accepted;
    clients_.push_back(std::move(c));
    stats_.clients_now = static_cast<int64_t>(clients_.size());
  }
}

void TcpqHub::ReadFrom(Client& c) {
  std::size_t budget = kReadBudget;
  uint8_t buffer[kReadChunk];
  while (budget > 0 && !c.closed) {
    const ssize_t n = recv(c.fd, buffer, sizeof buffer, 0);
    if (n == 0) {
      Close(c, "disconnected", "");
      return;
    }
    if (n < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) break;
      if (errno == EINTR) continue;
      Close(c, "socket_error", strerror(errno));
      return;
    }
    budget -= std::min<std::size_t>(budget, static_cast<std::size_t>(n));
    c.stream.Append(buffer, static_cast<std::size_t>(n));
    Parse(c);
  }
}

void TcpqHub::Parse(Client& c) {
  while (!c.closed) {
    const TcpqStream::Event e = c.stream.Next();
    switch (e.kind) {
      case TcpqStream::Kind::kNone:
        return;
      case TcpqStream::Kind::kError:
        Close(c, e.reason, e.detail);
        return;
      case TcpqStream::Kind::kHandshake: {
        std::string reply;
        AppendU32(&reply, kMagicServer);
        AppendU32(&reply, kProtocolVersion);
        c.handshaken = true;
        Queue(c, std::make_shared<const Frame>(Frame{std::move(reply)}), 0);
        break;
      }
      case TcpqStream::Kind::kPublish: {
        {
          std::lock_guard<std::mutex> lock(stats_mutex_);
          ++stats_.messages_received;
          stats_.bytes_received += static_cast<int64_t>(e.data.size());
        }
        Relay(std::string(e.channel), e.data);
        break;
      }
      case TcpqStream::Kind::kSubscribe:
        try {
          c.patterns.push_back(
              {std::string(e.channel), std::regex(std::string(e.channel), std::regex::ECMAScript)});
          c.matches.clear();
          std::lock_guard<std::mutex> lock(stats_mutex_);
          ++stats_.subscriptions_now;
        } catch (const std::regex_error& error) {
          Note("client " + c.name + ": subscription '" + std::string(e.channel) +
               "' ignored: not a regular expression (" + error.what() + ")");
          std::lock_guard<std::mutex> lock(stats_mutex_);
          ++stats_.bad_patterns;
        }
        break;
      case TcpqStream::Kind::kUnsubscribe: {
        auto it = std::find_if(c.patterns.begin(), c.patterns.end(),
                               [&](const Client::Pattern& x) { return x.text == e.channel; });
        if (it != c.patterns.end()) {
          c.patterns.erase(it);
          c.matches.clear();
          std::lock_guard<std::mutex> lock(stats_mutex_);
          --stats_.subscriptions_now;
        }
        break;
      }
    }
  }
}

void TcpqHub::Relay(const std::string& channel, std::string_view data) {
  std::shared_ptr<Frame> frame;
  for (auto& target : clients_) {
    Client& t = *target;
    if (t.closed || !t.handshaken || !t.Wants(channel)) continue;
    if (!frame) {
      frame = std::make_shared<Frame>();
      frame->bytes.reserve(12 + channel.size() + data.size());
      AppendU32(&frame->bytes, kMessagePublish);
      AppendU32(&frame->bytes, static_cast<uint32_t>(channel.size()));
      frame->bytes.append(channel);
      AppendU32(&frame->bytes, static_cast<uint32_t>(data.size()));
      frame->bytes.append(data);
    }
    Queue(t, frame, data.size());
  }
}

void TcpqHub::Queue(Client& c, const std::shared_ptr<const Frame>& frame, std::size_t payload) {
  if (c.queued + frame->bytes.size() > options_.max_queued_bytes) {
    Close(c, "slow_consumer",
          std::to_string(c.queued) + " bytes queued (at most " +
              std::to_string(options_.max_queued_bytes) + ")");
    return;
  }
  c.out.emplace_back(frame, 0);
  c.queued += frame->bytes.size();
  if (payload > 0) {
    std::lock_guard<std::mutex> lock(stats_mutex_);
    ++stats_.deliveries;
    stats_.bytes_delivered += static_cast<int64_t>(payload);
  }
  if (c.out.size() == 1) Flush(c);  // nothing was waiting: try at once
}

void TcpqHub::Flush(Client& c) {
  while (!c.out.empty() && !c.closed) {
    iovec iov[kMaxIov];
    int n = 0;
    for (auto it = c.out.begin(); it != c.out.end() && n < kMaxIov; ++it, ++n) {
      iov[n].iov_base = const_cast<char*>(it->first->bytes.data() + it->second);
      iov[n].iov_len = it->first->bytes.size() - it->second;
    }
    msghdr msg{};
    msg.msg_iov = iov;
    msg.msg_iovlen = static_cast<std::size_t>(n);
    ssize_t sent = sendmsg(c.fd, &msg, MSG_NOSIGNAL);
    if (sent < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK) return;  // POLLOUT next round
      if (errno == EINTR) continue;
      Close(c, errno == EPIPE || errno == ECONNRESET ? "disconnected" : "socket_error",
            strerror(errno));
      return;
    }
    c.queued -= static_cast<std::size_t>(sent);
    while (sent > 0) {
      auto& [frame, done] = c.out.front();
      const std::size_t left = frame->bytes.size() - done;
      if (static_cast<std::size_t>(sent) >= left) {
        sent -= static_cast<ssize_t>(left);
        c.out.pop_front();
      } else {
        done += static_cast<std::size_t>(sent);
        sent = 0;
      }
    }
  }
}

void TcpqHub::Close(Client& c, const std::string& reason, const std::string& detail) {
  if (c.closed) return;
  c.closed = true;
  if (c.fd >= 0) close(c.fd);
  c.fd = -1;
  c.out.clear();
  c.queued = 0;
  if (reason == "disconnected") {
    spdlog::info("hub: client {} disconnected", c.name);
  } else {
    Note("client " + c.name + " closed (" + reason + "): " + detail);
  }
  std::lock_guard<std::mutex> lock(stats_mutex_);
  ++stats_.closed[reason];
  stats_.subscriptions_now -= static_cast<int64_t>(c.patterns.size());
  c.patterns.clear();
}

}  // namespace dempref::hub
