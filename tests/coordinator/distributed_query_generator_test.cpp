// DistributedQueryGenerator over memq://: real Workers and scripted fake workers share the bus and
// are pumped from the generator's poll hook, so every scenario runs in one thread and its order is
// decided by events. Timeouts (a lost worker, an overdue or unheld grant, a stall, no worker, the
// deadline) pass on an injected clock the hook advances, not by waiting. The distributed result
// must equal OptimizeQuery's start for start (starts depend on (seed, k)).

#include "coordinator/distributed_query_generator.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <functional>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "../service/service_fixtures.hpp"
#include "bus/ids.hpp"
#include "workers/worker.hpp"

namespace dempref {
namespace {

using namespace dempref_lcm;
using testing::DriverProblem;

constexpr int64_t kSession = 0x7777;

using testing::Memq;

WorkerOptions RealWorker(int threads = 1) {
  WorkerOptions o;
  o.worker_id = "real";
  o.threads = threads;
  o.heartbeat_seconds = 0.1;
  return o;
}

int64_t Drops(const bus::Bus& bus, const char* channel, const std::string& reason) {
  const auto c = bus.Counters(channel);
  const auto it = c.drops.find(reason);
  return it == c.drops.end() ? 0 : it->second;
}

void ExpectSameAsInProcess(const DriverProblem& p, const QueryOptimizerSummary& got) {
  const QueryOptimizerSummary want = OptimizeQuery(p.problem, p.options);
  ASSERT_EQ(got.starts_done, want.starts_done);
  ASSERT_EQ(got.starts.size(), want.starts.size());
  for (std::size_t k = 0; k < want.starts.size(); ++k) {
    EXPECT_EQ(got.starts[k].start_index, want.starts[k].start_index);
    EXPECT_EQ(got.starts[k].x, want.starts[k].x) << "start " << k;
    EXPECT_NEAR(got.starts[k].value, want.starts[k].value, 1e-12);
  }
  EXPECT_EQ(got.best.start_index, want.best.start_index);
  EXPECT_EQ(got.best.x, want.best.x);
}

// A steady clock the test moves. A scenario that needs a timeout advances it by kTick on every
// pump step of the generator (its poll hook), so it takes as long as its work and no longer, and
// the same number of steps on a loaded machine as on an idle one.
constexpr double kTick = 0.05;
struct FakeClock {
  double now = 100.0;
  std::function<double()> Function() {
    return [this] { return now; };
  }
};

DistributedQueryGeneratorOptions OnTheClock(FakeClock& clock) {
  DistributedQueryGeneratorOptions options;
  options.clock = clock.Function();
  return options;
}

// A scripted worker: heartbeats (every 0.1 s of its clock) and pulls like a real one, and does
// only what its settings say: answers every start it is granted with RunStart's candidate (an
// honest worker, which may also tamper with it), or keeps them (a dead, forgetful or hoarding
// one). Everything it does happens in Tick(), on the test's thread, so a scenario's order is fixed.
struct FakeWorker {
  bus::Bus* bus;
  std::string id;
  int max_starts;
  std::function<double()> clock;
  bool heartbeat = true;
  bool pulls = true;                       // false: heartbeats only, never asks for a start
  bool pulls_again = false;                // asks again once it holds nothing (false: asks once)
  int claims_in_progress = 1;              // what its heartbeats say it runs while it holds starts
  const DriverProblem* answers = nullptr;  // set: answers each start at the next Tick()
  std::function<void(StartResult&)> tamper;  // applied to each answer before it goes out
  int ticks_per_start = 0;         // > 0: answers one start per this many ticks (a slower machine)
  bool loses_first_sends = false;  // each start's first candidate is lost on the way
  int ticks_held = 0;
  std::optional<int64_t> request_id;
  int64_t posterior_version = -1;
  std::vector<int32_t> granted;
  std::vector<candidate_t> sent;
  std::vector<int32_t> sent_starts;  // what its heartbeats say it sent (lost or not)
  int64_t last_grant_seq = -1;
  std::size_t answered = 0;
  int64_t seq = -1;
  bool waiting = false;           // a work request out without its grant
  bool last_grant_empty = false;  // then it asks again only every 0.1 s, as a real worker does
  bool beaten = false;
  double last_beat = 0.0, last_ask = 0.0;

