// The worker over memq://, with the test playing the coordinator on the same bus: it follows a
// session, pulls starts for its free threads, returns the in-process candidates, ignores stale and
// foreign traffic, cancels starts of an older request and asks for missing samples.

#include "workers/worker.hpp"

#include <gtest/gtest.h>

#include <functional>
#include <limits>
#include <set>

#include "../service/service_fixtures.hpp"
#include "bus/ids.hpp"

namespace dempref {
namespace {

using namespace dempref_lcm;
using testing::DriverProblem;

constexpr int64_t kSession = 0x5151;

using testing::Memq;

// The coordinator's side of the conversation, recorded.
struct FakeCoordinator {
  bus::Bus* bus;
  bus::SampleSetSender sender;
  std::vector<work_request_t> requests;
  std::vector<candidate_t> candidates;
  std::vector<worker_heartbeat_t> beats;
  std::vector<sample_resend_t> resends;

  explicit FakeCoordinator(bus::Bus* b, int64_t session = kSession) : bus(b), sender(b, session) {
    bus->Subscribe<work_request_t>([this](const work_request_t& m) { requests.push_back(m); });
    bus->Subscribe<candidate_t>([this](const candidate_t& m) { candidates.push_back(m); });
    bus->Subscribe<worker_heartbeat_t>([this](const worker_heartbeat_t& m) { beats.push_back(m); });
    bus->Subscribe<sample_resend_t>([this](const sample_resend_t& m) { resends.push_back(m); });
  }
  void Status(const std::string& state, int64_t session = kSession) {
    session_status_t m{};
    m.utime = bus::NowUtime();
    m.session_id = session;
    m.domain = "driver";
    m.state = state;
    m.num_queries = 1;
    m.posterior_version = 0;
    bus->Publish(m);
  }
  // The session is generating, and version 0's samples are out.
  void Generate(const Eigen::MatrixXd& samples) {
    Status("generating");
    sender.SetSamples(0, samples);
    sender.PublishAll();
  }
  query_request_t Request(const DriverProblem& p, int64_t request_id, int64_t version,
                          int64_t session = kSession) {
    return MakeQueryRequest(p.problem, p.options, session, request_id, version, sender.checksum(),
                            static_cast<int>(p.samples.rows()), 0);
  }
  void Grant(const std::string& worker, int64_t request_id, int64_t seq,
             std::vector<int32_t> starts, int64_t session = kSession) {
    work_grant_t g{};
    g.utime = bus::NowUtime();
    g.session_id = session;
    g.request_id = request_id;
    g.worker_id = worker;
    g.request_seq = seq;
    g.start_indices = std::move(starts);
    g.starts_remaining = 0;
    bus->Publish(g);
  }
};

bool PumpUntil(Worker& worker, const std::function<bool()>& done, double seconds = 20.0) {
  const double end = SteadyNow() + seconds;
  while (!done()) {
    if (SteadyNow() > end) return false;
    worker.Poll(10);
  }
  return true;
}

int64_t Drops(const bus::Bus& bus, const char* channel, const std::string& reason) {
  const auto c = bus.Counters(channel);
  const auto it = c.drops.find(reason);
  return it == c.drops.end() ? 0 : it->second;
}

WorkerOptions Options(int threads) {
  WorkerOptions o;
  o.worker_id = "w-test";
  o.threads = threads;
  o.heartbeat_seconds = 0.1;
  return o;
}

TEST(Worker, RunsGrantedStartsAndReturnsTheInProcessCandidates) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  Worker worker(&bus, Options(2));
  DriverProblem p;
  coordinator.Generate(p.samples);
  bus.Publish(coordinator.Request(p, 0, 0));
  ASSERT_TRUE(PumpUntil(worker, [&] { return !coordinator.requests.empty(); }));
  const work_request_t first = coordinator.requests.front();
  EXPECT_EQ(first.worker_id, "w-test");
  EXPECT_EQ(first.request_id, 0);
  EXPECT_EQ(first.max_starts, 2);  // one per free thread
  coordinator.Grant("w-test", 0, first.request_seq, {0, 3});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() >= 2; }));
  for (const candidate_t& c : coordinator.candidates) {
    EXPECT_EQ(c.session_id, kSession);
    EXPECT_EQ(c.request_id, 0);
    EXPECT_EQ(c.posterior_version, 0);
    const StartResult here =
        RunStart(p.problem, p.options, c.start_index, std::numeric_limits<double>::infinity());
    EXPECT_EQ(std::vector<double>(here.x.data(), here.x.data() + here.x.size()), c.x)
        << "start " << c.start_index;
    EXPECT_EQ(here.value, c.objective);
  }
  // Freed threads pull again, under a new seq (a request still without its grant would go again
  // under its own).
  ASSERT_TRUE(PumpUntil(
      worker, [&] { return coordinator.requests.back().request_seq > first.request_seq; }));

  // The same grant again, a seq it never sent, another session's grant, another worker's grant.
  coordinator.Grant("w-test", 0, first.request_seq, {0, 3});
  coordinator.Grant("w-test", 0, 1000000, {1});
  coordinator.Grant("w-test", 0, coordinator.requests.back().request_seq, {2}, kSession + 1);
  coordinator.Grant("someone-else", 0, coordinator.requests.back().request_seq, {2});
  // memq delivers in order: once this last one is dropped, the worker has seen all four.
  coordinator.Grant("w-test", 0, coordinator.requests.back().request_seq, {2}, kSession + 2);
  ASSERT_TRUE(
      PumpUntil(worker, [&] { return Drops(bus, bus::kWorkGrantChannel, "other_session") >= 2; }));
  EXPECT_EQ(worker.stats().starts_received, 2);  // only the first grant's two starts were taken
  EXPECT_EQ(coordinator.candidates.size(), 2U);
  EXPECT_EQ(Drops(bus, bus::kWorkGrantChannel, "duplicate_grant"), 1);
  EXPECT_EQ(Drops(bus, bus::kWorkGrantChannel, "unknown_seq"), 1);
  EXPECT_EQ(Drops(bus, bus::kWorkGrantChannel, "other_session"), 2);
  // The next heartbeat after the starts (twice a second) tells the coordinator so.
  ASSERT_TRUE(PumpUntil(worker, [&] {
    return !coordinator.beats.empty() && coordinator.beats.back().starts_done_total >= 2;
  }));
  const worker_heartbeat_t& beat = coordinator.beats.back();
  EXPECT_EQ(beat.session_id, kSession);
  EXPECT_EQ(beat.threads, 2);
  EXPECT_EQ(beat.starts_done_total, 2);
  EXPECT_TRUE(beat.samples_complete);
  EXPECT_EQ(worker.stats().starts_done, 2);
}

