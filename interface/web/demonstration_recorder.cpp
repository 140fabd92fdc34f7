#include "interface/web/demonstration_recorder.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <stdexcept>

#include "common/json_option.hpp"
#include "domains/trajectory_io.hpp"

namespace dempref {

namespace {

DemoReply Error(int http_status, const std::string& message) {
  return {http_status, {{"error", message}}};
}

// The request body as a JSON object with only `allowed` keys; on failure *error is the reply.
std::optional<nlohmann::json> ParseObject(const std::string& body,
                                          const std::vector<std::string>& allowed,
                                          DemoReply* error) {
  if (const int depth = JsonNestingDepth(body); depth > kMaxBodyNesting) {
    *error = Error(400, "the body nests " + std::to_string(depth) + " levels deep (at most " +
                            std::to_string(kMaxBodyNesting) + ")");
    return std::nullopt;
  }
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(body);
  } catch (const nlohmann::json::exception& e) {
    *error = Error(400, std::string("malformed JSON: ") + e.what());
    return std::nullopt;
  }
  if (!j.is_object()) {
    *error = Error(400, "the request must be a JSON object, got " + j.dump().substr(0, 80));
    return std::nullopt;
  }
  for (const auto& item : j.items()) {
    if (std::find(allowed.begin(), allowed.end(), item.key()) == allowed.end()) {
      std::string list;
      for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
      *error =
          Error(400, "unknown field \"" + item.key().substr(0, 64) + "\" (valid: " + list + ")");
      return std::nullopt;
    }
  }
  return j;
}

// `field` as n numbers in [-1, 1]; the message names the field and the first bad entry.
std::optional<Eigen::VectorXd> ReadControls(const nlohmann::json& j, const std::string& field,
                                            int n, DemoReply* error) {
  if (!j.contains(field) || !j[field].is_array() || j[field].size() != static_cast<size_t>(n)) {
    *error = Error(422, fmt::format("\"{}\" must be an array of {} numbers in [-1, 1]", field, n));
    return std::nullopt;
  }
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) {
    const auto& x = j[field][static_cast<size_t>(i)];
    if (!x.is_number() || !std::isfinite(x.get<double>()) || std::abs(x.get<double>()) > 1.0) {
      *error = Error(422, fmt::format("\"{}\"[{}] is {}: every value must be a number in [-1, 1]",
                                      field, i, x.dump().substr(0, 40)));
      return std::nullopt;
    }
    v[i] = x.get<double>();
  }
  return v;
}

std::optional<int64_t> ReadTake(const nlohmann::json& j, DemoReply* error) {
  if (!j.contains("take") || !j["take"].is_number_integer()) {
    *error = Error(400, "\"take\" must be the take's id (an integer)");
    return std::nullopt;
  }
  return j["take"].get<int64_t>();
}

}  // namespace

bool DemonstrationRecorderOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (domain.empty()) return fail("the domain is not set");
  if (!domain_options.is_object()) return fail("the domain options must be a JSON object");
  if (demonstrations_path.empty()) return fail("the demonstrations file is not set");
  if (takes_path.empty()) return fail("the takes file is not set");
  if (takes_path == demonstrations_path)
    return fail("the takes file must differ from the demonstrations file");
  return true;
}

DemonstrationRecorder::DemonstrationRecorder(DemonstrationRecorderOptions options)
    : options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("demonstrations: " + why);
  demo_options_ = MakeDomain(options_.domain, options_.domain_options)->DemonstrationOptions();
  domain_ = MakeDomain(options_.domain, demo_options_);
  workspace_ = domain_->MakeWorkspace();
  const int dim = domain_->ControlDim();
  if (options_.domain == "driver") {
    inputs_ = 2;  // (steer, acceleration) per step
    rest_ = Eigen::VectorXd::Zero(2);
  } else if (options_.domain == "lander") {
    inputs_ = 2;  // (main, side) per chunk; main <= 0 and |side| <= 0.5 fire nothing
    rest_ = Eigen::Vector2d(-1.0, 0.0);
  } else {
    mode_ = Mode::kChunks;
    inputs_ = options_.domain == "fetch" ? 7 : dim;
    rest_ = Eigen::VectorXd::Zero(inputs_);
  }
  if (dim % inputs_ != 0)
    throw std::invalid_argument(
        fmt::format("demonstrations: {} controls are not whole steps of {}", dim, inputs_));
  control_steps_ = dim / inputs_;
  const Trajectory still =
      domain_->Rollout(*workspace_, domain_->DefaultScenario(), rest_.replicate(control_steps_, 1));
  const nlohmann::json view = domain_->ViewerJson(still);
  frame_seconds_ = view.value("dt", 0.1);
  if (options_.domain == "lander") {
    frames_per_control_ = demo_options_.at("steps").get<int>() / control_steps_;
  }
  input_ = rest_;
  if (std::filesystem::exists(options_.demonstrations_path)) {
    const DemonstrationSet set = LoadDemonstrations(options_.demonstrations_path);
    if (set.domain != options_.domain) {
      throw std::invalid_argument(options_.demonstrations_path + ": demonstrations are for \"" +
                                  set.domain + "\", not \"" + options_.domain + "\"");
    }
    for (size_t i = 0; i < set.demonstrations.size(); ++i) {
      ValidateTrajectory(
          *domain_, set.demonstrations[i],
          options_.demonstrations_path + ".demonstrations[" + std::to_string(i) + "]");
      Take t;
      t.id = next_id_++;
      t.controls = set.demonstrations[i].controls;
      t.trajectory = set.demonstrations[i];
      t.kept = true;
      takes_.push_back(std::move(t));
    }
  }
}

