// bus_probe: the processes of the network tests (three_hosts_test.sh, tcp_hub_test.sh).
//   send     : publishes a 1.6 MB message on BIG and a 50,000 x 4 sample set (with a
//   query_request_t
//              naming its version, as a coordinator would), answers resends, and exits 0 once
//              --expect receivers reported both through worker_heartbeat_t.
//   recv     : receives both, checks them bit for bit against the set it computes itself, asks for
//              missing chunks, heartbeats its state, exits 0 when done.
//   selftest : both roles in one process on two LCM instances (e.g. through a TCP hub).
//   race     : one thread publishes while another subscribes and unsubscribes on the same bus, as
//              a coordinator's status thread does beside its pump; a second bus must then still
//              get every message intact and reach a subscription made after it all.

#include <CLI/CLI.hpp>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <random>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "bus/bus.hpp"
#include "bus/checksum.hpp"
#include "bus/ids.hpp"
#include "bus/sample_set.hpp"

namespace {

using namespace dempref::bus;
using Clock = std::chrono::steady_clock;

constexpr int64_t kProbeSession = 0x0b0b0b0b;
constexpr int64_t kVersion = 1;
constexpr char kBigChannel[] = "BIG";
constexpr char kBigOk[] = "big_ok";

// Both sides compute the same set, so the receiver can check the transfer bit for bit.
std::vector<double> ProbeValues() {
  std::mt19937_64 rng(2024);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<double> values(50000 * 4);
  for (auto& v : values) v = n(rng);
  return values;
}

double SecondsSince(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

BusOptions Options(const std::string& url) {
  BusOptions options;
  options.url = url;
  options.channel_prefix = "PROBE";
  return options;
}

// A heartbeat of probe process `id` (no sample set, no request); callers fill in the rest.
dempref_lcm::worker_heartbeat_t ProbeHeartbeat(const std::string& id, int64_t session_id) {
  dempref_lcm::worker_heartbeat_t h{};
  h.utime = NowUtime();
  h.session_id = session_id;
  h.worker_id = id;
  h.host = "probe";
  h.pid = 1;
  h.threads = 1;
  h.posterior_version = -1;
  h.request_id = -1;
  return h;
}

dempref_lcm::query_request_t Request(uint64_t checksum) {
  dempref_lcm::query_request_t m{};
  m.utime = NowUtime();
  m.session_id = kProbeSession;
  m.request_id = 0;
  m.posterior_version = kVersion;
  m.sample_set_checksum = static_cast<int64_t>(checksum);
  m.num_samples = 50000;
  m.sample_dim = 4;
  m.domain = "probe";
  m.answer_model = kAnswerModelPickBest;
  m.objective_kind = "none";
  m.beta = 1.0;
  m.num_options = 2;
  m.num_new_options = 2;
  m.feature_dim = 4;
  m.optimizer = "none";
  m.total_starts = 1;
  return m;
}

// Sender side: BIG + set + query request, resends, waits for `expect` receivers.
class Sender {
 public:
  explicit Sender(Bus* bus) : bus_(bus), values_(ProbeValues()), sender_(bus, kProbeSession) {
    checksum_ = sender_.SetSamplesRowMajor(kVersion, 50000, 4, values_);
    big_ = MakeSampleChunks(kProbeSession, 0, 50000, 4, values_, 200000).front();
    bus_->Subscribe<dempref_lcm::worker_heartbeat_t>(
        [this](const dempref_lcm::worker_heartbeat_t& h) {
          if (h.samples_complete && static_cast<uint64_t>(h.sample_set_checksum) == checksum_ &&
              h.status == kBigOk) {
            done_.insert(h.worker_id);
          }
        });
    sender_.PublishAll();
  }
  // Republish the big message and the request (a receiver may have started late).
  void Tick() {
    bus_->Publish(kBigChannel, big_);
    bus_->Publish(Request(checksum_));
  }
  std::size_t done() const { return done_.size(); }
  const SampleSetSender& sender() const { return sender_; }

 private:
  Bus* bus_;
  std::vector<double> values_;
  SampleSetSender sender_;
  uint64_t checksum_ = 0;
  dempref_lcm::sample_chunk_t big_{};
  std::set<std::string> done_;
};

class Receiver {
 public:
  Receiver(Bus* bus, std::string id) : bus_(bus), id_(std::move(id)), receiver_(bus) {
    const std::vector<double> values = ProbeValues();
    expected_ = HashDoubles(values.data(), values.size());
    bus_->Subscribe<dempref_lcm::sample_chunk_t>(
        kBigChannel, [this](const dempref_lcm::sample_chunk_t& c) {
          // The bus already checked the chunk checksum; this checks it is the set we expect.
          big_ok_ = big_ok_ || (c.values.size() == 200000 &&
                                HashDoubles(c.values.data(), c.values.size()) == expected_);
        });
    bus_->Subscribe<dempref_lcm::query_request_t>([this](const dempref_lcm::query_request_t& r) {
      receiver_.Expect(r.session_id, r.posterior_version);
    });
  }
  bool done() const {
    return big_ok_ && receiver_.complete() && receiver_.complete_set()->checksum == expected_;
  }
  void Tick() {
    if (!receiver_.complete()) receiver_.RequestMissing(id_);
    dempref_lcm::worker_heartbeat_t h = ProbeHeartbeat(id_, receiver_.session_id());
    h.posterior_version = receiver_.posterior_version();
    h.sample_set_checksum = static_cast<int64_t>(receiver_.checksum());
    h.samples_complete = done();
    h.chunks_received = receiver_.chunks_received();
    h.num_chunks = receiver_.num_chunks();
    h.status = big_ok_ ? kBigOk : "waiting";
    bus_->Publish(h);
  }
  const SampleSetReceiver& receiver() const { return receiver_; }
  bool big_ok() const { return big_ok_; }

 private:
  Bus* bus_;
  std::string id_;
  SampleSetReceiver receiver_;
  uint64_t expected_ = 0;
  bool big_ok_ = false;
};

int RunSend(const std::string& url, int expect, int timeout_ms) {
  Bus bus(Options(url));
  Sender sender(&bus);
  const auto start = Clock::now();
  while (sender.done() < static_cast<std::size_t>(expect)) {
    if (SecondsSince(start) * 1000 > timeout_ms) {
      std::fprintf(stderr, "send: only %zu of %d receivers done after %d ms\n", sender.done(),
                   expect, timeout_ms);
      return 1;
    }
    sender.Tick();
    bus.HandleFor(300);
  }
  const auto stats = sender.sender().stats();
  std::printf("send: %d receivers done in %.2f s; %lld resend requests, %lld chunks resent\n",
              expect, SecondsSince(start), static_cast<long long>(stats.resend_requests),
              static_cast<long long>(stats.chunks_resent));
  return 0;
}

int RunRecv(const std::string& url, const std::string& id, int timeout_ms) {
  Bus bus(Options(url));
  Receiver receiver(&bus, id);
  const auto start = Clock::now();
  while (!receiver.done()) {
    if (SecondsSince(start) * 1000 > timeout_ms) {
      std::fprintf(stderr, "recv %s: big %s, %d of %d chunks after %d ms\n", id.c_str(),
                   receiver.big_ok() ? "ok" : "missing", receiver.receiver().chunks_received(),
                   receiver.receiver().num_chunks(), timeout_ms);
      return 1;
    }
    bus.HandleFor(100);
    receiver.Tick();
  }
  const double took = SecondsSince(start);
  // Keep telling the sender for a while: heartbeats are datagrams too.
  for (int i = 0; i < 15; ++i) {
    receiver.Tick();
    bus.HandleFor(100);
  }
  std::printf("recv %s: 1.6 MB message and sample set verified in %.2f s\n", id.c_str(), took);
  return 0;
}

int RunSelftest(const std::string& url, int timeout_ms) {
  Bus coordinator(Options(url));
  Bus worker(Options(url));
  Sender sender(&coordinator);
  Receiver receiver(&worker, "selftest");
  const auto start = Clock::now();
  while (sender.done() < 1) {
    if (SecondsSince(start) * 1000 > timeout_ms) {
      std::fprintf(stderr, "selftest: not done after %d ms (receiver done: %d)\n", timeout_ms,
                   receiver.done());
      return 1;
    }
    sender.Tick();
    worker.HandleFor(50);
    receiver.Tick();
    coordinator.HandleFor(50);
  }
  std::printf("selftest on %s: done in %.2f s\n", url.c_str(), SecondsSince(start));
  return 0;
}

int RunRace(const std::string& url, int timeout_ms) {
  Bus busy(Options(url));
  Bus peer(Options(url));
  int heard = 0, last_heard = 0;
  peer.Subscribe<dempref_lcm::worker_heartbeat_t>(
      [&](const dempref_lcm::worker_heartbeat_t&) { ++heard; });
  peer.HandleFor(200);  // the hub has the peer's subscription before the traffic starts
  std::atomic<bool> stop{false};
  std::atomic<int> sent{0};
  std::thread publisher([&] {
    dempref_lcm::worker_heartbeat_t h = ProbeHeartbeat("race", kProbeSession);
    h.status = std::string(200, 'x');
    while (!stop.load()) {
      h.utime = NowUtime();
      busy.Publish(h);
      ++sent;
      std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
  });
  // Interleavings need both sides busy: at least 300 subscription changes and 500 messages.
  for (int k = 0; k < 300 || sent.load() < 500; ++k) {
    const auto id = busy.Subscribe<dempref_lcm::answer_t>("RACE_" + std::to_string(k % 7),
                                                          [](const dempref_lcm::answer_t&) {});
    busy.Unsubscribe(id);
    peer.HandleFor(0);
  }
  stop.store(true);
  publisher.join();
  busy.Subscribe<dempref_lcm::worker_heartbeat_t>(
      "RACE_LAST", [&](const dempref_lcm::worker_heartbeat_t&) { ++last_heard; });
  busy.HandleFor(200);
  const dempref_lcm::worker_heartbeat_t h = ProbeHeartbeat("peer", 0);
  const auto start = Clock::now();
  while ((heard < sent || last_heard == 0) && SecondsSince(start) * 1000 < timeout_ms) {
    peer.Publish("RACE_LAST", h);
    peer.HandleFor(50);
    busy.HandleFor(50);
  }
  const auto garbled = peer.Counters(kWorkerHeartbeatChannel).decode_failures +
                       peer.Counters(kWorkerHeartbeatChannel).invalid;
  std::printf("race on %s: %d of %d messages arrived, %lld garbled, late subscription %s\n",
              url.c_str(), heard, sent.load(), static_cast<long long>(garbled),
              last_heard > 0 ? "reached" : "never reached");
  return heard == sent && garbled == 0 && last_heard > 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bus_probe: network test endpoints for dempref::bus"};
  app.require_subcommand(1);
  std::string url;
  int timeout_ms = 20000;
  int expect = 1;
  std::string id = MakeProcessId();
  auto* send = app.add_subcommand("send", "publish the big message and the sample set");
  send->add_option("--url", url, "LCM URL")->required();
  send->add_option("--expect", expect, "receivers to wait for")->check(CLI::Range(1, 100));
  send->add_option("--timeout-ms", timeout_ms, "give up after this long");
  auto* recv = app.add_subcommand("recv", "receive and verify both");
  recv->add_option("--url", url, "LCM URL")->required();
  recv->add_option("--id", id, "worker id in the heartbeats");
  recv->add_option("--timeout-ms", timeout_ms, "give up after this long");
  auto* self = app.add_subcommand("selftest", "both roles in one process");
  self->add_option("--url", url, "LCM URL")->required();
  self->add_option("--timeout-ms", timeout_ms, "give up after this long");
  auto* race = app.add_subcommand("race", "publish on one thread while another subscribes");
  race->add_option("--url", url, "LCM URL")->required();
  race->add_option("--timeout-ms", timeout_ms, "give up after this long");
  CLI11_PARSE(app, argc, argv);
  try {
    if (*send) return RunSend(url, expect, timeout_ms);
    if (*recv) return RunRecv(url, id, timeout_ms);
    if (*race) return RunRace(url, timeout_ms);
    return RunSelftest(url, timeout_ms);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bus_probe: %s\n", e.what());
    return 2;
  }
}