TEST(Worker, ANewerRequestCancelsTheStartsOfTheOlderOne) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  Worker worker(&bus, Options(1));
  DriverProblem p;
  p.options.max_evaluations_per_start = 400;
  p.options.relative_tolerance = 0.0;
  p.options.search_samples = 0;  // long starts: all 2,000 samples
  coordinator.Generate(p.samples);
  bus.Publish(coordinator.Request(p, 0, 0));
  ASSERT_TRUE(PumpUntil(worker, [&] { return !coordinator.requests.empty(); }));
  coordinator.Grant("w-test", 0, coordinator.requests.back().request_seq, {0, 1, 2, 3});
  ASSERT_TRUE(PumpUntil(worker, [&] { return worker.stats().starts_received == 4; }));
  const std::size_t before = coordinator.candidates.size();
  coordinator.sender.SetSamples(1, p.samples);
  coordinator.sender.PublishAll();
  bus.Publish(coordinator.Request(p, 1, 1));
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.requests.back().request_id == 1; }));
  // Until each of the 4 old starts is done or cancelled (no guess of how long that takes).
  ASSERT_TRUE(PumpUntil(
      worker, [&] { return worker.stats().starts_done + worker.stats().starts_cancelled >= 4; }));
  std::size_t old = 0;
  for (const auto& c : coordinator.candidates) old += c.request_id == 0 ? 1 : 0;
  EXPECT_LE(old, before + 1);  // at most the start that was finishing
  EXPECT_GE(worker.stats().starts_cancelled, 2);
  // A re-publication of the old request is stale now.
  bus.Publish(coordinator.Request(p, 0, 0));
  ASSERT_TRUE(PumpUntil(
      worker, [&] { return Drops(bus, bus::kQueryRequestChannel, "stale_request") > 0; }));
  EXPECT_EQ(Drops(bus, bus::kQueryRequestChannel, "stale_request"), 1);
}