DemonstrationRecorder::~DemonstrationRecorder() = default;

void DemonstrationRecorder::RollOutCurrent() {
  const Take& t = takes_.back();
  const Trajectory rolled =
      t.trajectory ? *t.trajectory
                   : domain_->Rollout(*workspace_, domain_->DefaultScenario(), t.controls);
  viewer_ = domain_->ViewerJson(rolled);
  ++viewer_version_;
}

DemoReply DemonstrationRecorder::Start(double now_seconds) {
  if (finished_) return Error(409, "the demonstrations are finished: the session has started");
  if (mode_ != Mode::kLive)
    return Error(409, "on " + options_.domain + " a demonstration is made by editing its controls");
  if (recording_) return Error(409, fmt::format("take {} is still recording", takes_.back().id));
  DropOldTakes();
  Take t;
  t.id = next_id_++;
  t.controls = rest_.replicate(control_steps_, 1);
  t.started = now_seconds;
  takes_.push_back(std::move(t));
  recording_ = true;
  frame_ = 0;
  input_ = rest_;
  RollOutCurrent();
  ++version_;
  return {200, {{"take", takes_.back().id}}};
}

DemoReply DemonstrationRecorder::Input(const std::string& body) {
  DemoReply error;
  const auto j = ParseObject(body, {"take", "input"}, &error);
  if (!j) return error;
  const auto take = ReadTake(*j, &error);
  if (!take) return error;
  const auto input = ReadControls(*j, "input", inputs_, &error);
  if (!input) return error;
  if (!recording_ || takes_.back().id != *take) {
    return Error(409, recording_ ? fmt::format("take {} is not recording (take {} is)", *take,
                                               takes_.back().id)
                                 : fmt::format("take {} is not recording: start a take", *take));
  }
  input_ = *input;
  return {200, {{"take", *take}}};
}

bool DemonstrationRecorder::Advance(double now_seconds) {
  if (!recording_) return false;
  Take& t = takes_.back();
  const int total = control_steps_ * frames_per_control_;
  // A process that was not scheduled for a while (a loaded machine) must not step the frames it
  // missed at once: the person could not see them or steer in them, and a short take would end
  // unseen. At most kMaxCatchUpSeconds of frames a call; the take's clock pauses for the rest.
  const double elapsed_frames = std::floor((now_seconds - t.started) / frame_seconds_);
  const int most = frame_ + std::max(1, static_cast<int>(kMaxCatchUpSeconds / frame_seconds_));
  if (elapsed_frames > most) t.started += (elapsed_frames - most) * frame_seconds_;
  const int due = std::min({total, most, static_cast<int>(std::max(0.0, elapsed_frames))});
  bool changed = false;
  while (recording_ && frame_ < due) {
    // Frame frame_ + 1 steps with control step frame_ / frames_per_control_, fixed at its start.
    if (frame_ % frames_per_control_ == 0) {
      t.controls.segment(static_cast<Eigen::Index>(frame_ / frames_per_control_) * inputs_,
                         inputs_) = input_;
      RollOutCurrent();
    }
    ++frame_;
    t.frames = frame_;
    changed = true;
    const bool ended_early = viewer_.contains("frames") && viewer_["frames"].is_array() &&
                             static_cast<int>(viewer_["frames"].size()) <= frame_;
    if (frame_ == total || ended_early) FinishCurrent(now_seconds);
  }
  if (changed) ++version_;
  return changed;
}

void DemonstrationRecorder::FinishCurrent(double now_seconds) {
  Take& t = takes_.back();
  recording_ = false;
  t.ended = now_seconds;
  // The steps never reached (the episode ended) stay at rest; the domain recomputes everything.
  t.trajectory = domain_->Rollout(*workspace_, domain_->DefaultScenario(), t.controls);
  RollOutCurrent();
  SaveTakes();
}

DemoReply DemonstrationRecorder::Preview(const std::string& body) {
  if (finished_) return Error(409, "the demonstrations are finished: the session has started");
  if (mode_ != Mode::kChunks)
    return Error(409, "on " + options_.domain + " a demonstration is recorded live: start a take");
  DemoReply error;
  const auto j = ParseObject(body, {"controls"}, &error);
  if (!j) return error;
  const auto controls = ReadControls(*j, "controls", domain_->ControlDim(), &error);
  if (!controls) return error;
  // An edit replaces the unkept draft, so a person's slider drags make one take, not hundreds.
  if (takes_.empty() || takes_.back().kept) {
    DropOldTakes();
    Take t;
    t.id = next_id_++;
    takes_.push_back(std::move(t));
  }
  Take& t = takes_.back();
  t.controls = *controls;
  t.trajectory = domain_->Rollout(*workspace_, domain_->DefaultScenario(), t.controls);
  RollOutCurrent();
  SaveTakes();
  ++version_;
  return {200, {{"take", t.id}, {"features", VectorToJson(t.trajectory->features)}}};
}

