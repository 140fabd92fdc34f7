#include "interface/interface_client.hpp"

#include <fmt/format.h>
#include <poll.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "bus/ids.hpp"
#include "optimisation/query_optimizer.hpp"

namespace dempref {
namespace {

// Width of the feature-name column of the terminal's table.
constexpr std::size_t kNameWidth = 22;

}  // namespace

bool InterfaceClientOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (!(resend_seconds > 0.0) || !(give_up_seconds > 0.0) || !(session_timeout_seconds > 0.0)) {
    return fail("resend_seconds, give_up_seconds and session_timeout_seconds must be > 0");
  }
  if (max_pending < 1) return fail("max_pending must be >= 1");
  std::string problem;
  if (!interface_id.empty() &&
      !bus::IsValidText(interface_id, 1, bus::kMaxIdLength, bus::TextRule::kId, &problem)) {
    return fail("interface_id: " + problem);
  }
  return true;
}

InterfaceClient::InterfaceClient(bus::Bus* bus, InterfaceClientOptions options)
    : bus_(bus),
      options_(std::move(options)),
      id_(options_.interface_id.empty() ? bus::MakeProcessId() : options_.interface_id),
      follower_("interface " + id_, options_.session_timeout_seconds,
                {[this](int64_t) { OnAdopt(); }, [this](int64_t, const std::string&) { OnEnd(); },
                 [this](std::string_view channel, const std::string& detail) {
                   bus_->CountDrop(channel, "other_session", detail);
                 }}) {
  std::string why;
  if (!bus_) throw std::invalid_argument("interface: needs a bus");
  if (!options_.IsValid(&why)) throw std::invalid_argument("interface options: " + why);
  subscriptions_.push_back(
      bus_->Subscribe<dempref_lcm::query_t>([this](const dempref_lcm::query_t& m) { OnQuery(m); }));
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::answer_ack_t>(
      [this](const dempref_lcm::answer_ack_t& m) { OnAck(m); }));
  subscriptions_.push_back(bus_->Subscribe<dempref_lcm::session_status_t>(
      [this](const dempref_lcm::session_status_t& m) { OnStatus(m); }));
}

InterfaceClient::~InterfaceClient() {
  for (auto id : subscriptions_) bus_->Unsubscribe(id);
}

void InterfaceClient::OnAdopt() {
  seen_queries_.clear();
  pending_.clear();
}

void InterfaceClient::OnEnd() {
  // A finished session has every answer it used; what is still unacknowledged (answers to
  // queries it did not ask, say) will never be.
  stats_.answers_given_up += static_cast<int64_t>(pending_.size());
  pending_.clear();
}

void InterfaceClient::OnQuery(const dempref_lcm::query_t& msg) {
  if (!follower_.Offer(msg.session_id, SteadyNow(), bus::kQueryChannel, "query")) return;
  if (seen_queries_.count(msg.query_id) > 0) return;  // the coordinator re-publishes until answered
  ReceivedQuery q;
  q.session_id = msg.session_id;
  q.query_id = msg.query_id;
  q.posterior_version = msg.posterior_version;
  q.utime = msg.utime;
  q.domain = msg.domain;
  try {
    q.model = AnswerModelFromString(msg.answer_model);
    ValidateNumOptions(q.model, msg.num_options, "query_t");
  } catch (const std::exception& e) {
    bus_->CountDrop(bus::kQueryChannel, "bad_query", e.what());
    return;
  }
  q.features.resize(msg.num_options, msg.feature_dim);
  for (int r = 0; r < msg.num_options; ++r) {
    for (int c = 0; c < msg.feature_dim; ++c) {
      q.features(r, c) = msg.features[static_cast<std::size_t>(r * msg.feature_dim + c)];
    }
  }
  if (!msg.trajectories_json.empty()) {
    try {
      q.display = nlohmann::json::parse(msg.trajectories_json);
    } catch (const std::exception&) {
      q.display = nullptr;  // validation accepted it, so this cannot happen; show features only
    }
  }
  // Bounded under a flood of made-up query ids: forgetting the oldest only risks answering one
  // twice.
  if (seen_queries_.size() >= 10000) seen_queries_.erase(seen_queries_.begin());
  seen_queries_.insert(msg.query_id);
  ++stats_.queries_received;
  if (on_query_) on_query_(q);
}

void InterfaceClient::OnAck(const dempref_lcm::answer_ack_t& msg) {
  if (msg.interface_id != id_) return;  // another interface's acknowledgement
  if (!follower_.Accept(msg.session_id, bus::kAnswerAckChannel, "ack")) return;
  const auto it = pending_.find(msg.query_id);
  if (it == pending_.end()) {
    bus_->CountDrop(bus::kAnswerAckChannel, "not_pending",
                    "ack for query " + std::to_string(msg.query_id));
    return;
  }
  pending_.erase(it);
  if (msg.accepted) {
    ++stats_.answers_acknowledged;
  } else {
    ++stats_.answers_refused;
    spdlog::warn("interface {}: answer to query {} refused: {}", id_, msg.query_id,
                 bus::SanitizeText(msg.message, bus::kMaxTextLength, bus::TextRule::kDisplay));
  }
  if (on_ack_) on_ack_(msg.query_id, msg.accepted, msg.message);
}