TEST(Worker, FollowsOneSessionUntilItIsDone) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  bus::SampleSetSender other_sender(&bus, kSession + 1);
  Worker worker(&bus, Options(1));
  DriverProblem p;
  coordinator.Status("generating");
  ASSERT_TRUE(PumpUntil(worker, [&] { return worker.session_id() == kSession; }));
  other_sender.SetSamples(0, p.samples);
  other_sender.PublishAll();
  bus.Publish(
      MakeQueryRequest(p.problem, p.options, kSession + 1, 0, 0, other_sender.checksum(), 2000, 0));
  ASSERT_TRUE(PumpUntil(
      worker, [&] { return Drops(bus, bus::kQueryRequestChannel, "other_session") > 0; }));
  EXPECT_TRUE(coordinator.requests.empty());
  coordinator.Status("done");
  ASSERT_TRUE(PumpUntil(worker, [&] { return worker.session_id() == 0; }));
  other_sender.PublishAll();
  bus.Publish(
      MakeQueryRequest(p.problem, p.options, kSession + 1, 0, 0, other_sender.checksum(), 2000, 0));
  ASSERT_TRUE(PumpUntil(
      worker, [&] { return !coordinator.requests.empty(); }, 5.0));
  EXPECT_EQ(coordinator.requests.back().session_id, kSession + 1);
  EXPECT_EQ(worker.session_id(), kSession + 1);
}

TEST(Worker, ARequestItCannotRunIsRefusedAndNotPulled) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  Worker worker(&bus, Options(1));
  DriverProblem p;
  coordinator.Generate(p.samples);
  auto request = coordinator.Request(p, 0, 0);
  request.objective_kind = "mystery_objective";
  bus.Publish(request);
  // Until a heartbeat says so (it comes after the refusal); then nothing was pulled.
  ASSERT_TRUE(PumpUntil(worker, [&] {
    return !coordinator.beats.empty() &&
           coordinator.beats.back().status.find("cannot run") != std::string::npos;
  }));
  EXPECT_TRUE(coordinator.requests.empty());
  EXPECT_EQ(Drops(bus, bus::kQueryRequestChannel, "cannot_run"), 1);
  ASSERT_FALSE(coordinator.beats.empty());
  EXPECT_NE(coordinator.beats.back().status.find("cannot run"), std::string::npos)
      << coordinator.beats.back().status;
  EXPECT_EQ(worker.stats().requests_rejected, 1);
}

TEST(Worker, AsksForTheSampleSetItMissed) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  WorkerOptions options = Options(1);
  options.chunk_loss = 0.5;  // half of what arrives is dropped on purpose
  options.seed = 3;
  Worker worker(&bus, options);
  DriverProblem p;
  coordinator.Status("generating");
  ASSERT_TRUE(PumpUntil(worker, [&] { return worker.session_id() == kSession; }));
  coordinator.sender.SetSamples(0, p.samples);
  bus.Publish(coordinator.Request(p, 0, 0));  // before any chunk: the worker must ask for all
  ASSERT_TRUE(PumpUntil(
      worker, [&] { return !coordinator.requests.empty(); }, 20.0));
  EXPECT_FALSE(coordinator.resends.empty());
  EXPECT_TRUE(coordinator.resends.front().request_all);
  EXPECT_GT(worker.stats().chunks_dropped_on_purpose, 0);
  EXPECT_EQ(worker.stats().sample_sets_completed, 1);
}

