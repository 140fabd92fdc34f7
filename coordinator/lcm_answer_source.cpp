#include "coordinator/lcm_answer_source.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "bus/ids.hpp"
#include "bus/validation.hpp"
#include "domains/trajectory_io.hpp"
#include "optimisation/query_optimizer.hpp"

namespace dempref {

bool LcmAnswerSourceOptions::IsValid(std::string* why) const {
  if (!(republish_seconds > 0.0)) {
    if (why) *why = "republish_seconds must be > 0";
    return false;
  }
  if (!(timeout_seconds >= 0.0)) {
    if (why) *why = "timeout_seconds must be >= 0 (0 = wait forever)";
    return false;
  }
  return true;
}

LcmAnswerSource::LcmAnswerSource(bus::Bus* bus, int64_t session_id, const std::string& domain,
                                 const nlohmann::json& domain_options,
                                 LcmAnswerSourceOptions options)
    : bus_(bus), session_id_(session_id), options_(options) {
  std::string why;
  if (!bus_ || session_id_ == 0)
    throw std::invalid_argument("LCM answer source: needs a bus and a session id");
  if (!options_.IsValid(&why)) throw std::invalid_argument("LCM answer source: " + why);
  domain_ = MakeDomain(domain, domain_options);
  workspace_ = domain_->MakeWorkspace();
  subscription_ = bus_->Subscribe<dempref_lcm::answer_t>(
      [this](const dempref_lcm::answer_t& m) { OnAnswer(m); });
}

LcmAnswerSource::~LcmAnswerSource() { bus_->Unsubscribe(subscription_); }

dempref_lcm::query_t LcmAnswerSource::MakeQueryMessage(const ShownQuery& query) const {
  dempref_lcm::query_t m{};
  m.utime = bus::NowUtime();
  m.session_id = session_id_;
  m.query_id = query.query_index;
  m.posterior_version = query.posterior_version;
  m.domain = domain_->Name();
  m.num_options = static_cast<int32_t>(query.features.rows());
  m.feature_dim = static_cast<int32_t>(query.features.cols());
  for (Eigen::Index r = 0; r < query.features.rows(); ++r) {
    for (Eigen::Index c = 0; c < query.features.cols(); ++c)
      m.features.push_back(query.features(r, c));
  }
  m.num_feature_values = static_cast<int32_t>(m.features.size());
  m.answer_model = ToString(query.model);
  nlohmann::json options = nlohmann::json::array();
  for (const Trajectory& t : query.options) {
    nlohmann::json j = TrajectoryToJson(t);
    try {
      j["viewer"] = domain_->ViewerJson(t);
    } catch (const std::exception& e) {
      j["viewer_error"] = e.what();
    }
    options.push_back(std::move(j));
  }
  m.trajectories_json =
      nlohmann::json{{"feature_names", domain_->FeatureNames()}, {"options", options}}.dump();
  m.deadline_utime = 0;
  return m;
}

void LcmAnswerSource::Ack(const dempref_lcm::answer_t& msg, bool accepted,
                          const std::string& message) {
  dempref_lcm::answer_ack_t ack{};
  ack.utime = bus::NowUtime();
  ack.session_id = session_id_;
  ack.query_id = msg.query_id;
  ack.interface_id = msg.interface_id;
  ack.accepted = accepted;
  ack.message = bus::SanitizeText(message, bus::kMaxTextLength, bus::TextRule::kMultiline);
  try {
    bus_->Publish(ack);
  } catch (const std::exception& e) {
    spdlog::warn("coordinator: acknowledgement not sent: {}", e.what());
  }
}

void LcmAnswerSource::OnAnswer(const dempref_lcm::answer_t& msg) {
  if (msg.session_id != session_id_) {
    ++stats_.answers_other_session;
    bus_->CountDrop(
        bus::kAnswerChannel, "other_session",
        fmt::format("answer of session {} from {}", bus::Hex(msg.session_id), msg.interface_id));
    return;
  }
  if (answered_.count(msg.query_id) > 0) {
    ++stats_.answers_duplicate;
    bus_->CountDrop(bus::kAnswerChannel, "duplicate_answer",
                    "query " + std::to_string(msg.query_id));
    Ack(msg, true, "already stored");
    return;
  }
  if (!pending_ || pending_->query_id != msg.query_id) {
    ++stats_.answers_refused;
    bus_->CountDrop(bus::kAnswerChannel, "unknown_query",
                    "answer to query " + std::to_string(msg.query_id));
    Ack(msg, false, "query " + std::to_string(msg.query_id) + " is not open in this session");
    return;
  }
  Pending& p = *pending_;
  std::string why;
  if (msg.answer_model != ToString(p.model)) {
    why = "answer model \"" + msg.answer_model + "\", the query asks \"" + ToString(p.model) + "\"";
  } else if (msg.num_options != p.num_options) {
    why = "answer for " + std::to_string(msg.num_options) + " options, the query has " +
          std::to_string(p.num_options);
  } else {
    try {
      ValidateAnswer(p.model, p.num_options,
                     Answer(msg.answer_indices.begin(), msg.answer_indices.end()));
    } catch (const std::exception& e) {
      why = e.what();
    }
  }
  if (!why.empty()) {
    ++stats_.answers_refused;
    bus_->CountDrop(bus::kAnswerChannel, "invalid_answer", why);
    Ack(msg, false, why);
    return;
  }
  const Answer answer(msg.answer_indices.begin(), msg.answer_indices.end());
  // Stored (journaled) first, acknowledged after: an acknowledged answer is never lost.
  if (on_accept_) on_accept_(msg.query_id, answer);
  p.answer = answer;
  last_accepted_ = SteadyNow();
  answered_[msg.query_id] = answer;
  ++stats_.answers_accepted;
  spdlog::info("coordinator: query {} answered {} by {}", msg.query_id, FormatAnswer(*p.answer),
               msg.interface_id);
  Ack(msg, true, "stored");
}

Answer LcmAnswerSource::Ask(const ShownQuery& query) {
  if (answered_.count(query.query_index) > 0) {
    throw std::logic_error("LCM answer source: query " + std::to_string(query.query_index) +
                           " was asked before");
  }
  dempref_lcm::query_t msg = MakeQueryMessage(query);
  pending_ = Pending{query.query_index, query.model, static_cast<int>(query.features.rows()),
                     std::nullopt};
  if (on_ask_) on_ask_(query);
  bus_->Publish(msg);
  if (last_accepted_ >= 0.0) {
    stats_.answer_to_next_query_seconds.push_back(SteadyNow() - last_accepted_);
    last_accepted_ = -1.0;
  }
  ++stats_.queries_published;
  const std::function<double()> clock = options_.clock ? options_.clock : SteadyNow;
  const double t0 = clock();
  double last_publish = t0;
  while (!pending_->answer) {
    if (poll_hook_) poll_hook_();
    const double now = clock();
    if (options_.timeout_seconds > 0.0 && now - t0 > options_.timeout_seconds) {
      pending_.reset();
      throw std::runtime_error("no answer to query " + std::to_string(query.query_index) +
                               " within " + std::to_string(options_.timeout_seconds) + " s");
    }
    if (now - last_publish >= options_.republish_seconds) {
      msg.utime = bus::NowUtime();
      bus_->Publish(msg);
      last_publish = now;
    }
    if (idle_work_ && idle_work_()) {
      bus_->HandleFor(0);
      continue;
    }
    bus_->HandleOnce(50);
    bus_->HandleFor(0);
  }
  Answer answer = *pending_->answer;
  pending_.reset();
  return answer;
}

nlohmann::json LcmAnswerSource::StatsJson() const {
  return {{"queries_published", stats_.queries_published},
          {"answers_accepted", stats_.answers_accepted},
          {"answers_duplicate", stats_.answers_duplicate},
          {"answers_refused", stats_.answers_refused},
          {"answers_other_session", stats_.answers_other_session},
          {"answer_to_next_query_seconds", stats_.answer_to_next_query_seconds}};
}

}  // namespace dempref
