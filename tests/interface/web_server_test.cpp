// dempref-web's HTTP side over the loopback: only the page's own files, the Host and token checks,
// request limits, answers validated again and handed to the LCM side once, and the event stream.
// Each test binds port 0 (any free one) on 127.0.0.1.

#include "interface/web/web_server.hpp"

#include <gtest/gtest.h>
#include <poll.h>
#include <unistd.h>

#include <filesystem>

#include "bus/ids.hpp"
// After Eigen: <resolv.h>, which httplib.h includes, defines a macro _res that Eigen's headers use
// as a parameter name.
#include <httplib.h>

namespace dempref {
namespace {

WebServerOptions Options(const std::string& token = "") {
  WebServerOptions o;
  o.port = 0;
  o.token = token;
  o.assets_dir = std::string(DEMPREF_SOURCE_DIR) + "/interface/web";
  return o;
}

ReceivedQuery Query(int64_t session, int64_t id) {
  ReceivedQuery q;
  q.session_id = session;
  q.query_id = id;
  q.domain = "driver";
  q.model = AnswerModel::kRanking;
  q.features = Eigen::MatrixXd::Zero(3, 4);
  return q;
}

const httplib::Headers kJsonType = {{"Content-Type", "application/json"}};

TEST(WebServer, ServesThePagesOwnFilesAndNothingElse) {
  WebServer server(Options());
  server.Start();
  httplib::Client c("127.0.0.1", server.port());
  const auto index = c.Get("/");
  ASSERT_TRUE(index);
  EXPECT_EQ(index->status, 200);
  EXPECT_NE(index->body.find("<title>"), std::string::npos);
  const auto three = c.Get("/vendor/three.module.js");
  ASSERT_TRUE(three);
  EXPECT_EQ(three->status, 200);
  EXPECT_EQ(three->get_header_value("Content-Type"), "application/javascript; charset=utf-8");
  for (const char* path :
       {"/index.html/../../CMakeLists.txt", "/../web_state.cpp", "/web_main.cpp",
        "/node_modules/three/package.json", "/vendor/", "/%2e%2e/CMakeLists.txt"}) {
    const auto r = c.Get(path);
    ASSERT_TRUE(r) << path;
    EXPECT_EQ(r->status, 404) << path;
  }
  // Without a token, only a loopback Host: a site that rebinds its name to 127.0.0.1 gets nothing.
  const auto rebound = c.Get("/api/state", {{"Host", "evil.example:80"}});
  ASSERT_TRUE(rebound);
  EXPECT_EQ(rebound->status, 403);
  EXPECT_EQ(server.stats().refused_host, 1);
}

TEST(WebServer, WithATokenEveryRequestMustCarryIt) {
  const std::string token = MakeAccessToken();
  ASSERT_EQ(token.size(), 32u);
  EXPECT_NE(token, MakeAccessToken());
  WebServer server(Options(token));
  server.Start();
  EXPECT_NE(server.Url().find("?token=" + token), std::string::npos);
  httplib::Client c("127.0.0.1", server.port());
  for (const std::string path : {"/", "/api/state", "/app.js", "/api/events"}) {
    const auto none = c.Get(path);
    ASSERT_TRUE(none);
    EXPECT_EQ(none->status, 403) << path;
    const auto wrong = c.Get(path + "?token=" + std::string(32, 'a'));
    ASSERT_TRUE(wrong);
    EXPECT_EQ(wrong->status, 403) << path;
    EXPECT_NE(wrong->body.find("wrong access token"), std::string::npos);
  }
  const auto ok = c.Get("/?token=" + token);
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200);
  const std::string cookie = ok->get_header_value("Set-Cookie");
  EXPECT_NE(cookie.find("dempref_token=" + token), std::string::npos);
  EXPECT_NE(cookie.find("HttpOnly"), std::string::npos);
  // The page's module imports carry the cookie, API clients the header.
  const auto by_cookie = c.Get("/app.js", {{"Cookie", "other=1; dempref_token=" + token}});
  ASSERT_TRUE(by_cookie);
  EXPECT_EQ(by_cookie->status, 200);
  const auto by_header = c.Get("/api/state", {{"Authorization", "token " + token}});
  ASSERT_TRUE(by_header);
  EXPECT_EQ(by_header->status, 200);
  EXPECT_EQ(server.stats().refused_token, 8);
}

TEST(WebServer, RefusesOptionsThatWouldExposeThePage) {
  WebServerOptions o = Options();
  o.host = "0.0.0.0";
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("needs an access token"), std::string::npos);
  EXPECT_THROW(WebServer{o}, std::invalid_argument);
  o = Options();
  o.assets_dir = "/nonexistent";
  try {
    WebServer server(o);
    ADD_FAILURE() << "no error for a missing page folder";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/index.html"), std::string::npos) << e.what();
  }
  WebServer first(Options());
  o = Options();
  o.port = first.port();
  EXPECT_THROW(WebServer{o}, std::runtime_error);  // the port is taken
}

