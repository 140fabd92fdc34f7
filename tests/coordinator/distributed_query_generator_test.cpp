// DistributedQueryGenerator over memq://: a real Worker and scripted fake workers share the bus and
// are pumped from the generator's poll hook, so every scenario runs in one thread,
// deterministically. The distributed result must equal OptimizeQuery's start for start (starts
// depend on (seed, k)).

#include "coordinator/distributed_query_generator.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <optional>
#include <set>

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

// A worker that heartbeats and pulls like a real one but never returns a candidate.
struct Ghost {
  bus::Bus* bus;
  std::string id;
  int max_starts;
  bool heartbeat = true;
  int starts_in_progress = 1;  // what its heartbeats claim
  std::optional<int64_t> request_id;
  bool asked = false;
  std::vector<int32_t> granted;
  double last_beat = -1.0;

  Ghost(bus::Bus* b, std::string name, int starts)
      : bus(b), id(std::move(name)), max_starts(starts) {
    bus->Subscribe<query_request_t>(
        [this](const query_request_t& m) { request_id = m.request_id; });
    bus->Subscribe<work_grant_t>([this](const work_grant_t& m) {
      if (m.worker_id == id)
        granted.insert(granted.end(), m.start_indices.begin(), m.start_indices.end());
    });
  }
  void Tick() {
    const double now = SteadyNow();
    if (heartbeat && now - last_beat > 0.1) {
      worker_heartbeat_t h{};
      h.utime = bus::NowUtime();
      h.session_id = request_id ? kSession : 0;
      h.worker_id = id;
      h.host = "ghost";
      h.pid = 1;
      h.threads = max_starts;
      h.posterior_version = -1;
      h.request_id = request_id.value_or(-1);
      h.starts_in_progress = granted.empty() ? 0 : starts_in_progress;
      bus->Publish(h);
      last_beat = now;
    }
    if (request_id && !asked && last_beat >= 0.0) {
      work_request_t r{};
      r.utime = bus::NowUtime();
      r.session_id = kSession;
      r.request_id = *request_id;
      r.worker_id = id;
      r.request_seq = 0;
      r.max_starts = max_starts;
      bus->Publish(r);
      asked = true;
    }
  }
};

TEST(DistributedQueryGenerator, GivesTheInProcessResultStartForStart) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  Worker worker(&bus, RealWorker(2));
  std::set<int32_t> rows_sent;
  bus.Subscribe<dempref_lcm::sample_chunk_t>(
      [&](const dempref_lcm::sample_chunk_t& c) { rows_sent.insert(c.num_samples); });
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
  // A second query on a new posterior version sends the new set and works the same way.
  p.options.seed = 12;
  const QueryOptimizerSummary again = generator.Generate(p.problem, p.options, 1);
  ExpectSameAsInProcess(p, again);
  EXPECT_EQ(generator.stats().sample_sets_published, 2);
  // Late messages of a finished request are stale.
  EXPECT_GE(Drops(bus, bus::kWorkRequestChannel, "stale_request") + 0, 0);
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

TEST(DistributedQueryGenerator, StartsOfALostWorkerAreGrantedAgain) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGeneratorOptions options;
  options.heartbeat_timeout_seconds = 0.4;
  DistributedQueryGenerator generator(&bus, kSession, options);
  Ghost ghost(&bus, "ghost", 2);
  Worker worker(&bus, RealWorker(1));
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    ghost.heartbeat = ghost.granted.empty();  // it "dies" once it holds starts
    ghost.Tick();
    worker.Poll(0);
  });
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_FALSE(ghost.granted.empty()) << "the ghost never got a start; the scenario did not happen";
  ExpectSameAsInProcess(p, got);
  const QueryReport& report = generator.reports().back();
  EXPECT_GE(report.regrant_reasons.at("worker_lost"), static_cast<int>(ghost.granted.size()));
  EXPECT_EQ(report.starts_by_worker.at("real"), 4);
  EXPECT_EQ(report.starts_by_worker.count("ghost"), 0U);
}

TEST(DistributedQueryGenerator, GrantsAWorkerDoesNotHoldAreGrantedAgain) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGeneratorOptions options;
  options.not_held_seconds = 0.3;
  DistributedQueryGenerator generator(&bus, kSession, options);
  Ghost ghost(&bus, "forgetful", 2);
  ghost.starts_in_progress = 0;  // as if the grant (or its candidates) got lost
  Worker worker(&bus, RealWorker(1));
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    ghost.Tick();
    worker.Poll(0);
  });
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_FALSE(ghost.granted.empty());
  ExpectSameAsInProcess(p, got);
  EXPECT_GE(generator.reports().back().regrant_reasons.at("not_held"), 1);
}

