#include "bus/bus.hpp"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>

#include "bus/net_policy.hpp"

namespace dempref::bus {
namespace {

bool IsChannelWord(std::string_view text) {
  for (char c : text) {
    const bool ok =
        (c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_';
    if (!ok) return false;
  }
  return true;
}

// Log the 1st, 2nd, 4th, 8th, ... occurrence: a flood of garbage cannot flood the log.
bool ShouldLog(int64_t count) { return count > 0 && (count & (count - 1)) == 0; }

// Cap of HandleFor(0), so a sender that never pauses cannot keep it from returning.
constexpr int kMaxDrain = 10000;

}  // namespace

bool BusOptions::IsValid(std::string* why) const {
  auto fail = [&](std::string text) {
    if (why != nullptr) *why = std::move(text);
    return false;
  };
  if (!IsChannelWord(channel_prefix)) {
    return fail("BusOptions.channel_prefix '" + channel_prefix +
                "' may hold only letters, digits and '_'");
  }
  if (queue_capacity < 1) return fail("BusOptions.queue_capacity must be >= 1");
  return true;
}

namespace internal {

void SubscriptionBase::OnMessage(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
  DispatchObserver* observer = bus_->dispatch_observer_;
  if (observer != nullptr) observer->BeforeDispatch(channel_);
  try {
    CountReceived(rbuf->data_size);
    if (Authenticate(*rbuf)) Dispatch(*rbuf, channel);
  } catch (...) {
    // Dispatch already guards decode and the handler; this catches failures of the bookkeeping
    // itself (bad_alloc), which must not unwind through LCM's C code either.
    RecordHandlerException(std::current_exception());
  }
  if (observer != nullptr) observer->AfterDispatch(channel_);
}

bool SubscriptionBase::Authenticate(const lcm::ReceiveBuffer& rbuf) {
  const MessageAuthenticator* auth = bus_->authenticator_.get();
  if (auth == nullptr) return true;
  const auto* data = static_cast<const uint8_t*>(rbuf.data);
  const int size =
      rbuf.data_size > static_cast<uint32_t>(INT32_MAX) ? -1 : static_cast<int>(rbuf.data_size);
  const AuthVerdict verdict = auth->Verify(channel_, data, size);
  if (verdict != AuthVerdict::kAuthentic) {
    bus_->Warn(channel_, ToString(verdict), &ChannelCounters::unauthenticated,
               verdict == AuthVerdict::kUnsigned
                   ? "message without a MAC (its sender runs without a key: --insecure)"
                   : "MAC does not match: the sender has another key (every process needs the same "
                     "--key-file) or the bytes were altered (" +
                         std::to_string(rbuf.data_size) + " bytes)");
    return false;
  }
  const AuthTrailer trailer = *ReadAuthTrailer(data, size);
  if (!replay_guard_.Accept(trailer.sender, trailer.counter)) {
    bus_->Warn(channel_, "replay", &ChannelCounters::unauthenticated,
               "sender " + std::to_string(trailer.sender) + " counter " +
                   std::to_string(trailer.counter) + " seen before or too old (newest " +
                   std::to_string(replay_guard_.Newest(trailer.sender)) + ")");
    return false;
  }
  bus_->NoteSenders(channel_, replay_guard_.senders());
  return true;
}

void SubscriptionBase::CountReceived(std::uint32_t bytes) {
  bus_->BumpWithBytes(channel_, &ChannelCounters::received, &ChannelCounters::received_bytes,
                      static_cast<int64_t>(bytes));
}

void SubscriptionBase::CountDecodeFailure(const char* type, const std::string& why) {
  bus_->Warn(channel_, "decode", &ChannelCounters::decode_failures,
             std::string("cannot decode as ") + type + (why.empty() ? "" : ": " + why));
}

void SubscriptionBase::CountInvalid(const std::string& why) {
  bus_->Warn(channel_, "invalid", &ChannelCounters::invalid, why);
}

void SubscriptionBase::CountHandled() { bus_->Bump(channel_, &ChannelCounters::handled); }

void SubscriptionBase::RecordHandlerException(std::exception_ptr error) {
  bus_->RecordHandlerException(channel_, std::move(error));
}

bool SubscriptionBase::validate() const { return bus_->options_.validate; }

}  // namespace internal

Bus::Bus(BusOptions options) : options_(std::move(options)), sender_id_(NewSenderId()) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("Bus: " + why);
  url_ = EffectiveLcmUrl(options_.url);
  if (options_.enforce_network_policy && !UrlAllowed(url_, &why)) {
    throw std::invalid_argument("Bus: " + why);
  }
  if (options_.key) authenticator_ = std::make_unique<MessageAuthenticator>(*options_.key);
  lcm_ = std::make_unique<lcm::LCM>(url_);
  if (!lcm_->good()) {
    throw std::runtime_error("Bus: LCM could not start with URL '" + url_ + "'");
  }
  tcpq_ = url_.rfind("tcpq://", 0) == 0;
  {
    std::lock_guard<std::mutex> lock(write_mutex_);
    KeepNoDelayLocked();
  }
  spdlog::debug("bus: LCM on {} with channel prefix '{}', {}", url_, options_.channel_prefix,
                authenticator_ ? "messages signed and verified" : "no key: unauthenticated");
}

Bus::~Bus() {
  // lcm::LCM's destructor frees its subscriptions; ours (the callback objects) go after it.
  lcm_.reset();
}

std::string Bus::Channel(std::string_view name) const {
  if (name.empty() || !IsChannelWord(name)) {
    throw std::invalid_argument("Bus: channel name '" + std::string(name) +
                                "' must be non-empty letters, digits and '_'");
  }
  if (options_.channel_prefix.empty()) return std::string(name);
  return options_.channel_prefix + "_" + std::string(name);
}

void Bus::PublishRaw(std::string_view name, const void* data, int size) {
  if (size < 0 || (size > 0 && data == nullptr)) {
    throw std::invalid_argument("Bus::PublishRaw: bad buffer (size " + std::to_string(size) + ")");
  }
  // LCM only reads the bytes; the cast is for PublishEncoded's in-place signing, not used here.
  PublishEncoded(Channel(name), static_cast<uint8_t*>(const_cast<void*>(data)), size, false);
}

void Bus::PublishRawSigned(std::string_view name, const void* data, int size) {
  if (size < 0 || (size > 0 && data == nullptr)) {
    throw std::invalid_argument("Bus::PublishRawSigned: bad buffer (size " + std::to_string(size) +
                                ")");
  }
  const auto* bytes = static_cast<const uint8_t*>(data);
  std::vector<uint8_t> copy(bytes, bytes + size);
  PublishEncoded(Channel(name), copy.data(), size, size >= kAuthTrailerBytes);
}

void Bus::SignLocked(const std::string& channel, uint8_t* data, int size) {
  ++counter_;
  if (authenticator_) {
    authenticator_->Sign(channel, sender_id_, counter_, data, size);
  } else {
    WriteUnsignedTrailer(sender_id_, counter_, data, size);
  }
}

void Bus::KeepNoDelayLocked() {
  if (!tcpq_) return;
  const int fd = lcm_->getFileno();
  if (fd < 0 || fd == nodelay_fd_) return;
  const int one = 1;
  if (setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one) != 0) {
    spdlog::warn("bus: cannot set TCP_NODELAY on the tcpq connection to {}: {}", url_,
                 std::strerror(errno));
  }
  nodelay_fd_ = fd;
}

