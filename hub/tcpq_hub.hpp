#pragma once
// TcpqHub: a hub for LCM's tcpq transport (the protocol of LCM's Java lcm.lcm.TCPService, which
// lcm_tcpq.c speaks): clients connect, subscribe to channel patterns (regular expressions, whole
// name) and publish; every published message goes to every client with a matching subscription,
// the publisher included, in the order the hub read them.
//
// Why our own: TCPService writes each forwarded message as several small writes (every 32-bit
// field byte by byte on JDK 17) on sockets with Nagle's algorithm on, so every message waits for
// the client's delayed acknowledgement (~40 ms on Linux), and it relays on the publisher's thread
// with blocking writes, so one slow client stalls every publisher. This hub sets TCP_NODELAY,
// writes each message as one gathered write, queues per client (one copy of a message however
// many clients get it) and drops a client whose queue outgrows its bound instead of stalling.
//
// Bad input from a client (a wrong magic word, an unknown message type, a channel or payload
// longer than the limits, a pattern that is not a regular expression) closes that client or
// ignores the subscription, with a log line that names the client and what was wrong; the hub
// itself never stops on a client.
//
// Threads: construct, Serve()/PollOnce() on one thread; Stats() and RequestStop() from any.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

#include "hub/tcpq_stream.hpp"

namespace dempref::hub {

struct HubOptions {
  std::string host = "127.0.0.1";  // IPv4 address to listen on ("localhost" = 127.0.0.1)
  int port = 7700;                 // 0: any free port (port() says which)
  // Longest payload a client may publish; a longer one closes that client.
  std::size_t max_message_bytes = 64u << 20;
  // Longest channel name or subscription pattern.
  std::size_t max_channel_bytes = 1024;
  // Bytes queued for one client beyond which it is dropped (it does not read fast enough).
  std::size_t max_queued_bytes = 512u << 20;
  int max_clients = 4096;

  bool IsValid(std::string* why) const;
};

struct HubStats {
  int64_t clients_accepted = 0;
  int64_t clients_now = 0;
  int64_t subscriptions_now = 0;  // over all clients
  int64_t messages_received = 0;  // publishes read from clients
  int64_t bytes_received = 0;     // their payload bytes
  int64_t deliveries = 0;         // messages queued to a client (one publish, many deliveries)
  int64_t bytes_delivered = 0;    // payload bytes of those
  // Why clients were closed: "disconnected" (the client closed), "bad_magic", "bad_type",
  // "channel_too_long", "message_too_long", "slow_consumer", "socket_error", "too_many_clients".
  std::map<std::string, int64_t> closed;
  int64_t bad_patterns = 0;  // subscriptions ignored: not a regular expression
  std::string last_problem;
};

class TcpqHub {
 public:
  // Binds and listens; throws std::invalid_argument (bad options) or std::runtime_error (the
  // address cannot be bound), naming the address.
  explicit TcpqHub(HubOptions options);
  ~TcpqHub();
  TcpqHub(const TcpqHub&) = delete;
  TcpqHub& operator=(const TcpqHub&) = delete;

  int port() const { return port_; }
  const std::string& host() const { return options_.host; }

  // One round: waits up to timeout_ms for any socket, then accepts, reads, relays and writes what
  // is ready. Returns false once RequestStop() was called.
  bool PollOnce(int timeout_ms);
  // PollOnce until RequestStop() (from another thread or a signal handler's flag owner).
  void Serve();
  void RequestStop();

  HubStats Stats() const;

 private:
  struct Client;
  struct Frame;

  void Accept();
  void ReadFrom(Client& c);
  void Parse(Client& c);
  void Relay(const std::string& channel, std::string_view data);
  void Queue(Client& c, const std::shared_ptr<const Frame>& frame, std::size_t payload);
  void Flush(Client& c);
  void Close(Client& c, const std::string& reason, const std::string& detail);
  void Note(const std::string& problem);

  HubOptions options_;
  int listen_fd_ = -1;
  int wake_fd_[2] = {-1, -1};  // RequestStop() writes here to end a poll at once
  int port_ = 0;
  std::atomic<bool> stop_{false};
  std::vector<std::unique_ptr<Client>> clients_;
  mutable std::mutex stats_mutex_;
  HubStats stats_;
};

}  // namespace dempref::hub