// Grants `starts` for the worker's first work request, once the request and the sample set are out.
void GrantFirstPull(Worker& worker, FakeCoordinator& coordinator, const DriverProblem& p,
                    std::vector<int32_t> starts) {
  coordinator.Generate(p.samples);
  coordinator.bus->Publish(coordinator.Request(p, 0, 0));
  ASSERT_TRUE(PumpUntil(worker, [&] { return !coordinator.requests.empty(); }));
  coordinator.Grant("w-test", 0, coordinator.requests.front().request_seq, std::move(starts));
}

void ExpectInProcessCandidates(const FakeCoordinator& coordinator, const DriverProblem& p) {
  for (const candidate_t& c : coordinator.candidates) {
    const StartResult here =
        RunStart(p.problem, p.options, c.start_index, std::numeric_limits<double>::infinity());
    EXPECT_EQ(std::vector<double>(here.x.data(), here.x.data() + here.x.size()), c.x)
        << "start " << c.start_index;
  }
}

TEST(Worker, RunsItsStartsOnTheExecutorKeepingToItsThreads) {
  Executor executor;
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  Worker worker(&bus, Options(1), &executor);
  EXPECT_EQ(executor.threads(), 1);  // made up front, before any grant
  DriverProblem p;
  // More starts than threads (a grant may hold more than was asked for): one drain run takes
  // them one after another, so the executor is never asked for a second thread.
  GrantFirstPull(worker, coordinator, p, {0, 1, 2});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() >= 3; }));
  EXPECT_EQ(executor.threads(), 1);
  EXPECT_EQ(worker.stats().starts_done, 3);
  ExpectInProcessCandidates(coordinator, p);
}

TEST(Worker, WhenThreadsAreRefusedItsStartsWaitForTheOnesThereAre) {
  Executor executor(1);  // refuses the worker's second thread
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  Worker worker(&bus, Options(2), &executor);
  EXPECT_EQ(executor.threads(), 1);
  DriverProblem p;
  GrantFirstPull(worker, coordinator, p, {0, 1});
  EXPECT_EQ(coordinator.requests.front().max_starts, 2);  // it still pulls for two threads
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() >= 2; }));
  EXPECT_EQ(worker.stats().starts_done, 2);
  ExpectInProcessCandidates(coordinator, p);
}

TEST(Worker, ShutsDownWithStartsNoThreadHasBegun) {
  Executor executor(0);  // no thread at all: the starts stay queued
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  {
    Worker worker(&bus, Options(2), &executor);
    DriverProblem p;
    GrantFirstPull(worker, coordinator, p, {0, 1});
    ASSERT_TRUE(PumpUntil(worker, [&] { return worker.stats().starts_received == 2; }));
    EXPECT_TRUE(coordinator.candidates.empty());
  }  // the destructor takes its drain runs back from the executor rather than wait for a thread
  EXPECT_EQ(executor.threads(), 0);
}

TEST(Worker, AStartGrantedAgainAfterItsCandidateWentOutGetsTheSameCandidateAgain) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  Worker worker(&bus, Options(1));
  DriverProblem p;
  GrantFirstPull(worker, coordinator, p, {2});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 1; }));
  const int64_t first_seq = coordinator.requests.front().request_seq;
  // Its heartbeat names the start as sent, under the grant it came in: a coordinator without
  // the candidate knows it was lost, without waiting.
  ASSERT_TRUE(PumpUntil(worker, [&] {
    return !coordinator.beats.empty() && coordinator.beats.back().num_sent_starts;
  }));
  EXPECT_EQ(coordinator.beats.back().sent_starts, std::vector<int32_t>{2});
  EXPECT_EQ(coordinator.beats.back().last_grant_seq, first_seq);
  ASSERT_TRUE(
      PumpUntil(worker, [&] { return coordinator.requests.back().request_seq > first_seq; }));
  // The coordinator never got the candidate (lost on the way) and grants start 2 again: the
  // worker sends what it found instead of running it again or ignoring the grant.
  const int64_t second_seq = coordinator.requests.back().request_seq;
  coordinator.Grant("w-test", 0, second_seq, {2});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 2; }));
  const candidate_t& once = coordinator.candidates[0];
  const candidate_t& again = coordinator.candidates[1];
  EXPECT_EQ(again.start_index, 2);
  EXPECT_EQ(again.request_id, once.request_id);
  EXPECT_EQ(again.x, once.x);
  EXPECT_EQ(again.objective, once.objective);
  EXPECT_EQ(again.features, once.features);
  // Still named once, now under the second grant.
  ASSERT_TRUE(
      PumpUntil(worker, [&] { return coordinator.beats.back().last_grant_seq == second_seq; }));
  EXPECT_EQ(coordinator.beats.back().sent_starts, std::vector<int32_t>{2});
  const WorkerStats stats = worker.stats();
  EXPECT_EQ(stats.candidates_resent, 1);
  EXPECT_EQ(stats.starts_received, 1);  // it ran the start once
  EXPECT_EQ(stats.starts_done, 1);
}

