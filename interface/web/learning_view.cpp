#include "interface/web/learning_view.hpp"

#include <algorithm>
#include <cmath>

#include "domains/trajectory_io.hpp"

namespace dempref {

void LearningView::Adopt(int64_t session_id) {
  if (session_id == 0 || session_id == session_id_) return;
  session_id_ = session_id;
  posteriors_.clear();
  status_mean_.resize(0);
  status_version_ = -1;
  m_.clear();
  published_.clear();
  saved_.clear();
}

void LearningView::OnHeartbeat(const dempref_lcm::worker_heartbeat_t& beat, int64_t now_utime) {
  // Workers of another session are not this session's; a worker not serving one yet is shown.
  if (beat.session_id != 0 && session_id_ != 0 && beat.session_id != session_id_) return;
  Worker& w = workers_[beat.worker_id];
  w.host = beat.host;
  w.threads = beat.threads;
  w.status = beat.status;
  w.request_id = beat.request_id;
  w.starts_in_progress = beat.starts_in_progress;
  w.heard = now_utime;
  if (workers_.size() > 256) {  // bounded under a flood of made-up worker ids: forget the oldest
    auto oldest = std::min_element(
        workers_.begin(), workers_.end(),
        [](const auto& a, const auto& b) { return a.second.heard < b.second.heard; });
    workers_.erase(oldest);
  }
}

void LearningView::OnSampleSet(int64_t session_id, int64_t posterior_version,
                               const Eigen::MatrixXd& samples) {
  Adopt(session_id);
  if (session_id != session_id_ || samples.rows() < 1) return;
  if (!posteriors_.empty() && posteriors_.back().version >= posterior_version) return;
  Posterior p;
  p.version = posterior_version;
  const Eigen::VectorXd mean = samples.colwise().mean().transpose();
  // As the session reports it: the mean direction (R = w·Φ does not depend on |w|).
  p.mean = mean.norm() > 0.0 ? Eigen::VectorXd(mean.normalized()) : mean;
  p.sd = ((samples.rowwise() - mean.transpose()).array().square().colwise().sum() /
          std::max<Eigen::Index>(1, samples.rows() - 1))
             .sqrt()
             .transpose();
  posteriors_.push_back(std::move(p));
  if (posteriors_.size() > kMaxHistory) posteriors_.erase(posteriors_.begin());
}

void LearningView::OnStatus(const dempref_lcm::session_status_t& status) {
  Adopt(status.session_id);
  if (status.session_id != session_id_) return;
  if (!status.posterior_mean.empty() && status.posterior_version >= status_version_) {
    status_version_ = status.posterior_version;
    status_mean_ = Eigen::Map<const Eigen::VectorXd>(
        status.posterior_mean.data(), static_cast<Eigen::Index>(status.posterior_mean.size()));
  }
  if (!status.m_known) return;
  m_[status.query_index] = status.m;
  if (m_.size() > kMaxHistory) m_.erase(m_.begin());
}

void LearningView::OnQuery(int64_t session_id, int64_t query_id, int64_t published_utime) {
  Adopt(session_id);
  published_[query_id] = published_utime;
  if (published_.size() > kMaxHistory) published_.erase(published_.begin());
}

void LearningView::OnAnswerSaved(int64_t query_id, int64_t saved_utime) {
  saved_[query_id] = saved_utime;
  if (saved_.size() > kMaxHistory) saved_.erase(saved_.begin());
}

nlohmann::json LearningView::Json(int64_t now_utime) const {
  nlohmann::json posterior = nlohmann::json::array();
  for (const Posterior& p : posteriors_)
    posterior.push_back(
        {{"version", p.version}, {"mean", VectorToJson(p.mean)}, {"sd", VectorToJson(p.sd)}});
  nlohmann::json m = nlohmann::json::array();
  for (const auto& [answers, value] : m_) m.push_back({{"answers", answers}, {"m", value}});
  // The person's wait: from the acknowledgement of one answer to the next query's publication.
  nlohmann::json latency = nlohmann::json::array();
  for (auto it = published_.begin(); it != published_.end(); ++it) {
    if (it == published_.begin()) continue;
    const auto previous = saved_.find(std::prev(it)->first);
    if (previous == saved_.end()) continue;
    latency.push_back(
        {{"query_id", it->first}, {"seconds", (it->second - previous->second) * 1e-6}});
  }
  nlohmann::json workers = nlohmann::json::array();
  for (const auto& [id, w] : workers_) {
    workers.push_back({{"id", id},
                       {"host", w.host},
                       {"threads", w.threads},
                       {"status", w.status},
                       {"busy", w.starts_in_progress > 0},
                       {"starts_in_progress", w.starts_in_progress},
                       {"heard_utime", w.heard},
                       {"lost", (now_utime - w.heard) * 1e-6 > kWorkerLostSeconds}});
  }
  return {{"posterior", posterior},
          {"m", m},
          {"latency", latency},
          {"workers", workers},
          {"worker_lost_seconds", kWorkerLostSeconds}};
}

bool LearningView::LatestMean(Eigen::VectorXd* mean, int64_t* version) const {
  // The status's mean is the coordinator's own; it also covers the last answer, after which no
  // sample set is sent. A sample set's mean serves while no status has carried one.
  if (status_version_ >= 0 &&
      (posteriors_.empty() || status_version_ >= posteriors_.back().version)) {
    *mean = status_mean_;
    *version = status_version_;
    return true;
  }
  if (posteriors_.empty()) return false;
  *mean = posteriors_.back().mean;
  *version = posteriors_.back().version;
  return true;
}

}  // namespace dempref
