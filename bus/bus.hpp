#pragma once
// Bus: the one place that talks to lcm::LCM (Drake's DrakeLcmInterface idea). Typed Publish<T>
// makes length fields consistent and validates before encoding; typed Subscribe<T> decodes,
// validates and calls a std::function-like handler. Garbage, invalid messages and handler
// exceptions are counted per channel, logged (rate-limited) and never crash the process.
// With a key (BusOptions::key) it signs every message it sends and drops every message received
// without a valid MAC or seen before (bus/auth.hpp), before decoding it.
//
// Threads: Publish() and the counter accessors may be called from any thread. Subscribe(),
// Unsubscribe() and the Handle*() pumps belong to one thread, the one that handles messages.

#include <cstdint>
#include <exception>
#include <lcm/lcm-cpp.hpp>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

#include "bus/auth.hpp"
#include "bus/messages.hpp"
#include "bus/validation.hpp"

namespace dempref::bus {

struct BusOptions {
  // LCM URL. Empty: $LCM_DEFAULT_URL, else LCM's default (udpm). See net_policy.hpp for the rule.
  std::string url;
  // Channels are "<channel_prefix>_<name>", so two sessions can share one bus; empty = "<name>".
  // Letters, digits and '_' only (LCM treats channel names as regular expressions).
  std::string channel_prefix = "DEMPREF";
  // true: the first exception a handler throws is re-raised by HandleOnce()/HandleFor() after
  // lcm_handle returns (it cannot cross LCM's C callback). false: logged and counted only.
  bool rethrow_handler_exceptions = true;
  // Incoming messages that fail IsValid() are dropped and counted; outgoing ones make Publish()
  // throw std::invalid_argument.
  bool validate = true;
  // Refuse URLs that break the network rule (net_policy.hpp). Only turn off for deployments the
  // project has cleared.
  bool enforce_network_policy = true;
  // Messages LCM queues per subscription before it drops new ones (LCM's own default is 30, less
  // than one sample set of chunks).
  int queue_capacity = 256;
  // Deployment key (AuthKey::ReadFile). Set: every message sent carries a MAC under it, and a
  // message received is handled only when its MAC is valid and its (sender, counter) is new.
  // Null: no authentication (ServiceFlags asks for --insecure): messages go out unsigned and any
  // is believed.
  std::shared_ptr<const AuthKey> key;

  bool IsValid(std::string* why) const;
};

// What the bus knows about a received message; handlers may take it as a second argument.
struct MessageInfo {
  const std::string& channel;  // full channel name
  int64_t recv_utime;          // when LCM received it, microseconds since the epoch
  int size_bytes;              // encoded size
};

// Counters of one full channel name. drops maps a reason to a count: the bus uses "decode",
// "invalid" and "handler_exception", and with a key "unsigned", "bad_mac" and "replay"; owners
// add their own with CountDrop().
struct ChannelCounters {
  int64_t published = 0;        // messages handed to LCM
  int64_t published_bytes = 0;  // their encoded bytes (LCM's own headers and fragments not counted)
  int64_t publish_failures = 0;  // LCM refused to send
  int64_t received = 0;          // messages delivered to a subscription (decoded or not)
  int64_t received_bytes = 0;    // their encoded bytes
  int64_t handled = 0;           // handler calls (even ones that threw)
  int64_t decode_failures = 0;   // bytes that are not this type (wrong fingerprint, truncated, ...)
  int64_t invalid = 0;           // decoded but failed IsValid()
  int64_t unauthenticated = 0;   // with a key: no valid MAC, or a replay (dropped before decoding)
  // With a key: the most distinct senders (key holders' Bus instances) one subscription of this
  // channel accepted messages from.
  int64_t authenticated_senders = 0;
  int64_t handler_exceptions = 0;
  std::map<std::string, int64_t> drops;
  std::string last_problem;  // text of the latest warning on this channel
};

class Bus;

// Told of every message a subscription is about to take (its authentication, decoding and
// handler) and when it is done, on the pumping thread, with the full channel name: lets an owner
// account its time per channel (the coordinator's CPU accounting). Must not throw.
class DispatchObserver {
 public:
  virtual ~DispatchObserver() = default;
  virtual void BeforeDispatch(const std::string& channel) noexcept = 0;
  virtual void AfterDispatch(const std::string& channel) noexcept = 0;
};

namespace internal {

// Has SetLengths(T*) / IsValid(const T&, std::string*) overloads (all dempref_lcm types do;
// other lcm-gen types pass through unchecked).
template <class T, class = void>
struct HasSetLengths : std::false_type {};
template <class T>
struct HasSetLengths<T, std::void_t<decltype(SetLengths(std::declval<T*>()))>> : std::true_type {};
template <class T, class = void>
struct HasIsValid : std::false_type {};
template <class T>
struct HasIsValid<
    T, std::void_t<decltype(IsValid(std::declval<const T&>(), std::declval<std::string*>()))>>
    : std::true_type {};

// The object LCM 1.3.1 calls back (it has no lambda subscribe, only member functions).
class SubscriptionBase {
 public:
  SubscriptionBase(Bus* bus, std::string channel) : bus_(bus), channel_(std::move(channel)) {}
  virtual ~SubscriptionBase() = default;
  // Trampoline LCM calls from inside lcm_handle(); never lets an exception into LCM's C code.
  // Counts the message, authenticates it (with a key), then dispatches it.
  void OnMessage(const lcm::ReceiveBuffer* rbuf, const std::string& channel);
  const std::string& channel() const { return channel_; }