void InterfaceClient::OnStatus(const dempref_lcm::session_status_t& msg) {
  follower_.OfferStatus(msg, SteadyNow());
}

void InterfaceClient::SendAnswer(const ReceivedQuery& query, const Answer& answer) {
  ValidateAnswer(query.model, static_cast<int>(query.features.rows()), answer);
  dempref_lcm::answer_t m{};
  m.utime = bus::NowUtime();
  m.session_id = query.session_id;
  m.query_id = query.query_id;
  m.interface_id = id_;
  m.answer_model = ToString(query.model);
  m.num_options = static_cast<int32_t>(query.features.rows());
  m.answer_indices.assign(answer.begin(), answer.end());
  m.num_answers = static_cast<int32_t>(m.answer_indices.size());
  if (pending_.size() >= options_.max_pending) {
    pending_.erase(pending_.begin());
    ++stats_.answers_given_up;
  }
  const double now = SteadyNow();
  pending_[query.query_id] = PendingAnswer{m, now, now};
  bus_->Publish(m);
  ++stats_.answers_sent;
}

void InterfaceClient::Resend(double now) {
  for (auto it = pending_.begin(); it != pending_.end();) {
    PendingAnswer& p = it->second;
    if (now - p.first_sent > options_.give_up_seconds) {
      spdlog::warn("interface {}: no acknowledgement for query {} after {:.0f} s: given up", id_,
                   it->first, now - p.first_sent);
      ++stats_.answers_given_up;
      it = pending_.erase(it);
      continue;
    }
    if (now - p.last_sent >= options_.resend_seconds) {
      try {
        bus_->Publish(p.msg);
      } catch (const std::exception& e) {
        spdlog::warn("interface {}: resend failed: {}", id_, e.what());
      }
      p.last_sent = now;
      ++stats_.answer_resends;
    }
    ++it;
  }
}

void InterfaceClient::Service() {
  try {
    bus_->HandleFor(0);
  } catch (const std::exception& e) {
    spdlog::error("interface {}: handling a message failed: {}", id_, e.what());
  }
  Resend(SteadyNow());
}

void InterfaceClient::Poll(int timeout_ms) {
  pollfd fd{bus_->fileno(), POLLIN, 0};
  ::poll(&fd, 1, std::max(0, timeout_ms));
  Service();
}

nlohmann::json InterfaceClient::StatsJson() const {
  return {{"interface_id", id_},
          {"queries_received", stats_.queries_received},
          {"answers_sent", stats_.answers_sent},
          {"answer_resends", stats_.answer_resends},
          {"answers_acknowledged", stats_.answers_acknowledged},
          {"answers_refused", stats_.answers_refused},
          {"answers_given_up", stats_.answers_given_up},
          {"session_done", session_done()}};
}

bool IsAboutTheSameText(const std::string& token) {
  std::string lower = token;
  for (char& c : lower) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return lower == "s" || lower == "same" || lower == "=";
}