TEST(Worker, AWorkRequestWithoutItsGrantGoesAgainUnderItsOwnSeq) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  WorkerOptions options = Options(1);
  options.work_retry_seconds = 0.05;
  Worker worker(&bus, options);
  DriverProblem p;
  coordinator.Generate(p.samples);
  bus.Publish(coordinator.Request(p, 0, 0));
  // No grant comes (lost): the request goes again with the same seq, so a coordinator that did
  // answer it sends the same grant again rather than granting more starts.
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.requests.size() >= 3; }));
  for (const work_request_t& r : coordinator.requests)
    EXPECT_EQ(r.request_seq, coordinator.requests.front().request_seq);
  coordinator.Grant("w-test", 0, coordinator.requests.front().request_seq, {1});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 1; }));
  // Once answered, the next request is a new one.
  ASSERT_TRUE(PumpUntil(worker, [&] {
    return coordinator.requests.back().request_seq > coordinator.requests.front().request_seq;
  }));
}

TEST(Worker, ReadsARequestsDeadlineOnTheCoordinatorsClock) {
  query_request_t msg{};
  msg.utime = 1'000'000'000;  // the coordinator's wall clock, whatever ours says
  msg.deadline_utime = msg.utime + 2'500'000;
  EXPECT_DOUBLE_EQ(SteadyDeadlineOf(msg, 50.0), 52.5);
  msg.deadline_utime = 0;
  EXPECT_EQ(SteadyDeadlineOf(msg, 50.0), std::numeric_limits<double>::infinity());

  // A worker whose wall clock is an hour ahead still works for a request with 30 s left (read on
  // its own clock, the deadline would have passed and it would never pull).
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  WorkerOptions options = Options(1);
  options.clock_offset_seconds = 3600.0;
  Worker worker(&bus, options);
  DriverProblem p;
  coordinator.Generate(p.samples);
  query_request_t request = coordinator.Request(p, 0, 0);
  request.utime = bus::NowUtime();
  request.deadline_utime = request.utime + 30'000'000;
  bus.Publish(request);
  ASSERT_TRUE(PumpUntil(worker, [&] { return !coordinator.requests.empty(); }));
  coordinator.Grant("w-test", 0, coordinator.requests.front().request_seq, {0});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 1; }));
  EXPECT_NE(coordinator.candidates[0].status, candidate_t::STATUS_DEADLINE);
  ExpectInProcessCandidates(coordinator, p);
}

TEST(Worker, TheTestKnobsAreChecked) {
  std::string why;
  WorkerOptions o = Options(1);
  o.slowdown = 0.5;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("slowdown"), std::string::npos) << why;
  o.slowdown = 10.0;
  o.clock_offset_seconds = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("clock_offset_seconds"), std::string::npos) << why;
  o.clock_offset_seconds = -2.0;
  EXPECT_TRUE(o.IsValid(&why)) << why;
}

TEST(Worker, ASlowerWorkerFindsTheSameCandidates) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  WorkerOptions options = Options(1);
  options.slowdown = 3.0;
  Worker worker(&bus, options);
  DriverProblem p;
  GrantFirstPull(worker, coordinator, p, {0, 1});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 2; }));
  ExpectInProcessCandidates(coordinator, p);
}