DemoReply DemonstrationRecorder::Keep(const std::string& body) {
  if (finished_) return Error(409, "the demonstrations are finished: the session has started");
  DemoReply error;
  const auto j = ParseObject(body, {"take"}, &error);
  if (!j) return error;
  const auto id = ReadTake(*j, &error);
  if (!id) return error;
  for (Take& t : takes_) {
    if (t.id != *id) continue;
    if (!t.trajectory) return Error(409, fmt::format("take {} is still recording", *id));
    if (t.kept) return {200, {{"take", *id}, {"kept", true}}};  // a second click is harmless
    t.kept = true;
    SaveKept();
    SaveTakes();
    ++version_;
    return {200, {{"take", *id}, {"kept", true}}};
  }
  return Error(404, fmt::format("no take {}", *id));
}

DemoReply DemonstrationRecorder::Finish() {
  if (finished_) return {200, {{"finished", true}}};
  if (recording_) return Error(409, "a take is still recording: wait for it to end");
  if (Kept().empty()) return Error(409, "keep at least one demonstration first");
  finished_ = true;
  ++version_;
  return {200, {{"finished", true}}};
}

std::vector<Trajectory> DemonstrationRecorder::Kept() const {
  std::vector<Trajectory> kept;
  for (const Take& t : takes_) {
    if (t.kept) kept.push_back(*t.trajectory);
  }
  return kept;
}

void DemonstrationRecorder::DropOldTakes() {
  for (auto it = takes_.begin(); takes_.size() >= kMaxTakes && it != takes_.end();) {
    it = it->kept ? it + 1 : takes_.erase(it);
  }
}

void DemonstrationRecorder::SaveKept() const {
  SaveDemonstrations(options_.demonstrations_path,
                     DemonstrationSet{options_.domain, demo_options_, Kept()});
}

void DemonstrationRecorder::SaveTakes() const {
  nlohmann::json takes = nlohmann::json::array();
  for (const Take& t : takes_) {
    if (!t.trajectory) continue;
    nlohmann::json j = TrajectoryToJson(*t.trajectory);
    j["take"] = t.id;
    j["kept"] = t.kept;
    takes.push_back(std::move(j));
  }
  WriteJsonFile(options_.takes_path, {{"domain", options_.domain},
                                      {"domain_options", demo_options_},
                                      {"takes", std::move(takes)}});
}

nlohmann::json DemonstrationRecorder::StateJson() const {
  nlohmann::json takes = nlohmann::json::array();
  for (const Take& t : takes_) {
    nlohmann::json j = {{"take", t.id},
                        {"kept", t.kept},
                        {"finished", t.trajectory.has_value()},
                        {"controls", VectorToJson(t.controls)}};
    if (t.trajectory) j["features"] = VectorToJson(t.trajectory->features);
    if (mode_ == Mode::kLive && t.trajectory && t.frames > 0 && t.ended > t.started) {
      j["frames"] = t.frames;
      j["seconds"] = t.ended - t.started;
    }
    takes.push_back(std::move(j));
  }
  nlohmann::json inputs;
  if (options_.domain == "driver") {
    inputs = {"steer", "acceleration"};
  } else if (options_.domain == "lander") {
    inputs = {"main engine", "side engines"};
  } else if (options_.domain == "fetch") {
    inputs = {"move x", "move y", "move z", "turn w", "turn x", "turn y", "turn z"};
  }
  // The time in the take's geometry that the live take has reached (Driver stores x1.., so its
  // first stored state is one step in).
  const bool first_is_initial =
      !(options_.domain == "driver" && !demo_options_.value("store_initial_state", true));
  const double shown = std::max(0.0, (first_is_initial ? frame_ : frame_ - 1) * frame_seconds_);
  return {{"domain", options_.domain},
          {"mode", mode_ == Mode::kLive ? "live" : "chunks"},
          {"inputs", inputs},
          {"rest", VectorToJson(rest_)},
          {"control_steps", control_steps_},
          {"frames_per_control", frames_per_control_},
          {"frame_seconds", frame_seconds_},
          {"feature_names", domain_->FeatureNames()},
          {"recording", recording_},
          {"take", takes_.empty() ? nlohmann::json(nullptr) : nlohmann::json(takes_.back().id)},
          {"frame", frame_},
          {"shown_seconds", shown},
          {"finished", finished_},
          {"kept", static_cast<int64_t>(Kept().size())},
          {"takes", std::move(takes)},
          {"viewer_version", viewer_version_}};
}

}  // namespace dempref