 protected:
  virtual void Dispatch(const lcm::ReceiveBuffer& rbuf, const std::string& channel) = 0;
  void CountReceived(std::uint32_t bytes);
  void CountDecodeFailure(const char* type, const std::string& why);
  void CountInvalid(const std::string& why);
  void CountHandled();
  void RecordHandlerException(std::exception_ptr error);
  bool validate() const;

 private:
  // With a key: false (counted) unless the MAC is valid and the (sender, counter) new.
  bool Authenticate(const lcm::ReceiveBuffer& rbuf);

  Bus* bus_;
  std::string channel_;
  ReplayGuard replay_guard_;  // per subscription: two on one channel each see every message
};

template <class T, class Handler>
class TypedSubscription final : public SubscriptionBase {
 public:
  TypedSubscription(Bus* bus, std::string channel, Handler handler)
      : SubscriptionBase(bus, std::move(channel)), handler_(std::move(handler)) {}

 private:
  void Dispatch(const lcm::ReceiveBuffer& rbuf, const std::string& channel) override {
    T msg;
    int status = -1;
    std::string why;
    if (rbuf.data_size > static_cast<uint32_t>(INT32_MAX)) {
      why = "message too large";
    } else {
      try {
        status = msg.decode(rbuf.data, 0, static_cast<int>(rbuf.data_size));
        if (status >= 0 && status != static_cast<int>(rbuf.data_size)) {
          why = std::to_string(rbuf.data_size - static_cast<uint32_t>(status)) + " trailing bytes";
          status = -1;
        }
      } catch (const std::exception& e) {
        status = -1;
        why = e.what();
      }
    }
    if (status < 0) {
      CountDecodeFailure(T::getTypeName(), why);
      return;
    }
    if constexpr (HasIsValid<T>::value) {
      if (validate() && !IsValid(msg, &why)) {
        CountInvalid(why);
        return;
      }
    }
    CountHandled();
    try {
      if constexpr (std::is_invocable_v<Handler&, const T&, const MessageInfo&>) {
        handler_(msg, MessageInfo{channel, rbuf.recv_utime, static_cast<int>(rbuf.data_size)});
      } else {
        handler_(msg);
      }
    } catch (...) {
      RecordHandlerException(std::current_exception());
    }
  }

  Handler handler_;
};

}  // namespace internal

class Bus {
 public:
  using SubscriptionId = int;