// SIMULATION (docs/scaling.md): one real start, then every granted index gets that candidate
// back after the drawn wait, its objective evaluated on the request's own set.
TEST(Worker, SimulatedReplaysItsOneRealCandidateUnderEveryGrantedIndex) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  WorkerOptions options = Options(1);
  options.simulate = StartTimeDistribution::Fixed(0.0);
  Worker worker(&bus, options);
  DriverProblem p;
  GrantFirstPull(worker, coordinator, p, {2});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 1; }));
  const candidate_t real = coordinator.candidates.front();
  EXPECT_EQ(real.start_index, 2);
  ExpectInProcessCandidates(coordinator, p);  // the first start is computed for real
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.requests.size() >= 2; }));
  coordinator.Grant("w-test", 0, coordinator.requests.back().request_seq, {0, 1, 3});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 4; }));
  std::set<int> indices;
  for (std::size_t i = 1; i < coordinator.candidates.size(); ++i) {
    const candidate_t& c = coordinator.candidates[i];
    indices.insert(c.start_index);
    EXPECT_EQ(c.request_id, 0);
    EXPECT_EQ(c.x, real.x) << "start " << c.start_index;
    EXPECT_EQ(c.features, real.features) << "start " << c.start_index;
    EXPECT_EQ(c.objective, real.objective) << "start " << c.start_index;
  }
  EXPECT_EQ(indices, (std::set<int>{0, 1, 3}));

  // The next request, on another set: the same point, its objective on the new set, and no
  // second real start.
  DriverProblem q;
  q.samples = testing::UnitSamples(2000, 4, 99);
  q.objective = std::make_unique<QueryObjective>(ObjectiveKind::kInformationGain,
                                                 AnswerModel::kRanking, 5.0, 3, &q.samples);
  q.problem.objective = q.objective.get();
  coordinator.sender.SetSamples(1, q.samples);
  coordinator.sender.PublishAll();
  bus.Publish(coordinator.Request(q, 1, 1));
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.requests.back().request_id == 1; }));
  coordinator.Grant("w-test", 1, coordinator.requests.back().request_seq, {3});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 5; }));
  const candidate_t& next = coordinator.candidates.back();
  EXPECT_EQ(next.request_id, 1);
  EXPECT_EQ(next.start_index, 3);
  EXPECT_EQ(next.x, real.x);
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Eigen::MatrixXd features =
      Eigen::Map<const RowMajor>(real.features.data(), real.num_new_options, real.feature_dim);
  QueryEvaluator evaluator(q.problem);
  EXPECT_EQ(next.objective, evaluator.Score(features));
  EXPECT_NE(next.objective, real.objective);

  const WorkerStats stats = worker.stats();
  EXPECT_EQ(stats.real_starts_for_simulation, 1);
  EXPECT_EQ(stats.simulated_starts, 4);
  const nlohmann::json json = worker.StatsJson();
  EXPECT_TRUE(json.at("simulation").at("SIMULATION").get<bool>());
  EXPECT_EQ(json.at("simulation").at("simulated_starts").get<int>(), 4);
  // Its heartbeats say so too.
  ASSERT_TRUE(PumpUntil(worker, [&] {
    return !coordinator.beats.empty() &&
           coordinator.beats.back().status.rfind("SIMULATION: ", 0) == 0;
  }));
}

// A SIMULATED worker whose starts take an hour: they end only when something stops them.
WorkerOptions HourLongSimulated() {
  WorkerOptions options = Options(1);
  options.simulate = StartTimeDistribution::Fixed(3600.0);
  return options;
}

// Request 0: its one real start (0) done, then start 1 granted and running (the hour-long wait).
void RunAnHourLongSimulatedStart(Worker& worker, FakeCoordinator& coordinator,
                                 const DriverProblem& p) {
  GrantFirstPull(worker, coordinator, p, {0});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 1; }));
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.requests.size() >= 2; }));
  coordinator.Grant("w-test", 0, coordinator.requests.back().request_seq, {1});
  ASSERT_TRUE(PumpUntil(worker, [&] {
    return !coordinator.beats.empty() && coordinator.beats.back().starts_in_progress == 1 &&
           coordinator.beats.back().status == "SIMULATION: simulating starts";
  }));
}