TEST(WebServer, AnswersAreCheckedAndHandedOverOnce) {
  WebServer server(Options());
  server.Start();
  httplib::Client c("127.0.0.1", server.port());
  const std::string answer =
      "{\"session\": \"" + bus::Hex(11) + "\", \"query_id\": 4, \"answer\": [1, 0, 2]}";
  auto r = c.Post("/api/answer", answer, "text/plain");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 415);  // what a form on another site could send
  r = c.Post("/api/answer", "{\"session\": ", "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 400);
  EXPECT_NE(r->body.find("malformed JSON"), std::string::npos);
  r = c.Post("/api/answer", std::string(100 * 1024, ' '), "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  r = c.Post("/api/answer", answer, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 409);  // no query yet
  EXPECT_TRUE(server.TakeOutbox().empty());

  server.Update([](WebState& s) { s.SetQuery(Query(11, 4), {{"query_id", 4}}); });
  r = c.Post("/api/answer", answer, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202) << r->body;
  pollfd fd{server.wake_fd(), POLLIN, 0};
  EXPECT_EQ(::poll(&fd, 1, 0), 1);  // the LCM side wakes up
  server.DrainWake();
  std::vector<WebOutgoingAnswer> out = server.TakeOutbox();
  ASSERT_EQ(out.size(), 1u);
  EXPECT_EQ(out[0].query.query_id, 4);
  EXPECT_EQ(out[0].answer, (Answer{1, 0, 2}));
  r = c.Post("/api/answer", answer, "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 409);
  EXPECT_TRUE(server.TakeOutbox().empty());
  const auto state = c.Get("/api/state");
  ASSERT_TRUE(state);
  EXPECT_EQ(nlohmann::json::parse(state->body)["answer"]["answer"], nlohmann::json({1, 0, 2}));
  const auto query = c.Get("/api/query");
  ASSERT_TRUE(query);
  EXPECT_EQ(nlohmann::json::parse(query->body)["query_id"], 4);
}

TEST(WebServer, TheEventStreamSendsTheStateOnEveryChange) {
  WebServer server(Options());
  server.Start();
  httplib::Client c("127.0.0.1", server.port());
  c.set_read_timeout(10, 0);
  std::string received;
  std::vector<int64_t> versions;
  const auto r = c.Get("/api/events", [&](const char* data, size_t n) {
    received.append(data, n);
    for (std::size_t end; (end = received.find("\n\n")) != std::string::npos;) {
      const std::string event = received.substr(0, end);
      received.erase(0, end + 2);
      const auto data_at = event.find("data: ");
      if (data_at == std::string::npos) continue;  // a keep-alive comment
      versions.push_back(
          nlohmann::json::parse(event.substr(data_at + 6))["version"].get<int64_t>());
      if (versions.size() == 1) {
        // The stream is open: a change now must reach it.
        server.Update([](WebState& s) { s.SetQuery(Query(11, 0), nullptr); });
      }
    }
    return versions.size() < 2;
  });
  ASSERT_EQ(versions.size(), 2u);
  EXPECT_EQ(versions[0], 0);
  EXPECT_EQ(versions[1], 1);
  server.Stop();  // ends the streams still open; returns
}

TEST(WebServer, TheDemonstrationRoutesNeedARecorderJsonAndValidInput) {
  WebServer plain(Options());
  plain.Start();
  httplib::Client p("127.0.0.1", plain.port());
  const auto none = p.Post("/api/demo/start", "{}", "application/json");
  ASSERT_TRUE(none);
  EXPECT_EQ(none->status, 404);
  EXPECT_NE(none->body.find("--demonstrate"), std::string::npos);

  const std::string dir = ::testing::TempDir() + "web_server_demo_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  WebServer server(Options());
  server.SetRecorder(std::make_unique<DemonstrationRecorder>(DemonstrationRecorderOptions{
      "driver", nlohmann::json::object(), dir + "/demos.json", dir + "/takes.json"}));
  server.Start();
  httplib::Client c("127.0.0.1", server.port());
  const auto form = c.Post("/api/demo/start", "take=1", "application/x-www-form-urlencoded");
  ASSERT_TRUE(form);
  EXPECT_EQ(form->status, 415);
  const auto started = c.Post("/api/demo/start", "{}", "application/json");
  ASSERT_TRUE(started);
  ASSERT_EQ(started->status, 200) << started->body;
  const auto bad = c.Post("/api/demo/input", R"({"take": 1, "input": [0, 9]})", "application/json");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 422);
  EXPECT_NE(nlohmann::json::parse(bad->body)["error"].get<std::string>().find("\"input\"[1] is 9"),
            std::string::npos)
      << bad->body;
  const auto state = c.Get("/api/demo");
  ASSERT_TRUE(state);
  const nlohmann::json j = nlohmann::json::parse(state->body);
  EXPECT_EQ(j["mode"], "live");
  EXPECT_TRUE(j["recording"].get<bool>());
  EXPECT_EQ(j["viewer"]["domain"], "driver");
  server.Stop();
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace dempref
