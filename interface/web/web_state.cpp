#include "interface/web/web_state.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

#include "bus/ids.hpp"
#include "common/json_option.hpp"

namespace dempref {

const char* ToString(WebAnswerStatus status) {
  switch (status) {
    case WebAnswerStatus::kSending:
      return "sending";
    case WebAnswerStatus::kSaved:
      return "saved";
    case WebAnswerStatus::kRefused:
      return "refused";
  }
  return "?";
}

namespace {

WebPostVerdict Reply(int http_status, const std::string& error, nlohmann::json extra = {}) {
  WebPostVerdict v;
  v.http_status = http_status;
  v.body = extra.is_object() ? std::move(extra) : nlohmann::json::object();
  v.body["error"] = error;
  return v;
}

nlohmann::json RecordJson(const WebAnswerRecord& r) {
  return {{"query_id", r.query_id},
          {"answer", r.answer},
          {"status", ToString(r.status)},
          {"message", r.message}};
}

}  // namespace

WebAnswerRecord* WebState::FindMutable(int64_t query_id) {
  for (auto it = answers_.rbegin(); it != answers_.rend(); ++it) {
    if (it->query_id == query_id) return &*it;
  }
  return nullptr;
}

const WebAnswerRecord* WebState::Find(int64_t query_id) const {
  return const_cast<WebState*>(this)->FindMutable(query_id);
}

void WebState::SetQuery(const ReceivedQuery& query, nlohmann::json page_query) {
  if (query_ && query_->session_id != query.session_id) {
    answers_.clear();
    status_ = nullptr;
  }
  if (!query_ || query_->session_id != query.session_id) done_ = false;
  query_ = query;
  page_query_text_ = page_query.dump();
  ++version_;
}

void WebState::OnAck(int64_t query_id, bool accepted, const std::string& message) {
  WebAnswerRecord* r = FindMutable(query_id);
  if (!r) return;  // InterfaceClient only reports acks of answers it sent, which we recorded
  r->status = accepted ? WebAnswerStatus::kSaved : WebAnswerStatus::kRefused;
  r->message = message;
  ++version_;
}

void WebState::OnSendFailed(int64_t query_id, const std::string& message) {
  WebAnswerRecord* r = FindMutable(query_id);
  if (!r) return;
  r->status = WebAnswerStatus::kRefused;
  r->message = "not sent: " + message;
  ++version_;
}

void WebState::SetSessionStatus(int64_t session_id, nlohmann::json status) {
  if (query_ && query_->session_id != session_id) return;
  if (status == status_) return;
  status_ = std::move(status);
  ++version_;
}

void WebState::SetLearning(nlohmann::json learning) {
  if (learning == learning_) return;
  learning_ = std::move(learning);
  ++version_;
}

void WebState::SetDemonstrations(nlohmann::json demonstrations) {
  if (demonstrations == demonstrations_) return;
  demonstrations_ = std::move(demonstrations);
  ++version_;
}

void WebState::SetFinal(const std::string& status, nlohmann::json view, nlohmann::json robot) {
  final_status_ = status;
  final_text_ = view.dump();
  robot_ = std::move(robot);
  ++version_;
}

void WebState::SetDone() {
  if (done_) return;
  done_ = true;
  ++version_;
}

WebPostVerdict WebState::PostAnswer(const std::string& body) {
  if (const int depth = JsonNestingDepth(body); depth > kMaxBodyNesting) {
    return Reply(400, "the body nests " + std::to_string(depth) + " levels deep (at most " +
                          std::to_string(kMaxBodyNesting) + ")");
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(body);
  } catch (const nlohmann::json::exception& e) {
    return Reply(400, std::string("malformed JSON: ") + e.what());
  }
  if (!j.is_object())
    return Reply(400, "the answer must be a JSON object, got " + j.dump().substr(0, 80));
  for (const auto& [key, value] : j.items()) {
    if (key != "session" && key != "query_id" && key != "answer") {
      return Reply(400, "unknown field \"" + key.substr(0, 64) +
                            "\" (an answer has session, query_id and answer)");
    }
  }
  if (!j.contains("session") || !j["session"].is_string())
    return Reply(400, "\"session\" must be the session id the query came with (a string)");
  if (!j.contains("query_id") || !j["query_id"].is_number_integer())
    return Reply(400, "\"query_id\" must be an integer");
  if (!j.contains("answer") || !j["answer"].is_array())
    return Reply(400, "\"answer\" must be an array of option indices, best first");
  Answer answer;
  for (const auto& a : j["answer"]) {
    // An unsigned JSON number past int64's range would wrap, hence the two ranges.
    const bool in_range = a.is_number_unsigned() ? a.get<uint64_t>() <= 1000
                          : a.is_number_integer()
                              ? a.get<int64_t>() >= kAboutTheSame && a.get<int64_t>() <= 1000
                              : false;
    if (!in_range) {
      return Reply(400, "\"answer\" holds " + a.dump().substr(0, 40) +
                            ": option indices are integers from 0 (or -1, \"about the same\", "
                            "where the answer model allows it)");
    }
    answer.push_back(a.get<int>());
  }
  if (!query_ || done_)
    return Reply(409, done_ ? "the session is finished" : "no query is open yet");
  const std::string session = bus::Hex(query_->session_id);
  const int64_t query_id = j["query_id"].get<int64_t>();
  if (j["session"].get<std::string>() != session) {
    return Reply(409, "this answer is for session " +
                          j["session"].get<std::string>().substr(0, 40) + ", the session now is " +
                          session + ": reload the page");
  }
  if (query_id != query_->query_id) {
    return Reply(409, fmt::format("query {} is not open (query {} is): reload the page", query_id,
                                  query_->query_id));
  }
  if (const WebAnswerRecord* r = Find(query_id)) {
    return Reply(409,
                 fmt::format("query {} is already answered ({})", query_id, ToString(r->status)),
                 {{"recorded", RecordJson(*r)}});
  }
  try {
    ValidateAnswer(query_->model, static_cast<int>(query_->features.rows()), answer);
  } catch (const std::invalid_argument& e) {
    return Reply(422, std::string("invalid answer: ") + e.what());
  }
  nlohmann::json asked = {{"domain", query_->domain},
                          {"answer_model", ToString(query_->model)},
                          {"posterior_version", query_->posterior_version},
                          {"features", nlohmann::json::array()}};
  for (Eigen::Index r = 0; r < query_->features.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < query_->features.cols(); ++c)
      row.push_back(query_->features(r, c));
    asked["features"].push_back(std::move(row));
  }
  answers_.push_back(
      WebAnswerRecord{query_id, answer, WebAnswerStatus::kSending, "", std::move(asked)});
  while (answers_.size() > kMaxHistory) answers_.pop_front();
  ++version_;
  WebPostVerdict v;
  v.http_status = 202;
  v.body = {{"recorded", RecordJson(answers_.back())}};
  v.publish = std::move(answer);
  return v;
}