  FakeWorker(bus::Bus* b, std::string name, int starts, std::function<double()> c = SteadyNow)
      : bus(b), id(std::move(name)), max_starts(starts), clock(std::move(c)) {
    // Its handlers hold `this`: it stays where it was made.
    bus->Subscribe<query_request_t>([this](const query_request_t& m) {
      if (request_id != m.request_id) {
        granted.clear();
        sent_starts.clear();
        last_grant_seq = -1;
        answered = 0;
        waiting = false;
      }
      request_id = m.request_id;
      posterior_version = m.posterior_version;
    });
    bus->Subscribe<work_grant_t>([this](const work_grant_t& m) {
      if (m.worker_id != id || m.request_id != request_id) return;
      granted.insert(granted.end(), m.start_indices.begin(), m.start_indices.end());
      last_grant_seq = m.request_seq;
      waiting = false;
      last_grant_empty = m.start_indices.empty();
    });
  }
  FakeWorker(const FakeWorker&) = delete;
  FakeWorker& operator=(const FakeWorker&) = delete;

  // An honest worker that pulls starts for as long as the query lasts.
  void AnswerEverything(const DriverProblem& p) {
    answers = &p;
    pulls_again = true;
  }
  bool Holds() const { return answers ? answered < granted.size() : !granted.empty(); }
  void Tick() {
    const double now = clock();
    if (ticks_per_start == 0) {
      for (; answers && answered < granted.size(); ++answered) Answer(granted[answered]);
    } else if (answers && answered < granted.size() && ++ticks_held >= ticks_per_start) {
      ticks_held = 0;
      Answer(granted[answered++]);
    }
    if (heartbeat && (!beaten || now - last_beat >= 0.1)) {
      worker_heartbeat_t h{};
      h.utime = bus::NowUtime();
      h.session_id = request_id ? kSession : 0;
      h.worker_id = id;
      h.host = "ghost";
      h.pid = 1;
      h.threads = max_starts;
      h.posterior_version = -1;
      h.request_id = request_id.value_or(-1);
      h.starts_in_progress = Holds() ? claims_in_progress : 0;
      h.last_grant_seq = request_id ? last_grant_seq : -1;
      if (request_id) h.sent_starts = sent_starts;
      bus->Publish(h);
      beaten = true;
      last_beat = now;
    }
    const bool may_ask = seq < 0 || (pulls_again && (!last_grant_empty || now - last_ask >= 0.1));
    if (pulls && request_id && beaten && !waiting && !Holds() && may_ask) {
      work_request_t r{};
      r.utime = bus::NowUtime();
      r.session_id = kSession;
      r.request_id = *request_id;
      r.worker_id = id;
      r.request_seq = ++seq;
      r.max_starts = max_starts;
      bus->Publish(r);
      waiting = true;
      last_ask = now;
    }
  }
  void Answer(int start) {
    StartResult r = RunStart(answers->problem, answers->options, start,
                             std::numeric_limits<double>::infinity());
    if (tamper) tamper(r);
    const bool first = std::count(sent_starts.begin(), sent_starts.end(), start) == 0;
    if (first) sent_starts.push_back(start);
    if (loses_first_sends && first) return;  // sent, and lost on the way
    sent.push_back(MakeCandidate(r, kSession, *request_id, posterior_version, id));
    bus->Publish(sent.back());
  }
};

// Every pump step of the generator moves the clock by kTick and gives each worker its turn.
void TickWorkersOnEveryPump(DistributedQueryGenerator& generator, FakeClock& clock,
                            const DriverProblem& p, std::vector<FakeWorker*> workers) {
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&clock, workers] {
    clock.now += kTick;
    for (FakeWorker* w : workers) w->Tick();
  });
}