void Bus::PublishEncoded(const std::string& channel, uint8_t* data, int size, bool sign) {
  int status;
  {
    std::lock_guard<std::mutex> lock(write_mutex_);
    if (sign) SignLocked(channel, data, size);
    status = lcm_->publish(channel, data, static_cast<unsigned int>(size));
    KeepNoDelayLocked();  // a publish may have reconnected
  }
  if (status != 0) {
    Warn(channel, "publish", &ChannelCounters::publish_failures,
         "LCM could not send " + std::to_string(size) + " bytes");
    throw std::runtime_error("Bus::Publish on " + channel + ": LCM could not send " +
                             std::to_string(size) + " bytes on " + url_);
  }
  BumpWithBytes(channel, &ChannelCounters::published, &ChannelCounters::published_bytes, size);
}

Bus::SubscriptionId Bus::AddSubscription(std::unique_ptr<internal::SubscriptionBase> subscription) {
  internal::SubscriptionBase* raw = subscription.get();
  lcm::Subscription* lcm_subscription;
  {
    std::lock_guard<std::mutex> lock(write_mutex_);
    lcm_subscription = lcm_->subscribe(raw->channel(), &internal::SubscriptionBase::OnMessage, raw);
  }
  if (lcm_subscription == nullptr) {
    throw std::runtime_error("Bus::Subscribe: LCM refused channel " + raw->channel());
  }
  lcm_subscription->setQueueCapacity(options_.queue_capacity);
  const SubscriptionId id = next_id_++;
  subscriptions_[id] = std::move(subscription);
  lcm_subscriptions_[id] = lcm_subscription;
  return id;
}

void Bus::Unsubscribe(SubscriptionId id) {
  if (subscriptions_.count(id) == 0) {
    throw std::invalid_argument("Bus::Unsubscribe: no subscription " + std::to_string(id));
  }
  if (in_handle_) {
    pending_unsubscribes_.push_back(id);
    return;
  }
  RemoveSubscription(id);
}

void Bus::RemoveSubscription(SubscriptionId id) {
  auto it = lcm_subscriptions_.find(id);
  if (it == lcm_subscriptions_.end()) return;
  {
    std::lock_guard<std::mutex> lock(write_mutex_);
    lcm_->unsubscribe(it->second);
  }
  lcm_subscriptions_.erase(it);
  subscriptions_.erase(id);
}

int Bus::fileno() { return lcm_->getFileno(); }