nlohmann::json WebState::ResultJson() const {
  nlohmann::json queries = nlohmann::json::array();
  for (const WebAnswerRecord& r : answers_) {
    nlohmann::json q = r.query;
    q["query_id"] = r.query_id;
    q["answer"] = r.answer;
    q["status"] = ToString(r.status);
    queries.push_back(std::move(q));
  }
  nlohmann::json feature_names = nullptr;
  if (page_query_text_ != "null") {
    const nlohmann::json page = nlohmann::json::parse(page_query_text_, nullptr, false);
    if (page.is_object() && page.contains("feature_names")) feature_names = page["feature_names"];
  }
  return {
      {"session", query_ ? nlohmann::json(bus::Hex(query_->session_id)) : nlohmann::json(nullptr)},
      {"done", done_},
      {"feature_names", feature_names},
      {"queries", queries},
      {"learning", learning_},
      {"demonstrations", demonstrations_},
      {"robot_now", robot_}};
}

nlohmann::json WebState::StateJson() const {
  nlohmann::json state = {{"version", version_},    {"done", done_},
                          {"status", status_},      {"learning", learning_},
                          {"final", final_status_}, {"demonstrations", demonstrations_.size()}};
  if (query_) {
    state["session"] = bus::Hex(query_->session_id);
    state["query"] = {{"query_id", query_->query_id},
                      {"domain", query_->domain},
                      {"answer_model", ToString(query_->model)},
                      {"num_options", query_->features.rows()}};
    const WebAnswerRecord* r = Find(query_->query_id);
    state["answer"] = r ? RecordJson(*r) : nlohmann::json(nullptr);
  } else {
    state["session"] = nullptr;
    state["query"] = nullptr;
    state["answer"] = nullptr;
  }
  nlohmann::json history = nlohmann::json::array();
  for (const WebAnswerRecord& r : answers_) history.push_back(RecordJson(r));
  state["answers"] = std::move(history);
  return state;
}

}  // namespace dempref