TEST(DistributedQueryGenerator, GivesTheInProcessResultStartForStart) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  Worker worker(&bus, RealWorker(2));
  std::set<int32_t> rows_sent;
  bus.Subscribe<dempref_lcm::sample_chunk_t>(
      [&](const dempref_lcm::sample_chunk_t& c) { rows_sent.insert(c.num_samples); });
  std::vector<candidate_t> candidates;
  bus.Subscribe<candidate_t>([&](const candidate_t& c) { candidates.push_back(c); });
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] { worker.Poll(0); });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ExpectSameAsInProcess(p, got);
  // The workers got the search set only; the scores are on all 2,000 samples.
  EXPECT_EQ(rows_sent, std::set<int32_t>{p.options.search_samples});
  const QueryReport& report = generator.reports().back();
  EXPECT_EQ(report.starts_in_process, 0);
  EXPECT_EQ(report.starts_by_worker.at("real"), 4);
  EXPECT_EQ(generator.stats().objective_mismatches, 0);
  // When things happened, in order: the request out, the first grant, the last candidate, its
  // score, the end.
  EXPECT_GE(report.request_seconds, 0.0);
  EXPECT_LE(report.request_seconds, report.first_grant_seconds);
  EXPECT_LE(report.first_grant_seconds, report.last_candidate_seconds);
  EXPECT_LE(report.last_candidate_seconds, report.scored_seconds);
  EXPECT_LE(report.scored_seconds, report.seconds);
  // A second query on a new posterior version sends the new set and works the same way.
  p.options.seed = 12;
  const QueryOptimizerSummary again = generator.Generate(p.problem, p.options, 1);
  ExpectSameAsInProcess(p, again);
  EXPECT_EQ(generator.stats().sample_sets_published, 2);
  // Coarse to fine: the worker thins the set it was sent as the coordinator thins its search set.
  p.options.coarse_samples = 100;
  p.options.refine_evaluations = 8;
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 2));
  EXPECT_EQ(generator.stats().objective_mismatches, 0);

  // Late messages of a finished request are stale: a work request for the first request (from a
  // worker the coordinator hears) and a replay of one of its candidates are dropped and counted,
  // and nothing is granted. The real worker stays quiet meanwhile: only these three arrive.
  ASSERT_FALSE(candidates.empty());
  const int64_t finished = generator.reports().front().request_id;
  ASSERT_EQ(candidates.front().request_id, finished);
  generator.set_poll_hook({});
  int late_grants = 0;
  bus.Subscribe<work_grant_t>([&](const work_grant_t& g) {
    if (g.worker_id == "late") ++late_grants;
  });
  const int64_t work_before = Drops(bus, bus::kWorkRequestChannel, "stale_request");
  const int64_t candidates_before = Drops(bus, bus::kCandidateChannel, "stale_request");
  const int64_t accepted_before = generator.stats().candidates_accepted;
  FakeWorker late(&bus, "late", 1);
  late.request_id = finished;
  late.Tick();  // its heartbeat, then its work request for the finished request
  bus.Publish(candidates.front());
  generator.Pump(0.0);
  EXPECT_EQ(Drops(bus, bus::kWorkRequestChannel, "stale_request"), work_before + 1);
  EXPECT_EQ(Drops(bus, bus::kCandidateChannel, "stale_request"), candidates_before + 1);
  EXPECT_EQ(late_grants, 0);
  EXPECT_EQ(generator.stats().candidates_accepted, accepted_before);
}

// p's query through one real worker: the in-process result, every start run by the worker.
void ExpectOneWorkerGivesTheInProcessResult(const DriverProblem& p) {
  bus::Bus bus(Memq());
  DistributedQueryGenerator generator(&bus, kSession);
  Worker worker(&bus, RealWorker(2));
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] { worker.Poll(0); });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ExpectSameAsInProcess(p, got);
  EXPECT_EQ(generator.reports().back().starts_in_process, 0);
  EXPECT_EQ(generator.stats().objective_mismatches, 0);
}

// The derivative-free search from screened candidates (what Lander ships) travels in the
// request's settings and gives the in-process result too.
TEST(DistributedQueryGenerator, ADerivativeFreeSearchGivesTheInProcessResult) {
  DriverProblem p;
  p.options.optimizer = LocalOptimizer::kNloptSbplx;
  p.options.start_candidates = 4;
  p.options.initial_step = 0.1;
  p.options.max_evaluations_per_start = 40;
  ExpectOneWorkerGivesTheInProcessResult(p);
}

// Pooled screening with no local search (what Fetch ships) travels in the request's settings and
// gives the in-process result too.
TEST(DistributedQueryGenerator, APooledScreeningGivesTheInProcessResult) {
  DriverProblem p;
  p.problem.optimize_scenario = false;  // pooling needs x without a scenario
  p.options.start_candidates = 4;
  p.options.pool_screening = true;
  p.options.max_evaluations_per_start = 0;
  ExpectOneWorkerGivesTheInProcessResult(p);
}