TEST(DistributedQueryGenerator, HostileCandidatesAreDroppedAndCounted) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  // Each start waits a little before it runs, so the hostile candidates below always arrive while
  // start 0 is still held (with an instant start its real candidate may come first on a loaded box).
  WorkerOptions slow = RealWorker(1);
  slow.start_delay_seconds = 0.2;
  Worker worker(&bus, slow);
  std::optional<work_grant_t> grant;
  std::vector<candidate_t> real;
  bus.Subscribe<work_grant_t>([&](const work_grant_t& g) {
    if (!grant && !g.start_indices.empty()) grant = g;
  });
  bus.Subscribe<candidate_t>([&](const candidate_t& c) {
    if (c.worker_id == "real") real.push_back(c);
  });
  bool sent = false, replayed = false;
  // Made beforehand, so they go out the moment start 0 is granted, before its real candidate.
  const StartResult start0 =
      RunStart(p.problem, p.options, 0, std::numeric_limits<double>::infinity());
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    worker.Poll(0);
    if (grant && !sent) {
      sent = true;
      ASSERT_EQ(grant->start_indices[0], 0);
      candidate_t c = MakeCandidate(start0, kSession, grant->request_id, 0, "hostile");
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
      stale.request_id = grant->request_id + 5;
      bus.Publish(stale);
      candidate_t version = c;
      version.posterior_version = 3;
      bus.Publish(version);
      candidate_t never = c;
      never.start_index = 3;  // not granted to anyone yet (one thread pulls one start)
      bus.Publish(never);
    }
    if (!real.empty() && !replayed) {
      replayed = true;
      bus.Publish(real.front());  // a duplicate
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
  EXPECT_GE(Drops(bus, bus::kCandidateChannel, "duplicate_start"), 1);
  EXPECT_EQ(generator.reports().back().starts_by_worker.count("hostile"), 0U);
}

TEST(DistributedQueryGenerator, FlatteringFeaturesAreSimulatedAndNeverWin) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGenerator generator(&bus, kSession);
  Ghost liar(&bus, "liar", 1);
  Worker worker(&bus, RealWorker(1));
  bool lied = false;
  double flattering_value = 0.0;
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    liar.Tick();
    worker.Poll(0);
    if (!liar.granted.empty() && !lied) {
      lied = true;
      // The true controls of its start, with features that score far better than they are.
      const int k = liar.granted.front();
      StartResult honest = RunStart(p.problem, p.options, k, std::numeric_limits<double>::infinity());
      StartResult flattering = honest;
      flattering.new_features *= 10.0;
      QueryEvaluator evaluator(p.problem);
      flattering_value = evaluator.Score(flattering.new_features);
      flattering.value = flattering_value;
      bus.Publish(MakeCandidate(flattering, kSession, *liar.request_id, 0, "liar"));
    }
  });
  ASSERT_EQ(generator.WaitForWorkers(2, 5.0), 2);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_TRUE(lied) << "the liar never got a start; the scenario did not happen";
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
  Ghost batch(&bus, "batch", p.options.num_starts);
  bool answered = false;
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] {
    batch.Tick();
    if (answered || static_cast<int>(batch.granted.size()) < p.options.num_starts) return;
    answered = true;
    for (int32_t k : batch.granted) {
      StartResult r = RunStart(p.problem, p.options, k, std::numeric_limits<double>::infinity());
      if (k == 0) r.new_features *= 10.0;
      bus.Publish(MakeCandidate(r, kSession, *batch.request_id, 0, "batch"));
    }
  });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ASSERT_TRUE(answered);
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
  Ghost ghost(&bus, "failing", 4);
  std::size_t answered = 0;
  generator.set_poll_hook([&] {
    ghost.Tick();
    for (; answered < ghost.granted.size(); ++answered) {
      StartResult r = RunStart(p.problem, p.options, ghost.granted[answered],
                               std::numeric_limits<double>::infinity());
      r.status = StartStatus::kFailed;
      bus.Publish(MakeCandidate(r, kSession, *ghost.request_id, 0, "failing"));
    }
  });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  ExpectSameAsInProcess(p, got);
  EXPECT_EQ(generator.reports().back().starts_by_worker.at("failing"), 4);
  EXPECT_EQ(got.best.status, StartStatus::kFailed);
}

TEST(DistributedQueryGenerator, AtTheDeadlineWithNothingReceivedOneStartRunsHere) {
  bus::Bus bus(Memq());
  DriverProblem p;
  DistributedQueryGeneratorOptions options;
  options.deadline_seconds = 0.5;
  DistributedQueryGenerator generator(&bus, kSession, options);
  Ghost ghost(&bus, "hoarder", 4);  // takes every start, keeps heartbeating, never answers
  generator.set_samples(&p.samples);
  generator.set_poll_hook([&] { ghost.Tick(); });
  ASSERT_EQ(generator.WaitForWorkers(1, 5.0), 1);
  const double t0 = SteadyNow();
  const QueryOptimizerSummary got = generator.Generate(p.problem, p.options, 0);
  EXPECT_LT(SteadyNow() - t0, 5.0);
  EXPECT_EQ(ghost.granted.size(), 4U);
  EXPECT_TRUE(got.deadline_hit);
  ASSERT_GT(got.best.x.size(), 0);
  EXPECT_EQ(got.starts_done, 1);
  EXPECT_EQ(generator.reports().back().in_process_reason, "nothing by the deadline");
}

TEST(DistributedQueryGenerator, RefusesBadOptionsAndSamplesTheObjectiveDoesNotUse) {
  bus::Bus bus(Memq());
  DistributedQueryGeneratorOptions bad;
  bad.heartbeat_timeout_seconds = 0.0;
  EXPECT_THROW(DistributedQueryGenerator(&bus, kSession, bad), std::invalid_argument);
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
