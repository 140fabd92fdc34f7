#include "coordinator/status_publisher.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "bus/ids.hpp"
#include "bus/validation.hpp"

namespace dempref {

StatusPublisher::StatusPublisher(bus::Bus* bus, int64_t session_id, std::string domain,
                                 int num_queries, double period_seconds)
    : bus_(bus), period_(period_seconds) {
  if (!bus_ || session_id == 0 || !(period_seconds > 0.0)) {
    throw std::invalid_argument("status publisher: needs a bus, a session id and a period > 0");
  }
  status_.session_id = session_id;
  status_.domain = std::move(domain);
  status_.state = "starting";
  status_.query_index = 0;
  status_.num_queries = std::max(-1, num_queries);
  status_.posterior_version = -1;
  status_.workers_alive = 0;
  status_.m_known = false;
  status_.m = 0.0;
  thread_ = std::thread([this] { Loop(); });
}

StatusPublisher::~StatusPublisher() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  thread_.join();
}

void StatusPublisher::SetState(const std::string& state, const std::string& message) {
  std::lock_guard<std::mutex> lock(mutex_);
  status_.state = bus::SanitizeText(state, bus::kMaxNameLength, bus::TextRule::kLine);
  status_.message = bus::SanitizeText(message, bus::kMaxTextLength, bus::TextRule::kMultiline);
  dirty_ = true;
  cv_.notify_all();
}

void StatusPublisher::SetProgress(int query_index, int64_t posterior_version) {
  std::lock_guard<std::mutex> lock(mutex_);
  status_.query_index = std::max(0, query_index);
  status_.posterior_version = std::max<int64_t>(-1, posterior_version);
  dirty_ = true;
  cv_.notify_all();
}

void StatusPublisher::SetM(double m) {
  if (!std::isfinite(m)) return;
  std::lock_guard<std::mutex> lock(mutex_);
  status_.m_known = true;
  status_.m = std::clamp(m, -1.0, 1.0);
}

void StatusPublisher::SetPosteriorMean(const std::vector<double>& mean) {
  for (double v : mean)
    if (!std::isfinite(v)) return;
  std::lock_guard<std::mutex> lock(mutex_);
  status_.posterior_mean = mean;
  dirty_ = true;
  cv_.notify_all();
}

void StatusPublisher::SetWorkersAlive(int workers) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (status_.workers_alive != workers) dirty_ = true;
  status_.workers_alive = std::max(0, workers);
}

void StatusPublisher::PublishLocked() {
  status_.utime = bus::NowUtime();
  try {
    bus_->Publish(status_);
  } catch (const std::exception& e) {
    spdlog::warn("coordinator: status not published: {}", e.what());
  }
  dirty_ = false;
}

void StatusPublisher::Loop() {
  std::unique_lock<std::mutex> lock(mutex_);
  while (!stopping_) {
    PublishLocked();
    cv_.wait_for(lock, std::chrono::duration<double>(period_), [&] { return stopping_ || dirty_; });
  }
  PublishLocked();
}

}  // namespace dempref