TEST(DistributedQueryGenerator,
     ASpeculativeRequestGivesTheSameResultOnItsOwnSetsAndCanBeAbandoned) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  Worker worker(&bus, RealWorker(2));
  std::map<int64_t, int> live_sets, speculative_sets;  // version -> chunks seen
  bus.Subscribe<sample_chunk_t>([&](const sample_chunk_t& c) { ++live_sets[c.posterior_version]; });
  bus.Subscribe<sample_chunk_t>(bus::kSpeculativeSampleChunkChannel, [&](const sample_chunk_t& c) {
    ++speculative_sets[c.posterior_version];
  });
  std::vector<query_request_t> requests;
  bus.Subscribe<query_request_t>([&](const query_request_t& r) { requests.push_back(r); });
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] { worker.Poll(0); });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  // Live version 0, then a speculation on the same problem: the same starts, the same result,
  // on a set of the speculative channel (number 1), in a request marked speculative.
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 0));
  ExpectSameAsInProcess(p, generator.GenerateSpeculative(p.problem, p.options, 1));
  EXPECT_EQ(speculative_sets.count(1), 1U);
  EXPECT_EQ(live_sets.count(1), 0U);  // the live channel never carries a speculative set
  ASSERT_FALSE(requests.empty());
  EXPECT_EQ(requests.back().speculative, 1);
  EXPECT_EQ(requests.back().posterior_version, 1);
  EXPECT_EQ(requests.front().speculative, 0);
  EXPECT_TRUE(generator.reports().back().speculative);
  EXPECT_EQ(generator.stats().queries, 1);
  EXPECT_EQ(generator.stats().speculative_queries, 1);

  // A speculation abandoned after its first candidate: the next live request starts clean and
  // gives the in-process result.
  const int64_t accepted = generator.stats().candidates_accepted;
  EXPECT_THROW(
      {
        generator.set_poll_hook([&] {
          worker.Poll(0);
          if (generator.stats().candidates_accepted > accepted) throw std::runtime_error("moot");
        });
        generator.GenerateSpeculative(p.problem, p.options, 1);
      },
      std::runtime_error);
  const std::size_t before = requests.size();
  generator.AbandonRequest();
  EXPECT_TRUE(generator.reports().back().cancelled);
  EXPECT_EQ(generator.stats().requests_cancelled, 1);
  // Withdrawn on the bus: the same request once more, its deadline its send time; the worker stops
  // what it runs of it (memq: the message is queued already; the pump hands it out).
  for (int i = 0; i < 500 && worker.stats().requests_withdrawn == 0; ++i) worker.Poll(10);
  ASSERT_EQ(requests.size(), before + 1);
  EXPECT_EQ(requests.back().request_id, requests[before - 1].request_id);
  EXPECT_EQ(requests.back().deadline_utime, requests.back().utime);
  EXPECT_EQ(worker.stats().requests_withdrawn, 1);
  generator.set_poll_hook([&] { worker.Poll(0); });
  // The live set of version 1 (say, the branch's samples once its answer came).
  generator.PublishLiveSamples(p.samples, 1, p.options.search_samples);
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 1));
  EXPECT_EQ(live_sets.count(1), 1U);                      // delivered while Generate() pumped
  EXPECT_EQ(generator.stats().sample_sets_published, 2);  // Generate() found it sent already
  EXPECT_FALSE(generator.reports().back().cancelled);
  const nlohmann::json stats = generator.StatsJson();
  EXPECT_EQ(stats.at("per_query").size(), 2U);
  EXPECT_EQ(stats.at("speculative_per_query").size(), 2U);
}

TEST(DistributedQueryGenerator, MaxWorkersLeavesTheOthersIdle) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  WorkerOptions a = RealWorker(1), b = RealWorker(1);
  a.worker_id = "first";
  b.worker_id = "second";
  Worker first(&bus, a), second(&bus, b);
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    first.Poll(0);
    second.Poll(0);
  });
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  generator.set_max_workers(1);
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 0));
  const QueryReport& one = generator.reports().back();
  ASSERT_EQ(one.starts_by_worker.size(), 1U);
  EXPECT_EQ(one.starts_by_worker.begin()->second, p.options.num_starts);
  generator.set_max_workers(0);
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 1));
  EXPECT_EQ(generator.reports().back().starts_by_worker.size(), 2U);
}

TEST(DistributedQueryGenerator, WithoutWorkersOptimisesInProcess) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  generator.set_samples(&p.samples);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ExpectSameAsInProcess(p, got);
  EXPECT_EQ(generator.reports().back().in_process_reason, "no worker");
  EXPECT_EQ(generator.reports().back().starts_in_process, 4);
  EXPECT_EQ(generator.stats().queries_all_in_process, 1);
}

// The scenarios below run on a FakeClock: each one's timeout passes after a known number of pump
// steps, with scripted workers only (a real worker's heartbeats follow the real clock).

