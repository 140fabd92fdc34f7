#include "interface/web/web_server.hpp"

#include <fcntl.h>
#include <httplib.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

namespace dempref {

namespace {

// Content types carry "; charset=utf-8": besides saying the encoding, that keeps cpp-httplib 0.11
// from compressing JavaScript and JSON on every request (it would brotli-compress three.js, about a
// second of CPU per page load, for a page served over the loopback).
constexpr const char* kJson = "application/json; charset=utf-8";
constexpr const char* kJs = "application/javascript; charset=utf-8";

struct AssetFile {
  const char* url;
  const char* path;  // relative to the assets folder
  const char* content_type;
};

// The only files the server reads: the page and the npm packages' dist files it imports.
constexpr AssetFile kAssetFiles[] = {
    {"/", "index.html", "text/html; charset=utf-8"},
    {"/style.css", "style.css", "text/css; charset=utf-8"},
    {"/app.js", "app.js", kJs},
    {"/timeline.js", "timeline.js", kJs},
    {"/draw2d.js", "draw2d.js", kJs},
    {"/fetch3d.js", "fetch3d.js", kJs},
    {"/answer.js", "answer.js", kJs},
    {"/learning.js", "learning.js", kJs},
    {"/demo.js", "demo.js", kJs},
    {"/vendor/three.module.js", "node_modules/three/build/three.module.js", kJs},
    {"/vendor/three.core.js", "node_modules/three/build/three.core.js", kJs},
    {"/vendor/OrbitControls.js", "node_modules/three/examples/jsm/controls/OrbitControls.js", kJs},
    {"/vendor/sortable.core.esm.js", "node_modules/sortablejs/modular/sortable.core.esm.js", kJs},
};

void SetError(httplib::Response& res, int status, const std::string& message) {
  res.status = status;
  res.set_content(nlohmann::json{{"error", message}}.dump(), kJson);
}

// Compares in time independent of where the strings first differ.
bool SameSecret(const std::string& a, const std::string& b) {
  if (a.size() != b.size()) return false;
  unsigned char diff = 0;
  for (std::size_t i = 0; i < a.size(); ++i) diff |= static_cast<unsigned char>(a[i] ^ b[i]);
  return diff == 0;
}

std::string CookieValue(const std::string& header, const std::string& name) {
  std::istringstream in(header);
  std::string item;
  while (std::getline(in, item, ';')) {
    const auto start = item.find_first_not_of(' ');
    if (start == std::string::npos) continue;
    item = item.substr(start);
    if (item.compare(0, name.size() + 1, name + "=") == 0) return item.substr(name.size() + 1);
  }
  return {};
}

bool IsLoopbackHost(const std::string& host) {
  return host == "127.0.0.1" || host == "localhost" || host == "::1";
}

}  // namespace

bool WebServerOptions::IsValid(std::string* why) const {
  auto fail = [&](const std::string& m) {
    if (why) *why = m;
    return false;
  };
  if (host.empty()) return fail("the listen address is empty");
  if (port < 0 || port > 65535) return fail("port " + std::to_string(port) + " is not in 0..65535");
  if (!IsLoopbackHost(host) && token.empty())
    return fail("listening on " + host + " needs an access token (only 127.0.0.1 may go without)");
  for (char c : token) {
    if (!std::isalnum(static_cast<unsigned char>(c)))
      return fail("the access token may hold letters and digits only");
  }
  if (!token.empty() && token.size() < 16)
    return fail("the access token is shorter than 16 characters");
  if (assets_dir.empty()) return fail("the page's folder (assets_dir) is not set");
  if (max_body_bytes < 256) return fail("max_body_bytes must be >= 256");
  if (max_event_streams < 1) return fail("max_event_streams must be >= 1");
  if (threads < max_event_streams + 2)
    return fail("threads must exceed max_event_streams by 2 or more (streams hold a thread each)");
  return true;
}

std::string MakeAccessToken() {
  std::random_device random;  // the kernel's random source on Linux
  std::string token;
  const char* digits = "0123456789abcdef";
  for (int i = 0; i < 32; ++i) token += digits[random() & 15u];
  return token;
}

WebServer::WebServer(WebServerOptions options) : options_(std::move(options)) {
  std::string why;
  if (!options_.IsValid(&why)) throw std::invalid_argument("web server: " + why);
  LoadAssets();
  if (pipe2(wake_pipe_, O_NONBLOCK | O_CLOEXEC) != 0)
    throw std::runtime_error("web server: cannot make a pipe");
  server_ = std::make_unique<httplib::Server>();
  const int threads = options_.threads;
  server_->new_task_queue = [threads] {
    return new httplib::ThreadPool(static_cast<size_t>(threads));
  };
  // SO_REUSEADDR only: cpp-httplib's default adds SO_REUSEPORT, with which a second dempref-web
  // would share the port and the kernel would deal each page's requests out to both.
  server_->set_socket_options([](int sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
  });
  server_->set_payload_max_length(options_.max_body_bytes);
  server_->set_keep_alive_timeout(2);
  server_->set_read_timeout(10);
  server_->set_write_timeout(10);
  Route();
  if (options_.port == 0) {
    port_ = server_->bind_to_any_port(options_.host);
  } else {
    port_ = server_->bind_to_port(options_.host, options_.port) ? options_.port : -1;
  }
  if (port_ <= 0) {
    throw std::runtime_error("web server: cannot listen on " + options_.host + ":" +
                             std::to_string(options_.port) +
                             " (address in use, or not an address of this machine)");
  }
}

WebServer::~WebServer() {
  Stop();
  for (int fd : wake_pipe_) {
    if (fd >= 0) close(fd);
  }
}

void WebServer::LoadAssets() {
  for (const AssetFile& f : kAssetFiles) {
    const std::string path = options_.assets_dir + "/" + f.path;
    std::ifstream in(path, std::ios::binary);
    std::ostringstream body;
    if (!in || !(body << in.rdbuf())) {
      throw std::runtime_error("web server: cannot read the page's file " + path +
                               (std::string(f.path).rfind("node_modules", 0) == 0
                                    ? " (install the page's packages: npm ci in interface/web, "
                                      "as scripts/install-deps.sh does)"
                                    : ""));
    }
    assets_[f.url] = Asset{f.content_type, body.str()};
  }
}

void WebServer::Start() {
  if (thread_.joinable()) return;
  thread_ = std::thread([this] { server_->listen_after_bind(); });
}

void WebServer::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stopping_ = true;
  }
  changed_.notify_all();
  if (server_) server_->stop();
  if (thread_.joinable()) thread_.join();
}

