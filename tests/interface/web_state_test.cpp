// dempref-web's logic without a network: what a posted answer gets (WebState) and what the page is
// given to draw (PageQueryBuilder).

#include "interface/web/web_state.hpp"

#include <gtest/gtest.h>

#include "bus/ids.hpp"
#include "domains/trajectory_io.hpp"
#include "interface/web/page_query.hpp"

namespace dempref {
namespace {

ReceivedQuery Query(int64_t session, int64_t id, AnswerModel model = AnswerModel::kRanking,
                    int options = 3) {
  ReceivedQuery q;
  q.session_id = session;
  q.query_id = id;
  q.posterior_version = id;
  q.domain = "driver";
  q.model = model;
  q.features = Eigen::MatrixXd::Random(options, 4);
  return q;
}

std::string Post(int64_t session, int64_t id, const std::string& answer) {
  return "{\"session\": \"" + bus::Hex(session) + "\", \"query_id\": " + std::to_string(id) +
         ", \"answer\": " + answer + "}";
}

TEST(WebState, TheFirstValidAnswerIsPublishedAndEveryLaterOneRefused) {
  WebState s;
  EXPECT_EQ(s.PostAnswer(Post(7, 1, "[0, 1, 2]")).http_status, 409);  // nothing open yet
  s.SetQuery(Query(7, 1), {{"query_id", 1}});
  const int64_t before = s.version();
  const WebPostVerdict first = s.PostAnswer(Post(7, 1, "[2, 0, 1]"));
  EXPECT_EQ(first.http_status, 202);
  ASSERT_TRUE(first.publish.has_value());
  EXPECT_EQ(*first.publish, (Answer{2, 0, 1}));
  EXPECT_GT(s.version(), before);
  // Another tab, a reload or a double click: refused, with the answer already given.
  const WebPostVerdict second = s.PostAnswer(Post(7, 1, "[0, 1, 2]"));
  EXPECT_EQ(second.http_status, 409);
  EXPECT_FALSE(second.publish.has_value());
  EXPECT_EQ(second.body["recorded"]["answer"], nlohmann::json({2, 0, 1}));
  EXPECT_EQ(s.StateJson()["answer"]["status"], "sending");
  s.OnAck(1, true, "stored");
  EXPECT_EQ(s.StateJson()["answer"]["status"], "saved");
  const nlohmann::json result = s.ResultJson();
  EXPECT_EQ(result["session"], bus::Hex(7));
  ASSERT_EQ(result["queries"].size(), 1u);
  EXPECT_EQ(result["queries"][0]["answer"], nlohmann::json({2, 0, 1}));
  EXPECT_EQ(result["queries"][0]["status"], "saved");
  EXPECT_EQ(result["queries"][0]["features"].size(), 3u);
  EXPECT_EQ(result["queries"][0]["features"][2][3].get<double>(), s.query()->features(2, 3));
  EXPECT_EQ(s.PostAnswer(Post(7, 1, "[2, 0, 1]")).http_status, 409);
}

TEST(WebState, BadPostsGetAClearErrorAndPublishNothing) {
  WebState s;
  s.SetQuery(Query(7, 3), nullptr);
  const struct {
    std::string body;
    int status;
    std::string says;
  } cases[] = {
      {"{not json", 400, "malformed JSON"},
      {"[1, 2]", 400, "JSON object"},
      {Post(7, 3, "[0, 1, 2]").replace(0, 1, "{\"extra\": 1, "), 400, "unknown field \"extra\""},
      {"{\"query_id\": 3, \"answer\": [0, 1, 2]}", 400, "\"session\""},
      {"{\"session\": \"" + bus::Hex(7) + "\", \"query_id\": \"3\", \"answer\": [0]}", 400,
       "\"query_id\""},
      {Post(7, 3, "\"0 1 2\""), 400, "array of option indices"},
      {Post(7, 3, "[0, 1.5, 2]"), 400, "option indices are integers"},
      {Post(7, 3, "[0, -2, 2]"), 400, "option indices are integers"},
      // -1 is "about the same": only the weak models take it, and this query is a ranking.
      {Post(7, 3, "[-1, 0, 1]"), 422, "about the same"},
      {Post(8, 3, "[0, 1, 2]"), 409, "reload the page"},
      {Post(7, 2, "[0, 1, 2]"), 409, "query 2 is not open (query 3 is)"},
      {Post(7, 3, "[0, 1]"), 422, "invalid answer"},
      {Post(7, 3, "[0, 0, 1]"), 422, "invalid answer"},
      {Post(7, 3, "[0, 1, 3]"), 422, "invalid answer"},
  };
  for (const auto& c : cases) {
    const WebPostVerdict v = s.PostAnswer(c.body);
    EXPECT_EQ(v.http_status, c.status) << c.body;
    EXPECT_NE(v.body.value("error", "").find(c.says), std::string::npos)
        << c.body << " -> " << v.body.dump();
    EXPECT_FALSE(v.publish.has_value()) << c.body;
  }
  // Whatever the bytes, a verdict and never a crash: deep nesting, binary, huge numbers.
  const std::string hostile[] = {std::string(60000, '[') + std::string(60000, ']'),
                                 std::string(60000, '['),
                                 std::string("\0\xff\xfe{", 4),
                                 Post(7, 3, "[1e999, 0, 1]"),
                                 Post(7, 3, "[18446744073709551615, 0, 1]"),
                                 ""};
  for (const std::string& body : hostile) {
    const WebPostVerdict v = s.PostAnswer(body);
    EXPECT_EQ(v.http_status, 400) << body.substr(0, 40);
    EXPECT_FALSE(v.publish.has_value());
  }
  EXPECT_TRUE(s.StateJson()["answer"].is_null());
  EXPECT_EQ(s.PostAnswer(Post(7, 3, "[1, 2, 0]")).http_status, 202);  // still open
}

TEST(WebState, PickBestTakesExactlyOneOption) {
  WebState s;
  s.SetQuery(Query(5, 0, AnswerModel::kPickBest, 4), nullptr);
  EXPECT_EQ(s.PostAnswer(Post(5, 0, "[1, 2]")).http_status, 422);
  EXPECT_EQ(s.PostAnswer(Post(5, 0, "[4]")).http_status, 422);
  const WebPostVerdict v = s.PostAnswer(Post(5, 0, "[3]"));
  EXPECT_EQ(v.http_status, 202);
  EXPECT_EQ(*v.publish, (Answer{3}));
}

TEST(WebState, ANewSessionStartsWithNoAnswersAndTheDoneFlagFollowsIt) {
  WebState s;
  s.SetQuery(Query(7, 1), nullptr);
  ASSERT_EQ(s.PostAnswer(Post(7, 1, "[0, 1, 2]")).http_status, 202);
  s.SetSessionStatus(7, {{"state", "generating"}});
  s.SetSessionStatus(9, {{"state", "other session"}});  // ignored
  EXPECT_EQ(s.StateJson()["status"]["state"], "generating");
  s.SetDone();
  EXPECT_EQ(s.PostAnswer(Post(7, 1, "[0, 1, 2]")).http_status, 409);
  s.SetQuery(Query(9, 1), nullptr);  // a coordinator restart: same query id, new session
  const nlohmann::json state = s.StateJson();
  EXPECT_FALSE(state["done"].get<bool>());
  EXPECT_TRUE(state["answers"].empty());
  EXPECT_TRUE(state["status"].is_null());
  EXPECT_EQ(s.PostAnswer(Post(7, 1, "[0, 1, 2]")).http_status, 409);  // the old session's page
  EXPECT_EQ(s.PostAnswer(Post(9, 1, "[0, 1, 2]")).http_status, 202);
}

TEST(WebState, ARefusalOrAFailedSendIsShown) {
  WebState s;
  s.SetQuery(Query(7, 1), nullptr);
  ASSERT_EQ(s.PostAnswer(Post(7, 1, "[0, 1, 2]")).http_status, 202);
  s.OnAck(1, false, "query 1 is not open in this session");
  EXPECT_EQ(s.StateJson()["answer"]["status"], "refused");
  EXPECT_EQ(s.StateJson()["answer"]["message"], "query 1 is not open in this session");
  s.SetQuery(Query(7, 2), nullptr);
  ASSERT_EQ(s.PostAnswer(Post(7, 2, "[0, 1, 2]")).http_status, 202);
  s.OnSendFailed(2, "bus closed");
  EXPECT_EQ(s.StateJson()["answer"]["status"], "refused");
  EXPECT_EQ(s.StateJson()["answers"].size(), 2u);
}

// A query as the coordinator sends it: every option's trajectory and viewer JSON.
ReceivedQuery DriverQuery(const Domain& domain) {
  auto ws = domain.MakeWorkspace();
  ReceivedQuery q = Query(3, 0);
  nlohmann::json options = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) {
    Eigen::VectorXd controls = Eigen::VectorXd::Constant(domain.ControlDim(), 0.3 * (i - 1));
    const Trajectory t = domain.Rollout(*ws, domain.DefaultScenario(), controls);
    q.features.row(i) = t.features.transpose();
    nlohmann::json j = TrajectoryToJson(t);
    j["viewer"] = domain.ViewerJson(t);
    options.push_back(j);
  }
  q.display = {{"feature_names", domain.FeatureNames()}, {"options", options}};
  return q;
}

TEST(PageQuery, OptionsAreRolledOutHereAndCheckedAgainstTheQuerysFeatures) {
  const auto domain = MakeDomain("driver");
  const ReceivedQuery q = DriverQuery(*domain);
  PageQueryBuilder builder;
  const nlohmann::json page = builder.Build(q);
  EXPECT_TRUE(page["warnings"].empty()) << page["warnings"].dump();
  EXPECT_EQ(page["session"], bus::Hex(3));
  EXPECT_EQ(page["feature_names"], nlohmann::json(domain->FeatureNames()));
  ASSERT_EQ(page["options"].size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(page["options"][i]["geometry"], "web");
    EXPECT_EQ(page["options"][i]["viewer"], q.display["options"][i]["viewer"]);
  }
  // Other domain options here than at the coordinator: the features disagree, so the page shows
  // the coordinator's geometry and says why.
  PageQueryBuilder other({{"driver", {{"friction", 0.5}}}});
  const nlohmann::json mismatch = other.Build(q);
  EXPECT_EQ(mismatch["options"][1]["geometry"], "coordinator");
  ASSERT_FALSE(mismatch["warnings"].empty());
  EXPECT_NE(mismatch["warnings"][0].get<std::string>().find("differ from the query's"),
            std::string::npos);
}

TEST(PageQuery, AQueryItCannotDrawStillGivesThePageWhatItCan) {
  ReceivedQuery q = Query(3, 0);
  q.domain = "no_such_domain";
  nlohmann::json page = PageQueryBuilder().Build(q);
  EXPECT_EQ(page["options"][0]["geometry"], "none");
  EXPECT_EQ(page["warnings"].size(), 2u);  // no trajectories; the domain cannot be made
  const auto domain = MakeDomain("driver");
  q = DriverQuery(*domain);
  q.display["options"][2]["controls"] = "garbage";
  page = PageQueryBuilder().Build(q);
  EXPECT_EQ(page["options"][2]["geometry"], "coordinator");
  EXPECT_EQ(page["options"][0]["geometry"], "web");
}

}  // namespace
}  // namespace dempref