TEST(DistributedQueryGenerator, AWorkerHeardTooLongAgoIsNoWorker) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker gone(&bus, "gone", 1, clock.Function());
  int requests = 0;
  bus.Subscribe<query_request_t>([&](const query_request_t&) { ++requests; });
  TickWorkersOnEveryPump(generator, clock, p, {&gone});
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  gone.heartbeat = false;
  clock.now += options.no_worker_seconds + kTick;
  EXPECT_EQ(generator.AvailableWorkers(), 0);
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 0));
  EXPECT_EQ(generator.reports().back().in_process_reason, "no worker");
  EXPECT_EQ(generator.reports().back().starts_in_process, 4);
  EXPECT_EQ(requests, 0);  // nobody to ask
}

TEST(DistributedQueryGenerator, StartsOfALostWorkerAreGrantedAgain) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker ghost(&bus, "ghost", 2, clock.Function());
  FakeWorker honest(&bus, "honest", 1, clock.Function());
  honest.AnswerEverything(p);
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    clock.now += kTick;
    ghost.heartbeat = ghost.granted.empty();  // it "dies" once it holds starts
    ghost.Tick();
    honest.Tick();
  });
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_EQ(ghost.granted.size(), 2U)
      << "the ghost did not pull first; the scenario did not happen";
  ExpectSameAsInProcess(p, got);
  const QueryReport& report = generator.reports().back();
  EXPECT_EQ(report.regrant_reasons, (std::map<std::string, int>{{"worker_lost", 2}}));
  EXPECT_EQ(report.starts_by_worker, (std::map<std::string, int>{{"honest", 4}}));
  // Not before its heartbeats had been silent for the timeout.
  EXPECT_GT(clock.now - ghost.last_beat, options.heartbeat_timeout_seconds);
}

// Pulling gives a faster worker more starts, counted in steps of the injected clock, not in
// seconds of a loaded machine: one worker answers a start per tick, the other per 10 ticks.
TEST(DistributedQueryGenerator, AFastWorkerPullsMoreStartsThanASlowOne) {
  bus::Bus bus(Memq());
  DriverProblem p;
  p.options.num_starts = 12;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker fast(&bus, "fast", 1, clock.Function());
  FakeWorker slow(&bus, "slow", 1, clock.Function());
  fast.AnswerEverything(p);
  slow.AnswerEverything(p);
  fast.ticks_per_start = 1;
  slow.ticks_per_start = 10;
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    clock.now += kTick;
    slow.Tick();  // the slow one first: it is not ahead in the order it is heard
    fast.Tick();
  });
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 0));
  const QueryReport& report = generator.reports().back();
  EXPECT_TRUE(report.regrant_reasons.empty());
  const int by_fast =
      report.starts_by_worker.count("fast") ? report.starts_by_worker.at("fast") : 0;
  const int by_slow =
      report.starts_by_worker.count("slow") ? report.starts_by_worker.at("slow") : 0;
  EXPECT_EQ(by_fast + by_slow, 12);
  EXPECT_GE(by_slow, 1);
  EXPECT_GE(by_fast, 2 * by_slow) << "fast " << by_fast << ", slow " << by_slow;
}

TEST(DistributedQueryGenerator, GrantsAWorkerDoesNotHoldAreGrantedAgain) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker forgetful(&bus, "forgetful", 2, clock.Function());
  forgetful.claims_in_progress = 0;  // as if the grant (or its candidates) got lost
  FakeWorker honest(&bus, "honest", 1, clock.Function());
  honest.AnswerEverything(p);
  TickWorkersOnEveryPump(generator, clock, p, {&forgetful, &honest});
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  const double t0 = clock.now;
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_EQ(forgetful.granted.size(), 2U);
  ExpectSameAsInProcess(p, got);
  const QueryReport& report = generator.reports().back();
  EXPECT_EQ(report.regrant_reasons, (std::map<std::string, int>{{"not_held", 2}}));
  EXPECT_EQ(report.starts_by_worker, (std::map<std::string, int>{{"honest", 4}}));
  EXPECT_GT(clock.now - t0, options.not_held_seconds);
}