  // Throws std::invalid_argument for bad options or a URL the network rule forbids, and
  // std::runtime_error when LCM cannot start with the URL.
  explicit Bus(BusOptions options = {});
  ~Bus();
  Bus(const Bus&) = delete;
  Bus& operator=(const Bus&) = delete;

  // The observer of every dispatch (may be null: none); it must outlive its use. Set it while no
  // thread pumps.
  void set_dispatch_observer(DispatchObserver* observer) { dispatch_observer_ = observer; }

  // The URL in use (after $LCM_DEFAULT_URL and LCM's default).
  const std::string& url() const { return url_; }
  const BusOptions& options() const { return options_; }

  // Full channel name of a short name: "<prefix>_<name>" or "<name>" without a prefix. Throws
  // std::invalid_argument unless name is [A-Za-z0-9_]+.
  std::string Channel(std::string_view name) const;

  // Sets the length fields from the vectors (a copy: the argument is taken by value, move to
  // avoid it), checks IsValid() when validation is on, encodes and sends. Throws
  // std::invalid_argument for an invalid message, std::runtime_error when LCM fails.
  template <class T>
  void Publish(std::string_view name, T msg);
  // Publish on the type's default channel (DefaultChannel<T>).
  template <class T>
  void Publish(T msg) {
    Publish(DefaultChannel<T>::kName, std::move(msg));
  }
  // Sends bytes as they are (tests of hostile input; replays).
  void PublishRaw(std::string_view name, const void* data, int size);
  // Sends bytes as if they were an encoding: the last kAuthTrailerBytes are overwritten with this
  // bus's sender, next counter and MAC, as Publish() does (a key holder's hostile input, which
  // must reach the decoders). Shorter buffers go out as they are.
  void PublishRawSigned(std::string_view name, const void* data, int size);

  // This bus's random sender id (auth_sender of everything it sends).
  int64_t sender_id() const { return sender_id_; }
  // True when the bus has a key (signs and verifies).
  bool authenticated() const { return authenticator_ != nullptr; }

  // Calls handler(const T&) or handler(const T&, const MessageInfo&) for every valid T on the
  // channel, from inside HandleOnce()/HandleFor(). Not from inside a handler.
  template <class T, class Handler>
  SubscriptionId Subscribe(std::string_view name, Handler handler);
  template <class T, class Handler>
  SubscriptionId Subscribe(Handler handler) {
    return Subscribe<T>(DefaultChannel<T>::kName, std::move(handler));
  }
  // Stops a subscription; from inside a handler it takes effect when the handler returns.
  void Unsubscribe(SubscriptionId id);

  // Waits up to timeout_ms (>= 0) for one message and handles it; returns 1 if one was handled,
  // else 0. Re-raises a handler's exception (see BusOptions); throws std::runtime_error when LCM
  // fails.
  int HandleOnce(int timeout_ms);
  // Handles every message arriving within timeout_ms and returns how many; 0 ms handles what is
  // already queued and returns.
  int HandleFor(int timeout_ms);
  // File descriptor that becomes readable when a message waits (for select/poll loops).
  int fileno();

  // Counters of a short channel name (zeros if nothing happened there).
  ChannelCounters Counters(std::string_view name) const;
  // Counters of every channel seen, keyed by full channel name.
  std::map<std::string, ChannelCounters> AllCounters() const;
  // Records an application-level drop (stale session, duplicate, ...) on a short channel name.
  void CountDrop(std::string_view name, const std::string& reason, const std::string& detail = {});

 private:
  friend class internal::SubscriptionBase;

