// What the terminal interface does with a person's input and how it draws a query.

#include "interface/interface_client.hpp"

#include <gtest/gtest.h>

namespace dempref {
namespace {

std::string ErrorOf(const std::string& text, AnswerModel model, int n) {
  try {
    ParseAnswerText(text, model, n);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(ServiceInterface, ParsesRankingsAndPicksOneBased) {
  EXPECT_EQ(ParseAnswerText("3 1 2", AnswerModel::kRanking, 3), (Answer{2, 0, 1}));
  EXPECT_EQ(ParseAnswerText(" 2,3 , 1 ", AnswerModel::kRanking, 3), (Answer{1, 2, 0}));
  EXPECT_EQ(ParseAnswerText("2", AnswerModel::kPickBest, 4), (Answer{1}));
  EXPECT_EQ(ParseAnswerText("1", AnswerModel::kApproxPair, 2), (Answer{0}));
}

TEST(ServiceInterface, SaysWhatIsWrongWithAnAnswer) {
  EXPECT_NE(ErrorOf("a b c", AnswerModel::kRanking, 3).find("\"a\" is not an option number"),
            std::string::npos);
  EXPECT_NE(ErrorOf("1 1 2", AnswerModel::kRanking, 3).find("named twice"), std::string::npos);
  EXPECT_NE(ErrorOf("0 1 2", AnswerModel::kRanking, 3).find("does not exist"), std::string::npos);
  EXPECT_NE(ErrorOf("1 2", AnswerModel::kRanking, 3).find("rank all 3"), std::string::npos);
  EXPECT_NE(ErrorOf("1 2", AnswerModel::kPickBest, 3).find("name one option"), std::string::npos);
  EXPECT_NE(ErrorOf("", AnswerModel::kPickBest, 3).find("got 0"), std::string::npos);
  EXPECT_NE(ErrorOf("2.5", AnswerModel::kPickBest, 3).find("not an option number"),
            std::string::npos);
}

TEST(ServiceInterface, WeakQueriesTakeAboutTheSame) {
  for (AnswerModel model : {AnswerModel::kPickBestWeak, AnswerModel::kApproxPairWeak}) {
    for (const char* text : {"s", " S ", "same", "="}) {
      EXPECT_EQ(ParseAnswerText(text, model, 2), Answer{kAboutTheSame}) << text;
    }
    EXPECT_EQ(ParseAnswerText("2", model, 2), Answer{1});
    EXPECT_NE(ErrorOf("1 s", model, 2).find("an answer on its own"), std::string::npos);
    EXPECT_NE(ErrorOf("s 1", model, 2).find("an answer on its own"), std::string::npos);
    EXPECT_NE(ErrorOf("", model, 2).find("or \"s\" (about the same)"), std::string::npos);
  }
  // Queries without the weak answer say so.
  EXPECT_NE(ErrorOf("s", AnswerModel::kPickBest, 2)
                .find("\"s\" (about the same) is not an answer to this query: name one option"),
            std::string::npos);
  EXPECT_NE(ErrorOf("same", AnswerModel::kRanking, 3).find("rank the options"), std::string::npos);
  // Only weak queries mention it.
  EXPECT_EQ(ErrorOf("", AnswerModel::kPickBest, 3).find("about the same"), std::string::npos);
}

TEST(ServiceInterface, SketchDrawsEveryOptionOnOneScale) {
  const nlohmann::json display = {
      {"feature_names", {"a", "b"}},
      {"options",
       {{{"viewer", {{"agent", {{{"x", 0.0}, {"y", 0.0}}, {{"x", 1.0}, {"y", 1.0}}}}}}},
        {{"viewer", {{"path", {{0.0, 1.0}, {1.0, 0.0}}}}}},
        {{"states", {{0.5, 0.5}}}}}}};
  const auto paths = OptionPaths(display);
  ASSERT_EQ(paths.size(), 3U);
  EXPECT_EQ(paths[0].size(), 2U);
  EXPECT_EQ(paths[1][0], std::make_pair(0.0, 1.0));
  EXPECT_EQ(paths[2][0], std::make_pair(0.5, 0.5));
  const std::string sketch = SketchPaths(paths, 11, 5);
  // y is up: option 1 starts bottom left, option 2 top left; option 3 sits in the middle.
  std::vector<std::string> lines;
  std::stringstream in(sketch);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_GE(lines.size(), 7U);
  EXPECT_EQ(lines[1], "  |2         1|");
  EXPECT_EQ(lines[3], "  |     3     |");
  EXPECT_EQ(lines[5], "  |1         2|");
  EXPECT_TRUE(SketchPaths({}, 10, 5).empty());
}

TEST(ServiceInterface, FormatQueryShowsTheFeatureTable) {
  ReceivedQuery q;
  q.query_id = 4;
  q.domain = "driver";
  q.features = Eigen::MatrixXd::Identity(2, 2);
  q.display = {{"feature_names", {"lane", "speed"}}, {"options", nlohmann::json::array()}};
  const std::string text = FormatQuery(q);
  EXPECT_NE(text.find("Query 4 (driver"), std::string::npos) << text;
  EXPECT_NE(text.find("option 2"), std::string::npos);
  EXPECT_NE(text.find("speed"), std::string::npos);
}

TEST(ServiceInterface, FormatQueryShowsHostileFeatureNamesAsOnePrintableCell) {
  ReceivedQuery q;
  q.query_id = 5;
  q.domain = "driver";
  q.features = Eigen::MatrixXd::Identity(2, 2);
  // An escape sequence and a forged line from the wire must not reach the terminal.
  q.display = {{"feature_names", {"lane\x1b[2J\nQuery 99", std::string(40, 'n')}},
               {"options", nlohmann::json::array()}};
  const std::string text = FormatQuery(q);
  EXPECT_EQ(text.find('\x1b'), std::string::npos) << text;
  EXPECT_EQ(text.find("\nQuery 99"), std::string::npos) << text;
  EXPECT_NE(text.find("lane?[2J?Query 99"), std::string::npos) << text;
  EXPECT_NE(text.find(std::string(19, 'n') + "..."), std::string::npos) << text;
  EXPECT_EQ(text.find(std::string(20, 'n')), std::string::npos) << text;
}

}  // namespace
}  // namespace dempref