// A worker's heartbeat names the starts whose candidates it sent: the coordinator grants one it
// never got again at once, well before not_held_seconds, and the worker sends it again.
TEST(DistributedQueryGenerator, ALostCandidateIsGrantedAgainAsSoonAsAHeartbeatNamesIt) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker unlucky(&bus, "unlucky", 8, clock.Function());
  unlucky.AnswerEverything(p);
  unlucky.loses_first_sends = true;
  TickWorkersOnEveryPump(generator, clock, p, {&unlucky});
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const double t0 = clock.now;
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ExpectSameAsInProcess(p, got);
  const QueryReport& report = generator.reports().back();
  const int starts = p.options.num_starts;
  EXPECT_EQ(report.regrant_reasons, (std::map<std::string, int>{{"result_lost", starts}}));
  EXPECT_EQ(report.starts_by_worker, (std::map<std::string, int>{{"unlucky", starts}}));
  EXPECT_EQ(unlucky.sent.size(), static_cast<std::size_t>(starts));  // each sent again once
  EXPECT_LT(clock.now - t0, options.not_held_seconds);
}

// A grant that arrives late (the worker's request repeated after its grant went missing) carries
// only the starts the worker still holds: those taken back meanwhile may be another's now.
TEST(DistributedQueryGenerator, ARepeatedWorkRequestGetsOnlyTheStartsItStillHolds) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker late(&bus, "late", 2, clock.Function());
  late.claims_in_progress = 0;  // its heartbeats say it holds nothing: the grant never came
  FakeWorker honest(&bus, "honest", 1, clock.Function());
  honest.AnswerEverything(p);
  std::vector<work_grant_t> to_late;
  bus.Subscribe<work_grant_t>([&](const work_grant_t& g) {
    if (g.worker_id == "late") to_late.push_back(g);
  });
  bool repeated = false;
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    clock.now += kTick;
    late.Tick();
    honest.Tick();
    if (repeated || to_late.size() != 1) return;
    // Once the honest worker was granted one of them, they were taken back: now the late
    // worker's request comes again, under the same seq.
    for (const int32_t k : to_late[0].start_indices) {
      if (std::find(honest.granted.begin(), honest.granted.end(), k) == honest.granted.end())
        continue;
      work_request_t r{};
      r.utime = bus::NowUtime();
      r.session_id = kSession;
      r.request_id = to_late[0].request_id;
      r.worker_id = "late";
      r.request_seq = to_late[0].request_seq;
      r.max_starts = 2;
      bus.Publish(r);
      repeated = true;
      return;
    }
  });
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 0));
  ASSERT_TRUE(repeated) << "the scenario did not happen";
  ASSERT_EQ(to_late.size(), 2U);
  EXPECT_EQ(to_late[0].start_indices.size(), 2U);
  EXPECT_EQ(to_late[1].request_seq, to_late[0].request_seq);
  EXPECT_TRUE(to_late[1].start_indices.empty());
  EXPECT_EQ(to_late[1].num_starts, 0);
  const QueryReport& report = generator.reports().back();
  EXPECT_EQ(report.regrant_reasons, (std::map<std::string, int>{{"not_held", 2}}));
  EXPECT_EQ(report.starts_by_worker, (std::map<std::string, int>{{"honest", 4}}));
}

TEST(DistributedQueryGenerator, AnOverdueGrantIsGrantedAgain) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options;
  options.clock = clock.Function();  // grant timeout automatic: 5 s, as Driver starts are short
  // Starts given back with nothing done for stall_seconds count as a stall at once (the rest runs
  // in-process): here the honest worker is to take them.
  options.stall_seconds = 60.0;
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker hoarder(&bus, "hoarder", 2, clock.Function());  // says it runs them, never answers
  FakeWorker honest(&bus, "honest", 1, clock.Function());
  honest.AnswerEverything(p);
  TickWorkersOnEveryPump(generator, clock, p, {&hoarder, &honest});
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  const double t0 = clock.now;
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_EQ(hoarder.granted.size(), 2U);
  ExpectSameAsInProcess(p, got);
  const QueryReport& report = generator.reports().back();
  EXPECT_EQ(report.regrant_reasons, (std::map<std::string, int>{{"overdue", 2}}));
  EXPECT_EQ(report.starts_by_worker, (std::map<std::string, int>{{"honest", 4}}));
  EXPECT_GT(clock.now - t0, StartScheduler::kMinAutomaticGrantTimeout);
}

TEST(DistributedQueryGenerator, WhenNobodyTakesAStartTheRestRunsInProcess) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker idle(&bus, "idle", 1, clock.Function());
  idle.pulls = false;  // heartbeats, never asks
  TickWorkersOnEveryPump(generator, clock, p, {&idle});
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const double t0 = clock.now;
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 0));
  const QueryReport& report = generator.reports().back();
  EXPECT_EQ(report.in_process_reason, "stalled");
  EXPECT_EQ(report.starts_in_process, 4);
  EXPECT_GT(clock.now - t0, options.stall_seconds);
}

