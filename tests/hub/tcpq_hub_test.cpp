// TcpqHub against LCM's own tcpq client (lcm_tcpq.c, through the C API) and against raw sockets
// that break the protocol. Every wait is for an event (a message, a counter) with a generous
// deadline.

#include "hub/tcpq_hub.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <lcm/lcm.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <functional>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <utility>
#include <vector>

namespace dempref::hub {
namespace {

using Clock = std::chrono::steady_clock;
constexpr auto kDeadline = std::chrono::seconds(30);

// The hub serving on its own thread, on a free port of 127.0.0.1.
class RunningHub {
 public:
  explicit RunningHub(HubOptions options = {})
      : hub_([&] {
          options.port = 0;
          return options;
        }()),
        thread_([this] { hub_.Serve(); }) {}
  ~RunningHub() {
    hub_.RequestStop();
    thread_.join();
  }
  std::string url() const { return "tcpq://127.0.0.1:" + std::to_string(hub_.port()); }
  int port() const { return hub_.port(); }
  HubStats Stats() const { return hub_.Stats(); }

 private:
  TcpqHub hub_;
  std::thread thread_;
};

// Waits until pred() holds, pumping `pump` in between (nothing: 1 ms pauses); false at the
// deadline.
bool WaitFor(const std::function<bool()>& pred, const std::function<void()>& pump = {}) {
  const auto end = Clock::now() + kDeadline;
  while (!pred()) {
    if (Clock::now() > end) return false;
    if (pump) {
      pump();
    } else {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }
  return true;
}

// One LCM tcpq client and what it received, in order.
class Client {
 public:
  explicit Client(const std::string& url) : lcm_(lcm_create(url.c_str())) {
    if (lcm_ == nullptr) throw std::runtime_error("lcm_create(" + url + ") failed");
  }
  ~Client() { lcm_destroy(lcm_); }
  lcm_subscription_t* Subscribe(const std::string& pattern) {
    return lcm_subscribe(lcm_, pattern.c_str(), &Client::OnMessage, this);
  }
  void Unsubscribe(lcm_subscription_t* s) { lcm_unsubscribe(lcm_, s); }
  void Publish(const std::string& channel, const std::string& data) {
    ASSERT_EQ(lcm_publish(lcm_, channel.c_str(), data.data(), static_cast<unsigned>(data.size())),
              0);
  }
  void Pump() { lcm_handle_timeout(lcm_, 10); }
  bool Has(const std::string& channel, const std::string& data) const {
    for (const auto& [c, d] : got) {
      if (c == channel && d == data) return true;
    }
    return false;
  }
  std::vector<std::pair<std::string, std::string>> got;

 private:
  static void OnMessage(const lcm_recv_buf_t* rbuf, const char* channel, void* user) {
    static_cast<Client*>(user)->got.emplace_back(
        channel, std::string(static_cast<const char*>(rbuf->data), rbuf->data_size));
  }
  lcm_t* lcm_;
};

void PumpAll(std::initializer_list<Client*> clients) {
  for (Client* c : clients) c->Pump();
}

// A raw TCP connection to the hub, for what LCM's client never sends.
class RawSocket {
 public:
  explicit RawSocket(int port) : fd_(socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in sa{};
    sa.sin_family = AF_INET;
    sa.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &sa.sin_addr);
    if (connect(fd_, reinterpret_cast<sockaddr*>(&sa), sizeof sa) != 0) {
      throw std::runtime_error("connect failed");
    }
  }
  ~RawSocket() { Close(); }
  void Close() {
    if (fd_ >= 0) close(fd_);
    fd_ = -1;
  }
  RawSocket& U32(uint32_t v) {
    const uint32_t n = htonl(v);
    return Bytes(std::string(reinterpret_cast<const char*>(&n), 4));
  }
  RawSocket& Bytes(const std::string& s) {
    EXPECT_EQ(send(fd_, s.data(), s.size(), MSG_NOSIGNAL), static_cast<ssize_t>(s.size()));
    return *this;
  }
  RawSocket& Handshake() {
    U32(kMagicClient).U32(kProtocolVersion);
    uint32_t reply[2];
    EXPECT_EQ(recv(fd_, reply, sizeof reply, MSG_WAITALL), static_cast<ssize_t>(sizeof reply));
    EXPECT_EQ(ntohl(reply[0]), kMagicServer);
    EXPECT_EQ(ntohl(reply[1]), kProtocolVersion);
    return *this;
  }
  RawSocket& Subscribe(const std::string& pattern) {
    return U32(kMessageSubscribe).U32(static_cast<uint32_t>(pattern.size())).Bytes(pattern);
  }

 private:
  int fd_;
};

std::string RandomBytes(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::string s(n, '\0');
  for (char& c : s) c = static_cast<char>(rng());
  return s;
}

TEST(TcpqHub, RelaysEachMessageToTheMatchingSubscriptionsOnlyThePublisherIncluded) {
  RunningHub hub;
  Client a(hub.url()), b(hub.url()), publisher(hub.url());
  a.Subscribe("FOO");
  a.Subscribe("END");
  b.Subscribe("BAR.*");  // a pattern: the whole name must match
  b.Subscribe("END");
  publisher.Subscribe("FOO");
  ASSERT_TRUE(WaitFor([&] { return hub.Stats().subscriptions_now == 5; }));
  publisher.Publish("FOO", "x");
  publisher.Publish("BARX", "y");
  publisher.Publish("XBAR", "z");
  publisher.Publish("END", "end");
  ASSERT_TRUE(WaitFor([&] { return a.Has("END", "end") && b.Has("END", "end"); },
                      [&] {
                        PumpAll({&a, &b, &publisher});
                      }));
  ASSERT_TRUE(WaitFor([&] { return publisher.Has("FOO", "x"); }, [&] { publisher.Pump(); }));
  // One publisher's messages leave in order, so END arriving means nothing else is on its way.
  const std::vector<std::pair<std::string, std::string>> a_expected = {{"FOO", "x"},
                                                                       {"END", "end"}};
  const std::vector<std::pair<std::string, std::string>> b_expected = {{"BARX", "y"},
                                                                       {"END", "end"}};
  EXPECT_EQ(a.got, a_expected);
  EXPECT_EQ(b.got, b_expected);
  const HubStats s = hub.Stats();
  EXPECT_EQ(s.clients_now, 3);
  EXPECT_EQ(s.messages_received, 4);
  EXPECT_EQ(s.deliveries, 5);  // FOO x2, BARX, END x2; XBAR to nobody
}

TEST(TcpqHub, AnUnsubscribedChannelIsNoLongerDelivered) {
  RunningHub hub;
  Client a(hub.url()), publisher(hub.url());
  lcm_subscription_t* foo = a.Subscribe("FOO");
  a.Subscribe("END");
  ASSERT_TRUE(WaitFor([&] { return hub.Stats().subscriptions_now == 2; }));
  publisher.Publish("FOO", "1");
  ASSERT_TRUE(WaitFor([&] { return a.Has("FOO", "1"); }, [&] { a.Pump(); }));
  a.Unsubscribe(foo);
  ASSERT_TRUE(WaitFor([&] { return hub.Stats().subscriptions_now == 1; }));
  publisher.Publish("FOO", "2");
  publisher.Publish("END", "end");
  ASSERT_TRUE(WaitFor([&] { return a.Has("END", "end"); }, [&] { a.Pump(); }));
  EXPECT_FALSE(a.Has("FOO", "2"));
}

TEST(TcpqHub, ALargeMessageAndABurstReachEveryClientIntactAndInOrder) {
  RunningHub hub;
  std::vector<std::unique_ptr<Client>> clients;
  for (int i = 0; i < 4; ++i) {
    clients.push_back(std::make_unique<Client>(hub.url()));
    clients.back()->Subscribe("DATA");
  }
  Client publisher(hub.url());
  ASSERT_TRUE(WaitFor([&] { return hub.Stats().subscriptions_now == 4; }));
  const std::string big = RandomBytes(3 << 20, 7);
  publisher.Publish("DATA", big);
  for (int i = 0; i < 200; ++i) publisher.Publish("DATA", std::to_string(i));
  for (auto& c : clients) {
    ASSERT_TRUE(WaitFor([&] { return c->got.size() == 201; }, [&] { c->Pump(); }));
    EXPECT_TRUE(c->got[0].second == big);
    for (int i = 0; i < 200; ++i) EXPECT_EQ(c->got[i + 1].second, std::to_string(i));
  }
  EXPECT_EQ(hub.Stats().bytes_delivered, 4 * hub.Stats().bytes_received);
}

TEST(TcpqHub, ClientsThatBreakTheProtocolAreClosedNamedAndCountedAndTheRestGoOn) {
  HubOptions options;
  options.max_message_bytes = 1000;
  options.max_channel_bytes = 64;
  options.max_queued_bytes = 1 << 20;
  RunningHub hub(options);
  auto closed = [&](const char* reason) {
    const HubStats s = hub.Stats();
    auto it = s.closed.find(reason);
    return it == s.closed.end() ? 0 : it->second;
  };
  {
    RawSocket bad(hub.port());
    bad.U32(0xdeadbeef).U32(kProtocolVersion);
    ASSERT_TRUE(WaitFor([&] { return closed("bad_magic") == 1; }));
    EXPECT_NE(hub.Stats().last_problem.find("0xdeadbeef"), std::string::npos)
        << hub.Stats().last_problem;
  }
  {
    RawSocket bad(hub.port());
    bad.Handshake().U32(9).U32(3).Bytes("FOO");
    ASSERT_TRUE(WaitFor([&] { return closed("bad_type") == 1; }));
  }
  {
    RawSocket bad(hub.port());
    bad.Handshake().U32(kMessagePublish).U32(65).Bytes(std::string(65, 'C'));
    ASSERT_TRUE(WaitFor([&] { return closed("channel_too_long") == 1; }));
  }
  {
    RawSocket bad(hub.port());
    bad.Handshake().U32(kMessagePublish).U32(3).Bytes("FOO").U32(1001);
    ASSERT_TRUE(WaitFor([&] { return closed("message_too_long") == 1; }));
    EXPECT_NE(hub.Stats().last_problem.find("1001 bytes on FOO"), std::string::npos)
        << hub.Stats().last_problem;
  }
  {
    RawSocket bad(hub.port());
    bad.Handshake().Subscribe("([");  // not a regular expression: ignored, the client stays
    ASSERT_TRUE(WaitFor([&] { return hub.Stats().bad_patterns == 1; }));
    // Half a message, then gone.
    bad.U32(kMessagePublish).U32(3).Bytes("FOO").U32(100).Bytes("only part");
    bad.Close();
    ASSERT_TRUE(WaitFor([&] { return closed("disconnected") == 1; }));
  }
  EXPECT_EQ(hub.Stats().messages_received, 0);
  // The hub still serves well-behaved clients.
  Client a(hub.url()), publisher(hub.url());
  a.Subscribe("FOO");
  ASSERT_TRUE(WaitFor([&] { return hub.Stats().subscriptions_now == 1; }));
  publisher.Publish("FOO", "still here");
  ASSERT_TRUE(WaitFor([&] { return a.Has("FOO", "still here"); }, [&] { a.Pump(); }));
}

TEST(TcpqHub, AClientThatStopsReadingIsDroppedAndTheOthersStillGetEverything) {
  HubOptions options;
  options.max_message_bytes = 256 << 10;
  options.max_queued_bytes = 4 << 20;
  RunningHub hub(options);
  RawSocket stalled(hub.port());
  stalled.Handshake().Subscribe("BIG");  // and never reads again
  Client reader(hub.url()), publisher(hub.url());
  reader.Subscribe("BIG");
  ASSERT_TRUE(WaitFor([&] { return hub.Stats().subscriptions_now == 2; }));
  const std::string chunk = RandomBytes(200 << 10, 3);
  constexpr int kMessages = 200;  // 40 MB: more than any socket buffers hold
  for (int i = 0; i < kMessages; ++i) {
    publisher.Publish("BIG", chunk);
    // In step: the reader never lags, so only the stalled client's queue grows.
    ASSERT_TRUE(WaitFor([&] { return static_cast<int>(reader.got.size()) == i + 1; },
                        [&] { reader.Pump(); }));
  }
  const HubStats s = hub.Stats();
  ASSERT_EQ(s.closed.count("slow_consumer"), 1u);
  EXPECT_EQ(s.closed.at("slow_consumer"), 1);
}

TEST(TcpqHub, BadOptionsAndABusyPortAreRefusedByName) {
  HubOptions options;
  options.host = "example.org";
  try {
    TcpqHub hub(options);
    FAIL() << "a host name was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'example.org' is not an IPv4 address"), std::string::npos)
        << e.what();
  }
  options = {};
  options.port = 70000;
  EXPECT_THROW(TcpqHub{options}, std::invalid_argument);
  options = {};
  options.port = 0;
  TcpqHub first(options);
  options.port = first.port();
  try {
    TcpqHub second(options);
    FAIL() << "a busy port was accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(
        std::string(e.what()).find("cannot listen on 127.0.0.1:" + std::to_string(first.port())),
        std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace dempref::hub