Answer ParseAnswerText(const std::string& text, AnswerModel model, int num_options) {
  std::string cleaned = text;
  std::replace(cleaned.begin(), cleaned.end(), ',', ' ');
  std::istringstream in(cleaned);
  std::string token;
  Answer answer;
  while (in >> token) {
    if (IsAboutTheSameText(token)) {
      if (!AllowsAboutTheSame(model)) {
        throw std::invalid_argument(
            "\"" + token + "\" (about the same) is not an answer to this query: " +
            (model == AnswerModel::kRanking ? "rank the options" : "name one option"));
      }
      if (!answer.empty() || in >> token) {
        throw std::invalid_argument("\"about the same\" is an answer on its own");
      }
      return {kAboutTheSame};
    }
    std::size_t used = 0;
    long value = 0;
    try {
      value = std::stol(token, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != token.size())
      throw std::invalid_argument("\"" + token + "\" is not an option number");
    if (value < 1 || value > num_options) {
      throw std::invalid_argument("option " + token + " does not exist (options are 1.." +
                                  std::to_string(num_options) + ")");
    }
    const int index = static_cast<int>(value - 1);
    if (std::find(answer.begin(), answer.end(), index) != answer.end()) {
      throw std::invalid_argument("option " + token + " is named twice");
    }
    answer.push_back(index);
  }
  const std::size_t wanted =
      model == AnswerModel::kRanking ? static_cast<std::size_t>(num_options) : 1;
  if (answer.size() != wanted) {
    throw std::invalid_argument(
        model == AnswerModel::kRanking
            ? "rank all " + std::to_string(num_options) + " options, best first (got " +
                  std::to_string(answer.size()) + ")"
            : "name one option" +
                  std::string(AllowsAboutTheSame(model) ? " or \"s\" (about the same)" : "") +
                  " (got " + std::to_string(answer.size()) + ")");
  }
  ValidateAnswer(model, num_options, answer);
  return answer;
}

std::vector<std::vector<std::pair<double, double>>> OptionPaths(const nlohmann::json& display) {
  std::vector<std::vector<std::pair<double, double>>> paths;
  if (!display.is_object() || !display.contains("options") || !display["options"].is_array())
    return paths;
  auto number = [](const nlohmann::json& j, double* out) {
    if (!j.is_number()) return false;
    *out = j.get<double>();
    return std::isfinite(*out);
  };
  for (const auto& option : display["options"]) {
    std::vector<std::pair<double, double>> path;
    const nlohmann::json* viewer = option.contains("viewer") ? &option["viewer"] : nullptr;
    if (viewer && viewer->is_object() && viewer->contains("agent") &&
        (*viewer)["agent"].is_array()) {
      for (const auto& p : (*viewer)["agent"]) {
        double x, y;
        if (p.is_object() && p.contains("x") && p.contains("y") && number(p["x"], &x) &&
            number(p["y"], &y)) {
          path.emplace_back(x, y);
        }
      }
    } else if (viewer && viewer->is_object() && viewer->contains("path") &&
               (*viewer)["path"].is_array()) {
      for (const auto& p : (*viewer)["path"]) {
        double x, y;
        if (p.is_array() && p.size() >= 2 && number(p[0], &x) && number(p[1], &y))
          path.emplace_back(x, y);
      }
    } else if (option.contains("states") && option["states"].is_array()) {
      for (const auto& row : option["states"]) {
        double x, y;
        if (row.is_array() && row.size() >= 2 && number(row[0], &x) && number(row[1], &y))
          path.emplace_back(x, y);
      }
    }
    paths.push_back(std::move(path));
  }
  return paths;
}

std::string SketchPaths(const std::vector<std::vector<std::pair<double, double>>>& paths, int width,
                        int height) {
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& path : paths) {
    for (const auto& [x, y] : path) {
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  }
  if (!(x0 <= x1) || width < 2 || height < 2) return {};
  if (x1 - x0 < 1e-12) x1 = x0 + 1e-12;
  if (y1 - y0 < 1e-12) y1 = y0 + 1e-12;
  std::vector<std::string> grid(static_cast<std::size_t>(height),
                                std::string(static_cast<std::size_t>(width), ' '));
  for (std::size_t i = 0; i < paths.size(); ++i) {
    const char mark = i < 9 ? static_cast<char>('1' + i) : '*';
    for (std::size_t k = 0; k < paths[i].size(); ++k) {
      const auto [x, y] = paths[i][k];
      const int col = static_cast<int>(std::lround((x - x0) / (x1 - x0) * (width - 1)));
      const int row =
          height - 1 - static_cast<int>(std::lround((y - y0) / (y1 - y0) * (height - 1)));
      char& cell = grid[static_cast<std::size_t>(row)][static_cast<std::size_t>(col)];
      // Where paths cross, '+' says several options pass there.
      cell = (cell == ' ' || cell == mark) ? mark : '+';
    }
  }
  std::string out = "  +" + std::string(static_cast<std::size_t>(width), '-') + "+\n";
  for (const auto& line : grid) out += "  |" + line + "|\n";
  out += "  +" + std::string(static_cast<std::size_t>(width), '-') + "+\n";
  out += fmt::format("  x {:.3g} .. {:.3g}, y {:.3g} .. {:.3g} (digit = option, + = several)\n", x0,
                     x1, y0, y1);
  return out;
}

std::string FormatQuery(const ReceivedQuery& query) {
  std::vector<std::string> names;
  if (query.display.is_object() && query.display.contains("feature_names") &&
      query.display["feature_names"].is_array()) {
    for (const auto& n : query.display["feature_names"])
      names.push_back(n.is_string() ? n.get<std::string>() : "?");
  }
  for (Eigen::Index c = static_cast<Eigen::Index>(names.size()); c < query.features.cols(); ++c) {
    names.push_back("feature " + std::to_string(c + 1));
  }
  std::string out = fmt::format("Query {} ({}, posterior version {}): {} options\n", query.query_id,
                                query.domain, query.posterior_version, query.features.rows());
  out += fmt::format("  {:<{}}", "feature", kNameWidth);
  for (Eigen::Index r = 0; r < query.features.rows(); ++r)
    out += fmt::format("{:>12}", "option " + std::to_string(r + 1));
  out += "\n";
  for (Eigen::Index c = 0; c < query.features.cols(); ++c) {
    // Names come off the wire: one printable line that fits the column.
    out += fmt::format(
        "  {:<{}}",
        bus::SanitizeText(names[static_cast<std::size_t>(c)], kNameWidth, bus::TextRule::kDisplay),
        kNameWidth);
    for (Eigen::Index r = 0; r < query.features.rows(); ++r)
      out += fmt::format("{:>12.4g}", query.features(r, c));
    out += "\n";
  }
  out += SketchPaths(OptionPaths(query.display), 48, 12);
  return out;
}

}  // namespace dempref