std::string WebServer::Url() const {
  const std::string host =
      options_.host.find(':') != std::string::npos ? "[" + options_.host + "]" : options_.host;
  std::string url = "http://" + host + ":" + std::to_string(port_) + "/";
  if (!options_.token.empty()) url += "?token=" + options_.token;
  return url;
}

std::vector<WebOutgoingAnswer> WebServer::TakeOutbox() {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<WebOutgoingAnswer> out;
  out.swap(outbox_);
  return out;
}

void WebServer::DrainWake() {
  char buffer[64];
  while (read(wake_pipe_[0], buffer, sizeof buffer) > 0) {
  }
}

WebServerStats WebServer::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

nlohmann::json WebServer::StatsJson() const {
  const WebServerStats s = stats();
  return {{"requests", s.requests},
          {"refused_token", s.refused_token},
          {"refused_host", s.refused_host},
          {"client_errors", s.client_errors},
          {"answers_accepted", s.answers_accepted},
          {"event_streams_opened", s.event_streams_opened}};
}

void WebServer::Count(int http_status) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++stats_.requests;
  if (http_status >= 400 && http_status < 500) ++stats_.client_errors;
}

bool WebServer::Authorised(const httplib::Request& req, httplib::Response& res) {
  if (options_.token.empty()) {
    // Without a token only this machine can connect; the Host check keeps a web site that
    // rebinds its name to 127.0.0.1 from reading the page.
    const std::string host = req.get_header_value("Host");
    const std::string port = ":" + std::to_string(port_);
    const bool ok =
        host == "127.0.0.1" + port || host == "localhost" + port || host == "[::1]" + port;
    if (!ok) {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        ++stats_.refused_host;
      }
      SetError(res, 403,
               "Host \"" + host.substr(0, 80) + "\" is not this server's loopback address");
      return false;
    }
    return true;
  }
  std::string given = req.get_param_value("token");
  bool from_query = !given.empty();
  if (given.empty()) {
    const std::string auth = req.get_header_value("Authorization");
    for (const char* scheme : {"token ", "Bearer "}) {
      if (auth.rfind(scheme, 0) == 0) given = auth.substr(std::string(scheme).size());
    }
  }
  if (given.empty()) given = CookieValue(req.get_header_value("Cookie"), "dempref_token");
  if (!SameSecret(given, options_.token)) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++stats_.refused_token;
    }
    SetError(res, 403,
             given.empty() ? "this server needs its access token: open the URL dempref-web printed"
                           : "wrong access token: open the URL dempref-web printed");
    return false;
  }
  if (from_query) {
    res.set_header("Set-Cookie",
                   "dempref_token=" + options_.token + "; Path=/; HttpOnly; SameSite=Strict");
  }
  return true;
}