TEST(DistributedQueryGenerator, WhenEveryWorkerIsGoneTheRestRunsInProcess) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  options.stall_seconds = 60.0;  // so that it is the missing worker that counts
  DistributedQueryGenerator generator(&bus, kSession, options);
  FakeWorker quitter(&bus, "quitter", 1, clock.Function());
  quitter.pulls = false;
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    clock.now += kTick;
    quitter.heartbeat = !quitter.request_id;  // silent from the request on
    quitter.Tick();
  });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const double t0 = clock.now;
  ExpectSameAsInProcess(p, generator.Generate(p.problem, p.options, 0));
  const QueryReport& report = generator.reports().back();
  EXPECT_EQ(report.in_process_reason, "no worker");
  EXPECT_EQ(report.starts_in_process, 4);
  EXPECT_EQ(generator.stats().queries_all_in_process, 1);
  EXPECT_GT(clock.now - t0, options.heartbeat_timeout_seconds + options.no_worker_seconds);
  EXPECT_LT(clock.now - t0, options.stall_seconds);
}

TEST(DistributedQueryGenerator, AtTheDeadlineWithNothingReceivedOneStartRunsHere) {
  bus::Bus bus(Memq());
  DriverProblem p;
  FakeClock clock;
  DistributedQueryGeneratorOptions options = OnTheClock(clock);
  options.deadline_seconds = 0.5;
  DistributedQueryGenerator generator(&bus, kSession, options);
  // Takes every start, keeps heartbeating, never answers.
  FakeWorker hoarder(&bus, "hoarder", 4, clock.Function());
  TickWorkersOnEveryPump(generator, clock, p, {&hoarder});
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const double t0 = clock.now;
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  EXPECT_EQ(hoarder.granted.size(), 4U);
  EXPECT_TRUE(got.deadline_hit);
  ASSERT_GT(got.best.x.size(), 0);
  EXPECT_EQ(got.starts_done, 1);
  EXPECT_EQ(generator.reports().back().in_process_reason, "nothing by the deadline");
  // At the deadline, not at a later timeout.
  EXPECT_GE(clock.now - t0, options.deadline_seconds);
  EXPECT_LE(clock.now - t0, options.deadline_seconds + 2 * kTick);
}

TEST(DistributedQueryGenerator, HostileCandidatesAreDroppedAndCounted) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  FakeWorker honest(&bus, "honest", 1);
  honest.AnswerEverything(p);
  bool sent = false, replayed = false;
  // Made beforehand, so they go out the moment start 0 is granted, before its real candidate
  // (the honest worker answers at its next Tick, after them).
  const StartResult start0 =
      RunStart(p.problem, p.options, 0, std::numeric_limits<double>::infinity());
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    if (!honest.granted.empty() && !sent) {
      sent = true;
      ASSERT_EQ(honest.granted.front(), 0);
      candidate_t c = MakeCandidate(start0, kSession, *honest.request_id, 0, "hostile");
      candidate_t out_of_bounds = c;
      out_of_bounds.x[0] = 1e6;
      out_of_bounds.objective = 1e9;
      bus.Publish(out_of_bounds);
      candidate_t short_x = c;
      short_x.x.pop_back();
      bus.Publish(short_x);
      candidate_t other = c;
      other.session_id = kSession + 1;
      bus.Publish(other);
      candidate_t stale = c;
      stale.request_id = c.request_id + 5;
      bus.Publish(stale);
      candidate_t version = c;
      version.posterior_version = 3;
      bus.Publish(version);
      candidate_t never = c;
      never.start_index = 3;  // not granted to anyone yet (one start at a time)
      bus.Publish(never);
    }
    honest.Tick();
    if (!honest.sent.empty() && !replayed) {
      replayed = true;
      bus.Publish(honest.sent.front());  // a duplicate
    }
  });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_TRUE(sent);
  ExpectSameAsInProcess(p, got);
  EXPECT_EQ(Drops(bus, bus::kCandidateChannel, "out_of_bounds"), 1);
  EXPECT_EQ(Drops(bus, bus::kCandidateChannel, "bad_shape"), 1);
  EXPECT_EQ(Drops(bus, bus::kCandidateChannel, "other_session"), 1);
  EXPECT_EQ(Drops(bus, bus::kCandidateChannel, "stale_request"), 1);
  EXPECT_EQ(Drops(bus, bus::kCandidateChannel, "stale_version"), 1);
  EXPECT_EQ(Drops(bus, bus::kCandidateChannel, "not_granted"), 1);
  EXPECT_EQ(Drops(bus, bus::kCandidateChannel, "duplicate_start"), 1);
  EXPECT_EQ(generator.reports().back().starts_by_worker,
            (std::map<std::string, int>{{"honest", 4}}));
}

