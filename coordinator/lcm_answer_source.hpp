#pragma once
// AnswerSource over LCM: Ask() publishes the query as query_t (features, answer model and the
// options' trajectories for display), re-publishes it until an answer_t for it arrives, and
// returns the first valid answer. Every answer_t of this session is acknowledged with
// answer_ack_t (duplicates and late resends included, so interfaces stop resending); answers of
// other sessions are dropped and counted, never acknowledged (they belong to someone else).
//
// Threads: single-threaded; the subscription stays active between Ask() calls, so an answer resent
// while the coordinator is optimising the next query is still acknowledged whenever the bus is
// pumped (the generator and Pump() do that).

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "bus/bus.hpp"
#include "session/session.hpp"

namespace dempref {

struct LcmAnswerSourceOptions {
  double republish_seconds = 1.0;  // query_t re-sent while unanswered
  double timeout_seconds = 0.0;  // Ask() throws after this long without an answer; 0 = wait forever
  // The steady clock (seconds) both are measured on; empty = SteadyNow(). Tests inject one they
  // advance.
  std::function<double()> clock;
  bool IsValid(std::string* why) const;
};

struct LcmAnswerSourceStats {
  int64_t queries_published = 0;  // first publications (re-publications not counted)
  int64_t answers_accepted = 0;
  int64_t answers_duplicate = 0;  // acknowledged again (already stored)
  int64_t answers_refused = 0;  // acknowledged with accepted = false (unknown query, wrong answer)
  int64_t answers_other_session = 0;
  // Per answer that a next query followed: seconds on this process's steady clock from the
  // answer's acceptance (journaled) to the first publication of the next query.
  std::vector<double> answer_to_next_query_seconds;
};

class LcmAnswerSource : public AnswerSource {
 public:
  // bus must outlive the source. The domain (name and options) makes the display geometry.
  LcmAnswerSource(bus::Bus* bus, int64_t session_id, const std::string& domain,
                  const nlohmann::json& domain_options, LcmAnswerSourceOptions options = {});
  ~LcmAnswerSource() override;
  LcmAnswerSource(const LcmAnswerSource&) = delete;
  LcmAnswerSource& operator=(const LcmAnswerSource&) = delete;

  // Publishes the query and pumps the bus until it is answered. Throws std::runtime_error on the
  // timeout; a poll hook may throw to abort.
  Answer Ask(const ShownQuery& query) override;

  // Called on every pump step inside Ask(); throw from it to abort (e.g. on SIGTERM).
  void set_poll_hook(std::function<void()> hook) { poll_hook_ = std::move(hook); }
  // Called once per query, just before it is first published.
  void set_on_ask(std::function<void(const ShownQuery&)> hook) { on_ask_ = std::move(hook); }
  // Called with each valid answer before it is stored and acknowledged (the session journals it
  // there, so an acknowledged answer is on disk). When it throws, the answer is neither stored
  // nor acknowledged (the interface resends it) and the exception leaves Ask().
  void set_on_accept(std::function<void(int64_t query_id, const Answer&)> hook) {
    on_accept_ = std::move(hook);
  }
  // Work to do while Ask() waits (the speculative next query): called instead of an idle wait
  // until it returns false; it must pump the bus itself when it runs long (the generator does).
  void set_idle_work(std::function<bool()> work) { idle_work_ = std::move(work); }
  // An answer stored by an earlier run of this session (resumed from its journal): a resend of
  // it is acknowledged as already stored.
  void RestoreAnswered(int64_t query_id, const Answer& answer) { answered_[query_id] = answer; }

  const LcmAnswerSourceStats& stats() const { return stats_; }
  nlohmann::json StatsJson() const;
  // The query_t Ask() publishes for `query` (public for tests and the bench).
  dempref_lcm::query_t MakeQueryMessage(const ShownQuery& query) const;

 private:
  struct Pending {
    int64_t query_id;
    AnswerModel model;
    int num_options;
    std::optional<Answer> answer;
  };
  void OnAnswer(const dempref_lcm::answer_t& msg);
  void Ack(const dempref_lcm::answer_t& msg, bool accepted, const std::string& message);

  bus::Bus* bus_;
  const int64_t session_id_;
  std::unique_ptr<Domain> domain_;
  std::unique_ptr<DomainWorkspace> workspace_;
  LcmAnswerSourceOptions options_;
  std::optional<Pending> pending_;
  std::map<int64_t, Answer> answered_;  // query_id -> stored answer
  std::function<void()> poll_hook_;
  std::function<void(const ShownQuery&)> on_ask_;
  std::function<void(int64_t, const Answer&)> on_accept_;
  std::function<bool()> idle_work_;
  bus::Bus::SubscriptionId subscription_ = 0;
  LcmAnswerSourceStats stats_;
  double last_accepted_ = -1.0;  // steady time of the last accepted answer; -1 = measured
};

}  // namespace dempref