void WebServer::Wake() {
  const char byte = 1;
  if (write(wake_pipe_[1], &byte, 1) < 0) {
    // The pipe is full, so the poll loop is already awake.
  }
}

void WebServer::RouteDemo() {
  httplib::Server& s = *server_;
  // Every demonstration request: none without a recorder; the body must be JSON.
  const auto handle = [this](bool post, auto&& f) {
    return [this, post, f](const httplib::Request& req, httplib::Response& res) {
      if (post && req.get_header_value("Content-Type").rfind("application/json", 0) != 0) {
        SetError(res, 415,
                 "send application/json, got \"" +
                     req.get_header_value("Content-Type").substr(0, 80) + "\"");
        return;
      }
      DemoReply reply = UpdateRecorder([&](DemonstrationRecorder* r) {
        if (!r) {
          return DemoReply{404,
                           {{"error",
                             "no demonstrations here: dempref-web runs without "
                             "--demonstrate"}}};
        }
        return f(*r, req);
      });
      if (reply.http_status < 300) Wake();
      // What the person did (not every key's input): a log to tell a lost request from a slow one.
      std::string body = reply.body.dump();
      if (post && req.path != "/api/demo/input") {
        spdlog::info("web: {} -> {} {}", req.path, reply.http_status, body.substr(0, 200));
      }
      res.status = reply.http_status;
      res.set_content(std::move(body), kJson);
    };
  };
  s.Get("/api/demo", handle(false, [](DemonstrationRecorder& r, const httplib::Request&) {
          nlohmann::json body = r.StateJson();
          body["viewer"] = r.viewer();
          return DemoReply{200, std::move(body)};
        }));
  s.Post("/api/demo/start", handle(true, [](DemonstrationRecorder& r, const httplib::Request&) {
           return r.Start(
               std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
                   .count());
         }));
  s.Post("/api/demo/input", handle(true, [](DemonstrationRecorder& r, const httplib::Request& q) {
           return r.Input(q.body);
         }));
  s.Post("/api/demo/preview", handle(true, [](DemonstrationRecorder& r, const httplib::Request& q) {
           return r.Preview(q.body);
         }));
  s.Post("/api/demo/keep", handle(true, [](DemonstrationRecorder& r, const httplib::Request& q) {
           return r.Keep(q.body);
         }));
  s.Post("/api/demo/finish", handle(true, [](DemonstrationRecorder& r, const httplib::Request&) {
           return r.Finish();
         }));
}