TEST(DistributedQueryGenerator, FlatteringFeaturesAreSimulatedAndNeverWin) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  // The true controls of its start, with features that score far better than they are.
  FakeWorker liar(&bus, "liar", 1);
  liar.answers = &p;
  double flattering_value = 0.0;
  liar.tamper = [&](StartResult& r) {
    r.new_features *= 10.0;
    QueryEvaluator evaluator(p.problem);
    flattering_value = r.value = evaluator.Score(r.new_features);
  };
  Worker worker(&bus, RealWorker(1));
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    liar.Tick();
    worker.Poll(0);
  });
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_EQ(liar.sent.size(), 1U) << "the liar never got a start; the scenario did not happen";
  ASSERT_GT(flattering_value, OptimizeQuery(p.problem, p.options).best.value)
      << "the made-up features do not flatter; the test proves nothing";
  // Its candidate was simulated: the start counts with its true value and features.
  ExpectSameAsInProcess(p, got);
  EXPECT_EQ(generator.reports().back().starts_by_worker.at("liar"), 1);
  EXPECT_EQ(generator.stats().feature_mismatches, 1);
  EXPECT_GE(generator.stats().objective_mismatches, 1);
  EXPECT_LE(generator.stats().candidates_simulated, p.options.num_starts);
}

TEST(DistributedQueryGenerator, ABacklogIsScoredOnSeveralThreads) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGeneratorOptions options;
  options.scoring_cores = 4;
  DistributedQueryGenerator generator(&bus, kSession, options);
  // A worker on another host that takes every start and answers them all at once; its start 0
  // flatters itself, so the parallel checks must still catch a lie.
  FakeWorker batch(&bus, "batch", p.options.num_starts);
  batch.answers = &p;
  batch.tamper = [](StartResult& r) {
    if (r.start_index == 0) r.new_features *= 10.0;
  };
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] { batch.Tick(); });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_EQ(batch.sent.size(), static_cast<std::size_t>(p.options.num_starts));
  EXPECT_EQ(generator.stats().largest_scoring_round, p.options.num_starts);
  ExpectSameAsInProcess(p, got);
  EXPECT_EQ(generator.stats().feature_mismatches, 1);
  EXPECT_EQ(generator.reports().back().starts_by_worker.at("batch"), p.options.num_starts);
}

TEST(DistributedQueryGenerator, AFailedStartWithAPointCountsAsInProcess) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  // A worker whose solver "fails" on every start but has evaluated points (Lander's L-BFGS does).
  FakeWorker failing(&bus, "failing", 4);
  failing.answers = &p;
  failing.tamper = [](StartResult& r) { r.status = StartStatus::kFailed; };
  generator.set_poll_hook([&] { failing.Tick(); });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ExpectSameAsInProcess(p, got);
  EXPECT_EQ(generator.reports().back().starts_by_worker.at("failing"), 4);
  EXPECT_EQ(got.best.status, StartStatus::kFailed);
}

TEST(DistributedQueryGenerator, RefusesBadOptionsAndSamplesTheObjectiveDoesNotUse) {
  bus::Bus bus(Memq());
  DistributedQueryGeneratorOptions bad;
  bad.heartbeat_timeout_seconds = 0.0;
  EXPECT_THROW(DistributedQueryGenerator(&bus, kSession, bad), std::invalid_argument);
  DistributedQueryGeneratorOptions many;
  many.scoring_cores = DistributedQueryGeneratorOptions::kMaxScoringCores + 1;
  std::string why;
  EXPECT_FALSE(many.IsValid(&why));
  EXPECT_NE(why.find("scoring_cores"), std::string::npos) << why;
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  const Eigen::MatrixXd copy = p.samples;  // equal values, but not the objective's matrix
  generator.set_samples(&copy);
  EXPECT_THROW(generator.Generate(p.problem, p.options, 0), std::logic_error);
  EXPECT_THROW(generator.Generate(p.problem, p.options, -1), std::logic_error);
  generator.set_samples(&p.samples);
  EXPECT_THROW(generator.Generate(p.problem, p.options, -1), std::invalid_argument);
}

}  // namespace
}  // namespace dempref
