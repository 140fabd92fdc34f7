#pragma once
// What the page's "learned so far" panel shows, gathered from what already travels on the bus: the
// posterior's mean and spread per feature from the search sample set the coordinator sends the
// workers (sample_chunk_t, reassembled by bus::SampleSetReceiver), m after each answer
// (session_status_t, when a true weight is known), the wait from an answer to the next query, and
// the workers (worker_heartbeat_t). A pure state machine over an injected clock, like WebState.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bus/messages.hpp"

namespace dempref {

class LearningView {
 public:
  // A worker not heard for this long is shown as lost (its heartbeat comes twice a second).
  static constexpr double kWorkerLostSeconds = 3.0;
  // Posterior versions and queries kept for the panel (the newest).
  static constexpr std::size_t kMaxHistory = 500;

  // now_utime: when it was heard, microseconds since the Unix epoch on this machine's clock (the
  // page says how long ago from it).
  void OnHeartbeat(const dempref_lcm::worker_heartbeat_t& beat, int64_t now_utime);
  // A complete posterior sample set (one w per row) of session_id's posterior_version.
  void OnSampleSet(int64_t session_id, int64_t posterior_version, const Eigen::MatrixXd& samples);
  // session_status_t: m after query_index answers, when known, and the posterior mean.
  void OnStatus(const dempref_lcm::session_status_t& status);
  // A query shown (query_t's send time), and our answer to one acknowledged (when, here).
  void OnQuery(int64_t session_id, int64_t query_id, int64_t published_utime);
  void OnAnswerSaved(int64_t query_id, int64_t saved_utime);

  // {"posterior": [{version, mean (normalised, as the session reports it), sd}], "m": [{answers,
  // m}], "latency": [{query_id, seconds}], "workers": [{id, host, threads, status, busy,
  // starts_in_progress, heard_utime, lost}], "worker_lost_seconds"}. busy: running starts now.
  nlohmann::json Json(int64_t now_utime) const;
  // The newest posterior's mean (normalised) and version, from session_status_t (the coordinator's
  // mean, after every answer including the last) or a sample set; false before either.
  bool LatestMean(Eigen::VectorXd* mean, int64_t* version) const;

 private:
  void Adopt(int64_t session_id);

  struct Worker {
    std::string host;
    int threads = 0;
    std::string status;
    int64_t request_id = -1;
    int starts_in_progress = 0;
    int64_t heard = 0;  // utime
  };
  struct Posterior {
    int64_t version = -1;
    Eigen::VectorXd mean, sd;
  };
  int64_t session_id_ = 0;
  std::map<std::string, Worker> workers_;
  std::vector<Posterior> posteriors_;
  Eigen::VectorXd status_mean_;           // the newest session_status_t's posterior_mean
  int64_t status_version_ = -1;           // and its posterior_version (-1: none yet)
  std::map<int32_t, double> m_;           // answers given -> m
  std::map<int64_t, int64_t> published_;  // query_id -> query_t utime
  std::map<int64_t, int64_t> saved_;      // query_id -> when our answer was acknowledged
};

}  // namespace dempref
