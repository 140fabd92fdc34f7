#pragma once
// What dempref-web shows and accepts, as a pure state machine (workers/session_tracker's habit):
// the open query with its page geometry, the answer given to it and what the coordinator said, the
// session's progress. The HTTP side posts answers through it and reads it; the LCM side feeds it
// queries and acknowledgements. No locks, no clock, no I/O: WebServer serialises the calls.
//
// One answer per query, whoever posts it: the first valid post wins; a second post for the same
// query (another tab, a reload, a double click) is refused with the answer already given, so the
// coordinator never sees two answers from this interface.

#include <cstdint>
#include <deque>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "interface/interface_client.hpp"
#include "learning/answer_model.hpp"

namespace dempref {

// Where an answer is on its way to the coordinator.
enum class WebAnswerStatus {
  kSending,  // posted and valid; published and resent until the coordinator acknowledges it
  kSaved,    // the coordinator stored it (answer_ack_t accepted)
  kRefused,  // the coordinator refused it for good (message says why)
};
const char* ToString(WebAnswerStatus status);

struct WebAnswerRecord {
  int64_t query_id = -1;
  Answer answer;  // option indices, best first (display order)
  WebAnswerStatus status = WebAnswerStatus::kSending;
  std::string message;
  nlohmann::json query;  // what was asked: domain, answer model, the options' features
};

// The verdict on one posted answer: the HTTP status and JSON body to reply with, and the answer to
// publish when it was accepted.
struct WebPostVerdict {
  int http_status = 500;
  nlohmann::json body;
  std::optional<Answer> publish;  // set only for the first valid answer to the open query
};

class WebState {
 public:
  // Answers kept in the history shown on the page (the newest).
  static constexpr std::size_t kMaxHistory = 200;

  // A new query to show. `page_query` is what GET /api/query returns (PageQueryBuilder). A query of
  // another session clears the answers of the previous one.
  void SetQuery(const ReceivedQuery& query, nlohmann::json page_query);
  // The coordinator's acknowledgement of our answer to query_id.
  void OnAck(int64_t query_id, bool accepted, const std::string& message);
  // The answer to query_id could not be published at all (e.g. the bus refused it).
  void OnSendFailed(int64_t query_id, const std::string& message);
  // The session's progress (session_status_t as JSON); ignored for a session other than the
  // current query's.
  void SetSessionStatus(int64_t session_id, nlohmann::json status);
  // The session said it is done: no query is open any more.
  void SetDone();
  // The "learned so far" panel (LearningView::Json), passed through to the page.
  void SetLearning(nlohmann::json learning);
  // The person's demonstrations (TrajectoryToJson each), for the download and the final view.
  void SetDemonstrations(nlohmann::json demonstrations);
  // "What the robot does now", once the session is done: `status` is "computing", "ready" or
  // "failed: why"; `view` (GET /api/final) holds the robot's and the demonstration's geometry,
  // `robot` the robot's trajectory and the weights it was best for (for the download).
  void SetFinal(const std::string& status, nlohmann::json view = nullptr,
                nlohmann::json robot = nullptr);
  const std::string& FinalText() const { return final_text_; }

  // Checks a posted answer (the request body) against the open query: JSON, its fields, the
  // session and query it names, the answer model's rules, and that this query has no answer yet.
  WebPostVerdict PostAnswer(const std::string& body);

  // The small state every page follows (GET /api/state and each server-sent event).
  nlohmann::json StateJson() const;
  // GET /api/result, the page's download: the session, every query answered here with its
  // options' features and the answer, and the learning panel's figures.
  nlohmann::json ResultJson() const;
  // GET /api/query: the open (or last) query with its geometry; "null" before the first query.
  const std::string& PageQueryText() const { return page_query_text_; }
  // Bumped on every change, so followers know when to send the state again.
  int64_t version() const { return version_; }
  const ReceivedQuery* query() const { return query_ ? &*query_ : nullptr; }
  bool done() const { return done_; }
  // The record of query_id's answer, or null.
  const WebAnswerRecord* Find(int64_t query_id) const;

 private:
  WebAnswerRecord* FindMutable(int64_t query_id);

  std::optional<ReceivedQuery> query_;
  std::string page_query_text_ = "null";
  std::deque<WebAnswerRecord> answers_;  // oldest first
  nlohmann::json status_;                // null until the session reports
  nlohmann::json learning_;              // null until something is learned
  nlohmann::json demonstrations_ = nlohmann::json::array();
  std::string final_status_ = "none";
  std::string final_text_ = "null";  // GET /api/final
  nlohmann::json robot_;             // the robot's trajectory under the learned mean
  bool done_ = false;
  int64_t version_ = 0;
};

}  // namespace dempref