TEST(Worker, ASimulatedStartIsCancelledByANewerRequest) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  Worker worker(&bus, HourLongSimulated());
  DriverProblem p;
  ASSERT_NO_FATAL_FAILURE(RunAnHourLongSimulatedStart(worker, coordinator, p));
  coordinator.sender.SetSamples(1, p.samples);
  coordinator.sender.PublishAll();
  bus.Publish(coordinator.Request(p, 1, 1));
  // The hour-long wait ends as soon as the newer request comes (the pump would wait an hour
  // otherwise and PumpUntil would fail).
  ASSERT_TRUE(PumpUntil(worker, [&] { return worker.stats().starts_cancelled == 1; }));
  for (const candidate_t& c : coordinator.candidates) EXPECT_NE(c.start_index, 1);
  EXPECT_EQ(worker.stats().simulated_starts, 0);
}

TEST(Worker, AWithdrawnRequestStopsItsStartsAtOnceAndItsOlderOnesStayStale) {
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  Worker worker(&bus, HourLongSimulated());
  DriverProblem p;
  ASSERT_NO_FATAL_FAILURE(RunAnHourLongSimulatedStart(worker, coordinator, p));
  // The same request again, its deadline its send time: withdrawn.
  query_request_t withdrawn = coordinator.Request(p, 0, 0);
  withdrawn.deadline_utime = withdrawn.utime;
  bus.Publish(withdrawn);
  // The hour-long start ends as soon as the withdrawal comes.
  ASSERT_TRUE(PumpUntil(worker, [&] { return worker.stats().starts_cancelled == 1; }));
  EXPECT_EQ(worker.stats().requests_withdrawn, 1);
  const std::size_t pulls = coordinator.requests.size();
  // Re-published as it was (a copy that was on its way): stale, not run again.
  bus.Publish(coordinator.Request(p, 0, 0));
  ASSERT_TRUE(PumpUntil(
      worker, [&] { return Drops(bus, bus::kQueryRequestChannel, "stale_request") == 1; }));
  // Nothing pulls for it: the next heartbeat says the worker runs nothing.
  const std::size_t beats = coordinator.beats.size();
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.beats.size() > beats + 1; }));
  EXPECT_EQ(coordinator.beats.back().starts_in_progress, 0);
  EXPECT_EQ(coordinator.requests.size(), pulls);
  // A newer request runs as usual.
  coordinator.sender.SetSamples(1, p.samples);
  coordinator.sender.PublishAll();
  bus.Publish(coordinator.Request(p, 1, 1));
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.requests.size() > pulls; }));
  EXPECT_EQ(coordinator.requests.back().request_id, 1);
}

TEST(Worker, SimulatedTimesAreDrawnPerSeedAndReported) {
  const auto d = StartTimeDistribution::Measured("test", {0.001, 0.002, 0.003, 0.004});
  bus::Bus bus(Memq());
  FakeCoordinator coordinator(&bus);
  WorkerOptions options = Options(1);
  options.simulate = d;
  options.seed = 5;
  Worker worker(&bus, options);
  DriverProblem p;
  GrantFirstPull(worker, coordinator, p, {0});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 1; }));
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.requests.size() >= 2; }));
  coordinator.Grant("w-test", 0, coordinator.requests.back().request_seq, {1, 2, 3});
  ASSERT_TRUE(PumpUntil(worker, [&] { return coordinator.candidates.size() == 4; }));
  // Each replayed candidate reports at least the time drawn for its index under this seed.
  for (std::size_t i = 1; i < 4; ++i) {
    const candidate_t& c = coordinator.candidates[i];
    EXPECT_GE(c.seconds, d.Draw(5, 0, c.start_index)) << "start " << c.start_index;
  }
}

}  // namespace
}  // namespace dempref
