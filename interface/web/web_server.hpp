#pragma once
// dempref-web's HTTP side (cpp-httplib): the page's own files (a fixed list, loaded at start-up:
// nothing else on disk is ever served), a JSON API and a server-sent event stream over a WebState.
// The socket is bound in the constructor, before anything else happens, so a caller can move the
// rest of the process into another network namespace and the page stays where it was bound.
//
//   GET  /api/state   the small state (WebState::StateJson)
//   GET  /api/query   the open query with every option's geometry
//   GET  /api/events  server-sent events: "state" with the state on every change
//   POST /api/answer  {"session", "query_id", "answer": [indices, best first]}; validated again
//   GET  /api/result  the download: every answered query with its features, what was learned,
//                     the demonstrations
//
// With a DemonstrationRecorder (SetRecorder), the demonstration view before the queries:
//   GET  /api/demo            its state with the current take's geometry
//   POST /api/demo/start      a new live take; /api/demo/input {"take", "input": [...]} the keys
//   POST /api/demo/preview    {"controls": [...]}: Fetch's chunk editor, rolled out at once
//   POST /api/demo/keep       {"take"}: keep a take (saved); /api/demo/finish {}: start the session
// and /api/events adds "demo" events (the state, with the geometry whenever it changed).
//
// Security: 127.0.0.1 by default, and then the Host header must name the loopback (no DNS
// rebinding). With a token (required for any other address) every request must carry it: as
// ?token=, as "Authorization: token ..." or as the cookie the first tokened request sets (what the
// page's own module imports rely on). Bodies over max_body_bytes get 413, a body that is not JSON
// 400 with the parser's message, an answer that is not "application/json" 415 (which also keeps
// other sites' forms out).

#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "interface/web/demonstration_recorder.hpp"
#include "interface/web/web_state.hpp"

namespace httplib {
class Server;
struct Request;
struct Response;
}  // namespace httplib

namespace dempref {

struct WebServerOptions {
  std::string host = "127.0.0.1";
  int port = 8765;    // 0: any free port (see WebServer::port())
  std::string token;  // empty: none (allowed only on 127.0.0.1)
  // The page's folder: index.html and the rest, and node_modules/ with three and sortablejs.
  std::string assets_dir;
  std::size_t max_body_bytes = 64 * 1024;
  int max_event_streams = 8;  // open pages at once; each holds one of the threads
  int threads = 24;           // HTTP worker threads (a browser keeps up to 6 connections a page)
  bool IsValid(std::string* why) const;
};

// A random 32-hex-digit access token (from the kernel's random source).
std::string MakeAccessToken();

// What the LCM side must publish: an answer the page posted and WebState accepted.
struct WebOutgoingAnswer {
  ReceivedQuery query;
  Answer answer;
};

struct WebServerStats {
  int64_t requests = 0;
  int64_t refused_token = 0;
  int64_t refused_host = 0;
  int64_t client_errors = 0;  // 4xx replies other than the two above
  int64_t answers_accepted = 0;
  int64_t event_streams_opened = 0;
};

class WebServer {
 public:
  // Loads the page's files and binds the socket. Throws std::invalid_argument for bad options and
  // std::runtime_error naming the missing file or the address that cannot be bound.
  explicit WebServer(WebServerOptions options);
  ~WebServer();
  WebServer(const WebServer&) = delete;
  WebServer& operator=(const WebServer&) = delete;

  // Serves on a thread of its own until Stop().
  void Start();
  // Ends every event stream and the server; idempotent.
  void Stop();

  int port() const { return port_; }
  // The address to open, with the token when there is one.
  std::string Url() const;

  // Changes the state under the lock and wakes every event stream: f(WebState&).
  template <typename F>
  void Update(F&& f) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      f(state_);
    }
    changed_.notify_all();
  }
  // Reads the state under the lock: f(const WebState&).
  template <typename F>
  auto Read(F&& f) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return f(static_cast<const WebState&>(state_));
  }

  // Turns the demonstration view on (before Start()).
  void SetRecorder(std::unique_ptr<DemonstrationRecorder> recorder) {
    recorder_ = std::move(recorder);
  }
  // f(DemonstrationRecorder*) under the lock (null without a recorder); wakes every event stream.
  template <typename F>
  auto UpdateRecorder(F&& f) {
    struct Notify {
      std::condition_variable* cv;
      ~Notify() { cv->notify_all(); }
    } notify{&changed_};
    std::lock_guard<std::mutex> lock(mutex_);
    return f(recorder_.get());
  }

  // Answers accepted since the last call, oldest first. wake_fd() becomes readable when there are
  // some (for a poll loop); DrainWake() empties it.
  std::vector<WebOutgoingAnswer> TakeOutbox();
  int wake_fd() const { return wake_pipe_[0]; }
  // Makes wake_fd() readable (a new answer to publish, a take to step, a result to show).
  void Wake();
  void DrainWake();

  WebServerStats stats() const;
  nlohmann::json StatsJson() const;

 private:
  struct Asset {
    std::string content_type;
    std::string body;
  };
  void LoadAssets();
  void Route();
  // The token and Host checks; on refusal the response is filled in.
  bool Authorised(const httplib::Request& request, httplib::Response& response);
  void Count(int http_status);
  // The demonstration routes (SetRecorder).
  void RouteDemo();

  WebServerOptions options_;
  std::unique_ptr<httplib::Server> server_;
  std::map<std::string, Asset> assets_;
  int port_ = -1;
  std::thread thread_;
  int wake_pipe_[2] = {-1, -1};

  mutable std::mutex mutex_;  // guards everything below
  std::condition_variable changed_;
  WebState state_;
  std::unique_ptr<DemonstrationRecorder> recorder_;
  std::vector<WebOutgoingAnswer> outbox_;
  WebServerStats stats_;
  int open_streams_ = 0;
  bool stopping_ = false;
};

}  // namespace dempref
