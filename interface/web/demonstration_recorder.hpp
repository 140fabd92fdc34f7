#pragma once
// A person's demonstrations, recorded in the page before the queries: the domain work behind
// dempref-web's demonstration view. Driver and Lander are teleoperated live: the server steps the
// real domain at its control rate from the input the page last sent (the keys held) and the page
// follows the rollout as it grows; Fetch is taught by editing its control chunks, each edit rolled
// out for a preview. A pure state machine over an injected clock (WebState's habit): Advance(now)
// steps the frames that are due.
//
// Nothing the person did is lost: every finished take is written to takes_path, every kept one to
// demonstrations_path (the demonstrations file the session loads; both written atomically) as soon
// as it happens, whether or not a page is still open.

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "domains/domain.hpp"

namespace dempref {

// The HTTP status and JSON body for one request of the demonstration view.
struct DemoReply {
  int http_status = 500;
  nlohmann::json body;
};

struct DemonstrationRecorderOptions {
  std::string domain;  // the session's domain
  // The session's domain options; demonstrations use Domain::DemonstrationOptions() of them.
  nlohmann::json domain_options = nlohmann::json::object();
  std::string demonstrations_path;  // the kept demonstrations (the session's demonstrations_path)
  std::string takes_path;           // every finished take, kept or not
  bool IsValid(std::string* why) const;
};

class DemonstrationRecorder {
 public:
  // How the person demonstrates: live keyboard teleoperation, or editing the control chunks.
  enum class Mode { kLive, kChunks };
  // Takes remembered (the newest); kept ones are never dropped.
  static constexpr std::size_t kMaxTakes = 100;

  // Makes the demonstration domain; an existing demonstrations file (a restart) is loaded, so what
  // was kept before stays kept. Throws std::invalid_argument naming what is wrong.
  explicit DemonstrationRecorder(DemonstrationRecorderOptions options);
  ~DemonstrationRecorder();

  Mode mode() const { return mode_; }
  // Seconds between frames while a live take runs (the domain's own time step).
  double frame_seconds() const { return frame_seconds_; }
  // Frames per control step: Driver 1, Lander steps / chunks (a chunk holds its control).
  int frames_per_control() const { return frames_per_control_; }
  bool recording() const { return recording_; }
  bool finished() const { return finished_; }

  // POST /api/demo/start: a new live take from the domain's start, at now_seconds (steady clock).
  DemoReply Start(double now_seconds);
  // POST /api/demo/input {"take": id, "input": [...]}: what the keys ask for now, one value per
  // control input in [-1, 1]; used from the next control step on.
  DemoReply Input(const std::string& body);
  // A live take's frames missed (the process was not scheduled) that one Advance still steps.
  static constexpr double kMaxCatchUpSeconds = 0.25;

  // Steps every frame due by now_seconds (a live take only), at most kMaxCatchUpSeconds of them:
  // beyond that the take's clock pauses, so a starved server slows a take down instead of
  // stepping it unseen. True when something changed.
  bool Advance(double now_seconds);
  // POST /api/demo/preview {"controls": [...]}: Fetch's chunk editor; rolls the controls out and
  // makes them the current take (finished at once).
  DemoReply Preview(const std::string& body);
  // POST /api/demo/keep {"take": id}: keeps a finished take as a demonstration (saved now).
  DemoReply Keep(const std::string& body);
  // POST /api/demo/finish {}: the person is done (at least one kept); the session may start.
  DemoReply Finish();

  // What every page follows (the "demo" server-sent event): mode, keys, takes (without geometry),
  // the live take's step and, when it changed since `viewer_version_seen`, its geometry.
  nlohmann::json StateJson() const;
  // The current take's geometry (Domain::ViewerJson of its rollout so far), or null.
  const nlohmann::json& viewer() const { return viewer_; }
  // Bumped on every change of StateJson; viewer_version() on every change of viewer().
  int64_t version() const { return version_; }
  int64_t viewer_version() const { return viewer_version_; }

  // The kept demonstrations, oldest first (what the demonstrations file holds).
  std::vector<Trajectory> Kept() const;
  // The demonstration domain (its options are the demonstrations file's domain_options).
  const Domain& domain() const { return *domain_; }
  const nlohmann::json& demonstration_options() const { return demo_options_; }

 private:
  struct Take {
    int64_t id = 0;
    Eigen::VectorXd controls;
    std::optional<Trajectory> trajectory;  // set once finished: the full rollout
    bool kept = false;
    double started = 0.0, ended = 0.0;  // steady seconds (live takes)
    int frames = 0;                     // frames stepped (live takes)
  };
  void RollOutCurrent();  // viewer_ from the current take's controls (the rest at rest)
  void FinishCurrent(double now_seconds);
  void DropOldTakes();  // the oldest unkept takes, down to kMaxTakes - 1
  void SaveTakes() const;
  void SaveKept() const;

  DemonstrationRecorderOptions options_;
  nlohmann::json demo_options_;
  std::unique_ptr<Domain> domain_;
  std::unique_ptr<DomainWorkspace> workspace_;
  Mode mode_ = Mode::kLive;
  int inputs_ = 2;         // control inputs per step
  int control_steps_ = 0;  // ControlDim() / inputs_
  int frames_per_control_ = 1;
  double frame_seconds_ = 0.1;
  Eigen::VectorXd rest_;  // the control that means "no key held"
  Eigen::VectorXd input_;
  std::vector<Take> takes_;
  int64_t next_id_ = 1;
  bool recording_ = false;
  bool finished_ = false;
  int frame_ = 0;  // frames stepped in the live take
  nlohmann::json viewer_;
  int64_t version_ = 0, viewer_version_ = 0;
};

}  // namespace dempref