void WebServer::Route() {
  httplib::Server& s = *server_;
  s.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Cache-Control", "no-store");
    res.set_header("Referrer-Policy", "no-referrer");
    res.set_header("X-Frame-Options", "DENY");
    if (!Authorised(req, res)) {
      Count(403);
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
  s.set_exception_handler(
      [this](const httplib::Request& req, httplib::Response& res, std::exception_ptr ep) {
        std::string what = "unknown error";
        try {
          if (ep) std::rethrow_exception(ep);
        } catch (const std::exception& e) {
          what = e.what();
        } catch (...) {
        }
        spdlog::error("web: {} {} failed: {}", req.method, req.path, what);
        SetError(res, 500, "internal error: " + what);
      });
  s.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;
    const std::string message = res.status == 404 ? "no such page: " + req.path.substr(0, 200)
                                : res.status == 413
                                    ? "the request is larger than this server accepts"
                                : res.status == 400 ? "malformed request"
                                                    : "HTTP " + std::to_string(res.status);
    SetError(res, res.status, message);
  });
  s.set_logger([this](const httplib::Request& req, const httplib::Response& res) {
    spdlog::debug("web: {} {} -> {}", req.method, req.path, res.status);
    if (res.status != 403) Count(res.status);
  });

  s.Get("/api/state", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(Read([](const WebState& st) { return st.StateJson().dump(); }), kJson);
  });
  s.Get("/api/result", [this](const httplib::Request&, httplib::Response& res) {
    res.set_header("Content-Disposition", "attachment; filename=\"dempref-result.json\"");
    res.set_content(Read([](const WebState& st) { return st.ResultJson().dump(1); }), kJson);
  });
  s.Get("/api/final", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(Read([](const WebState& st) { return st.FinalText(); }), kJson);
  });
  s.Get("/api/query", [this](const httplib::Request&, httplib::Response& res) {
    res.set_content(Read([](const WebState& st) { return st.PageQueryText(); }), kJson);
  });
  s.Get("/api/events", [this](const httplib::Request&, httplib::Response& res) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (open_streams_ >= options_.max_event_streams) {
        SetError(
            res, 503,
            "too many pages open (" + std::to_string(options_.max_event_streams) + "): close one");
        return;
      }
      ++open_streams_;
      ++stats_.event_streams_opened;
    }
    // Gives the stream's slot back however the stream ends (the provider is copied around).
    auto slot = std::shared_ptr<void>(nullptr, [this](void*) {
      std::lock_guard<std::mutex> lock(mutex_);
      --open_streams_;
    });
    // What this stream sent last: the state's version, the demonstrations' and their geometry's.
    struct Sent {
      int64_t state = -1, demo = -1, viewer = -1;
    };
    auto last = std::make_shared<Sent>();
    res.set_header("X-Accel-Buffering", "no");
    res.set_chunked_content_provider("text/event-stream", [this, slot, last](
                                                              size_t, httplib::DataSink& sink) {
      std::string event;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        const auto demo_changed = [&] { return recorder_ && recorder_->version() != last->demo; };
        changed_.wait_for(lock, std::chrono::seconds(5), [&] {
          return stopping_ || state_.version() != last->state || demo_changed();
        });
        if (stopping_) return false;
        // The first event also asks the browser to reconnect within a second.
        if (last->state < 0) event = "retry: 1000\n";
        if (demo_changed()) {
          nlohmann::json demo = recorder_->StateJson();
          if (recorder_->viewer_version() != last->viewer) {
            demo["viewer"] = recorder_->viewer();
            last->viewer = recorder_->viewer_version();
          }
          // When it left here: the page measures the stream's latency from it.
          demo["sent_utime"] = std::chrono::duration_cast<std::chrono::microseconds>(
                                   std::chrono::system_clock::now().time_since_epoch())
                                   .count();
          event += "event: demo\ndata: " + demo.dump() + "\n\n";
          last->demo = recorder_->version();
        }
        if (state_.version() != last->state) {
          event += "event: state\ndata: " + state_.StateJson().dump() + "\n\n";
          last->state = state_.version();
        }
        if (event.empty())
          event = ": keep-alive\n\n";  // finds closed pages, so their slot is freed
      }
      return sink.write(event.data(), event.size());
    });
  });
  s.Post("/api/answer", [this](const httplib::Request& req, httplib::Response& res) {
    const std::string type = req.get_header_value("Content-Type");
    if (type.rfind("application/json", 0) != 0) {
      SetError(res, 415,
               "an answer must be sent as application/json, got \"" + type.substr(0, 80) + "\"");
      return;
    }
    WebPostVerdict verdict;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      verdict = state_.PostAnswer(req.body);
      if (verdict.publish) {
        outbox_.push_back(WebOutgoingAnswer{*state_.query(), *verdict.publish});
        ++stats_.answers_accepted;
      }
    }
    if (verdict.publish) {
      changed_.notify_all();
      Wake();
    }
    res.status = verdict.http_status;
    res.set_content(verdict.body.dump(), kJson);
  });
  RouteDemo();
  s.Get(R"(/.*)", [this](const httplib::Request& req, httplib::Response& res) {
    const auto it = assets_.find(req.path);
    if (it == assets_.end()) {
      SetError(res, 404, "no such page: " + req.path.substr(0, 200));
      return;
    }
    res.set_content(it->second.body, it->second.content_type);
  });
}

}  // namespace dempref