  // sign: fill the trailer (sender, counter, MAC or zeros) of an encoding in place first.
  void PublishEncoded(const std::string& channel, uint8_t* data, int size, bool sign);
  // Takes the next counter and fills the trailer; under write_mutex_, so counters leave in order.
  void SignLocked(const std::string& channel, uint8_t* data, int size);
  // Keeps authenticated_senders at the most one subscription of the channel has accepted.
  void NoteSenders(const std::string& channel, std::size_t senders);
  SubscriptionId AddSubscription(std::unique_ptr<internal::SubscriptionBase> subscription);
  void RemoveSubscription(SubscriptionId id);
  // Counter update under the lock; logs when the count reaches a power of two.
  void Warn(const std::string& channel, const char* reason, int64_t ChannelCounters::*counter,
            const std::string& text);
  void Bump(const std::string& channel, int64_t ChannelCounters::*counter);
  // Bump() of a message count and its byte count together.
  void BumpWithBytes(const std::string& channel, int64_t ChannelCounters::*counter,
                     int64_t ChannelCounters::*bytes_counter, int64_t bytes);
  void RecordHandlerException(const std::string& channel, std::exception_ptr error);
  void FinishHandle(int status);
  // tcpq: turns Nagle's algorithm off on the hub connection (again after LCM reconnects), so a
  // message LCM writes in several pieces is not held for the hub's delayed acknowledgement.
  // Under write_mutex_.
  void KeepNoDelayLocked();

  BusOptions options_;
  std::string url_;
  // Subscriptions are destroyed after lcm_, which still points at them until it is gone.
  std::map<SubscriptionId, std::unique_ptr<internal::SubscriptionBase>> subscriptions_;
  std::map<SubscriptionId, lcm::Subscription*> lcm_subscriptions_;
  std::vector<SubscriptionId> pending_unsubscribes_;
  std::vector<std::unique_ptr<internal::SubscriptionBase>> retired_;
  SubscriptionId next_id_ = 1;
  bool in_handle_ = false;
  std::exception_ptr pending_exception_;
  mutable std::mutex counters_mutex_;
  std::map<std::string, ChannelCounters> counters_;
  // Held around everything that writes to the transport: publish, and subscribe and unsubscribe,
  // which tcpq sends to its hub on the same socket without a lock of its own (a subscription
  // written into the middle of another thread's message corrupts the stream for good).
  std::mutex write_mutex_;
  std::unique_ptr<MessageAuthenticator> authenticator_;  // null without a key
  DispatchObserver* dispatch_observer_ = nullptr;
  const int64_t sender_id_;
  int64_t counter_ = 0;  // the last auth_counter sent; under write_mutex_
  bool tcpq_ = false;
  int nodelay_fd_ = -1;  // the tcpq socket TCP_NODELAY was set on; under write_mutex_
  std::unique_ptr<lcm::LCM> lcm_;
};

template <class T>
void Bus::Publish(std::string_view name, T msg) {
  const std::string channel = Channel(name);
  if constexpr (internal::HasSetLengths<T>::value) SetLengths(&msg);
  if constexpr (internal::HasIsValid<T>::value) {
    std::string why;
    if (options_.validate && !IsValid(msg, &why)) {
      throw std::invalid_argument("Bus::Publish on " + channel + ": invalid " + T::getTypeName() +
                                  ": " + why);
    }
  }
  const int size = msg.getEncodedSize();
  std::vector<uint8_t> buffer(static_cast<std::size_t>(size > 0 ? size : 0));
  const int written = msg.encode(buffer.data(), 0, size);
  if (written < 0) {
    throw std::runtime_error("Bus::Publish on " + channel + ": encoding " + T::getTypeName() +
                             " failed");
  }
  // encode() may write less than getEncodedSize() when a string holds a NUL; send what it wrote.
  // The auth fields are its last bytes: the bus fills them in place.
  static_assert(sizeof(msg.auth_mac) == kAuthMacBytes, "every message ends with the auth fields");
  PublishEncoded(channel, buffer.data(), written, true);
}

template <class T, class Handler>
Bus::SubscriptionId Bus::Subscribe(std::string_view name, Handler handler) {
  static_assert(
      std::is_invocable_v<Handler&, const T&> ||
          std::is_invocable_v<Handler&, const T&, const MessageInfo&>,
      "handler must be callable as handler(const T&) or handler(const T&, const MessageInfo&)");
  if (in_handle_) throw std::logic_error("Bus::Subscribe called from inside a message handler");
  return AddSubscription(std::make_unique<internal::TypedSubscription<T, Handler>>(
      this, Channel(name), std::move(handler)));
}

}  // namespace dempref::bus
