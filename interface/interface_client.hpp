#pragma once
// The interface side of the protocol, shared by dempref-human (a simulated person) and
// dempref-terminal (a real one): follows one session (SessionFollower), hands each new query to a
// callback once, resends an answer until the coordinator acknowledges it, and notices when the
// session is done. Plus the text rendering the terminal shows (features table, trajectory sketch)
// and the parser that validates what a person types.

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <utility>

#include "bus/bus.hpp"
#include "learning/answer_model.hpp"
#include "service/session_follower.hpp"

namespace dempref {

struct InterfaceClientOptions {
  std::string interface_id;        // empty: bus::MakeProcessId()
  double resend_seconds = 0.5;     // answer_t re-sent until acknowledged
  double give_up_seconds = 120.0;  // an answer never acknowledged is dropped after this
  double session_timeout_seconds = 3.0;
  std::size_t max_pending = 64;  // unacknowledged answers kept at most (oldest dropped)
  bool IsValid(std::string* why) const;
};

// A query as an interface sees it, decoded.
struct ReceivedQuery {
  int64_t session_id = 0;
  int64_t query_id = -1;
  int64_t posterior_version = -1;
  int64_t utime = 0;  // query_t's send time, microseconds since the Unix epoch
  std::string domain;
  AnswerModel model = AnswerModel::kRanking;
  Eigen::MatrixXd features;  // num_options x F, display order
  nlohmann::json display;  // {"feature_names", "options": [trajectory + "viewer"]}; null if absent
};

struct InterfaceClientStats {
  int64_t queries_received = 0;
  int64_t answers_sent = 0;  // first sends
  int64_t answer_resends = 0;
  int64_t answers_acknowledged = 0;
  int64_t answers_refused = 0;
  int64_t answers_given_up = 0;
};

class InterfaceClient {
 public:
  // bus must outlive the client. Throws std::invalid_argument for invalid options.
  InterfaceClient(bus::Bus* bus, InterfaceClientOptions options);
  ~InterfaceClient();
  InterfaceClient(const InterfaceClient&) = delete;
  InterfaceClient& operator=(const InterfaceClient&) = delete;

  // Called once per new (session, query) of the session being served, from inside Poll().
  void set_on_query(std::function<void(const ReceivedQuery&)> callback) {
    on_query_ = std::move(callback);
  }
  // Called with (query_id, accepted, message) for each acknowledgement of one of our answers.
  void set_on_ack(std::function<void(int64_t, bool, const std::string&)> callback) {
    on_ack_ = std::move(callback);
  }

  // Sends the answer and resends it until acknowledged. Throws std::invalid_argument (with the
  // reason) when the answer does not fit the query.
  void SendAnswer(const ReceivedQuery& query, const Answer& answer);
  // Waits up to timeout_ms for messages, handles them and resends what is due.
  void Poll(int timeout_ms);
  // Handles what is queued and resends what is due, without waiting (for custom poll loops).
  void Service();
  int fileno() { return bus_->fileno(); }

  const std::string& id() const { return id_; }
  // True once a session served published state "done" or "stopped", and stays true if another
  // session is adopted later (its unacknowledged answers are dropped: the session will not
  // acknowledge them any more).
  bool session_done() const { return follower_.sessions_ended() > 0; }
  std::size_t pending_answers() const { return pending_.size(); }
  const InterfaceClientStats& stats() const { return stats_; }
  nlohmann::json StatsJson() const;

 private:
  struct PendingAnswer {
    dempref_lcm::answer_t msg;
    double first_sent = 0.0;
    double last_sent = 0.0;
  };
  void OnQuery(const dempref_lcm::query_t& msg);
  void OnAck(const dempref_lcm::answer_ack_t& msg);
  void OnStatus(const dempref_lcm::session_status_t& msg);
  void OnAdopt();
  void OnEnd();
  void Resend(double now);

  bus::Bus* bus_;
  InterfaceClientOptions options_;
  std::string id_;
  SessionFollower follower_;
  std::set<int64_t> seen_queries_;            // of the current session
  std::map<int64_t, PendingAnswer> pending_;  // query_id -> answer awaiting its ack
  std::function<void(const ReceivedQuery&)> on_query_;
  std::function<void(int64_t, bool, const std::string&)> on_ack_;
  std::vector<bus::Bus::SubscriptionId> subscriptions_;
  InterfaceClientStats stats_;
};

// Parses what a person typed: option numbers 1..n, best first, separated by spaces or commas; a
// full ranking for kRanking, one number otherwise; for the weak models also "s", "same" or "="
// alone (about the same: {kAboutTheSame}). Returns 0-based indices; throws
// std::invalid_argument saying what is wrong (not a number, out of range, repeated, too few, "s"
// where the query does not allow it).
Answer ParseAnswerText(const std::string& text, AnswerModel model, int num_options);

// True for what a person types to say "about the same": "s", "same" or "=" (any case).
bool IsAboutTheSameText(const std::string& token);

// The (x, y) path of each option for the sketch: Driver's agent, Fetch's end effector, else the
// first two state columns.
std::vector<std::vector<std::pair<double, double>>> OptionPaths(const nlohmann::json& display);

// All options' paths drawn on one width x height character grid (option i drawn with the digit
// i + 1, a shared scale, y up), framed, with the axis ranges below. Empty when there is no path.
std::string SketchPaths(const std::vector<std::vector<std::pair<double, double>>>& paths, int width,
                        int height);

// The whole query as the terminal prints it: a features table (names from the display JSON) and
// the sketch.
std::string FormatQuery(const ReceivedQuery& query);

}  // namespace dempref