void Bus::FinishHandle(int status) {
  in_handle_ = false;
  for (SubscriptionId id : pending_unsubscribes_) RemoveSubscription(id);
  pending_unsubscribes_.clear();
  if (status < 0) throw std::runtime_error("Bus: lcm_handle failed on " + url_);
  if (pending_exception_) {
    std::exception_ptr error = std::move(pending_exception_);
    pending_exception_ = nullptr;
    std::rethrow_exception(error);
  }
}

int Bus::HandleOnce(int timeout_ms) {
  if (timeout_ms < 0) throw std::invalid_argument("Bus::HandleOnce: timeout_ms must be >= 0");
  if (in_handle_) throw std::logic_error("Bus::HandleOnce called from inside a message handler");
  in_handle_ = true;
  errno = 0;
  int status = lcm_->handleTimeout(timeout_ms);
  if (tcpq_) {
    std::lock_guard<std::mutex> lock(write_mutex_);
    KeepNoDelayLocked();  // handling may have reconnected
  }
  // A signal (e.g. the SIGTERM a service stops on) interrupts LCM's select(): nothing was handled.
  if (status < 0 && errno == EINTR) status = 0;
  FinishHandle(status);
  return status > 0 ? 1 : 0;
}

int Bus::HandleFor(int timeout_ms) {
  if (timeout_ms < 0) throw std::invalid_argument("Bus::HandleFor: timeout_ms must be >= 0");
  int handled = 0;
  if (timeout_ms == 0) {
    while (handled < kMaxDrain && HandleOnce(0) > 0) ++handled;
    return handled;
  }
  using Clock = std::chrono::steady_clock;
  const Clock::time_point deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) break;
    handled += HandleOnce(static_cast<int>(left));
  }
  return handled;
}

void Bus::NoteSenders(const std::string& channel, std::size_t senders) {
  std::lock_guard<std::mutex> lock(counters_mutex_);
  int64_t& most = counters_[channel].authenticated_senders;
  most = std::max(most, static_cast<int64_t>(senders));
}

void Bus::Bump(const std::string& channel, int64_t ChannelCounters::*counter) {
  std::lock_guard<std::mutex> lock(counters_mutex_);
  ++(counters_[channel].*counter);
}

void Bus::BumpWithBytes(const std::string& channel, int64_t ChannelCounters::*counter,
                        int64_t ChannelCounters::*bytes_counter, int64_t bytes) {
  std::lock_guard<std::mutex> lock(counters_mutex_);
  ChannelCounters& c = counters_[channel];
  ++(c.*counter);
  c.*bytes_counter += bytes;
}

void Bus::Warn(const std::string& channel, const char* reason, int64_t ChannelCounters::*counter,
               const std::string& text) {
  int64_t count;
  {
    std::lock_guard<std::mutex> lock(counters_mutex_);
    ChannelCounters& c = counters_[channel];
    ++(c.*counter);
    count = ++c.drops[reason];
    c.last_problem = text;
  }
  if (ShouldLog(count)) spdlog::warn("bus: {} on {} (#{}): {}", reason, channel, count, text);
}

void Bus::RecordHandlerException(const std::string& channel, std::exception_ptr error) {
  std::string text = "unknown exception";
  try {
    std::rethrow_exception(error);
  } catch (const std::exception& e) {
    text = e.what();
  } catch (...) {
  }
  int64_t count;
  {
    std::lock_guard<std::mutex> lock(counters_mutex_);
    ChannelCounters& c = counters_[channel];
    ++c.handler_exceptions;
    count = ++c.drops["handler_exception"];
    c.last_problem = "handler threw: " + text;
  }
  if (options_.rethrow_handler_exceptions) {
    if (!pending_exception_) pending_exception_ = std::move(error);
    spdlog::debug("bus: handler on {} threw (re-raised after handle): {}", channel, text);
  } else if (ShouldLog(count)) {
    spdlog::error("bus: handler on {} threw (#{}): {}", channel, count, text);
  }
}

ChannelCounters Bus::Counters(std::string_view name) const {
  const std::string channel = Channel(name);
  std::lock_guard<std::mutex> lock(counters_mutex_);
  auto it = counters_.find(channel);
  return it == counters_.end() ? ChannelCounters{} : it->second;
}

std::map<std::string, ChannelCounters> Bus::AllCounters() const {
  std::lock_guard<std::mutex> lock(counters_mutex_);
  return counters_;
}

void Bus::CountDrop(std::string_view name, const std::string& reason, const std::string& detail) {
  const std::string channel = Channel(name);
  int64_t count;
  {
    std::lock_guard<std::mutex> lock(counters_mutex_);
    ChannelCounters& c = counters_[channel];
    count = ++c.drops[reason];
    if (!detail.empty()) c.last_problem = reason + ": " + detail;
  }
  if (ShouldLog(count))
    spdlog::info("bus: dropped on {} (#{} {}): {}", channel, count, reason, detail);
}

}  // namespace dempref::bus
