// The session flags' rule: a flag the user gave wins over the config, also over the config keys
// that would undo it, and an error names the flag (or else the config file).

#include "session/session_flags.hpp"

#include <gtest/gtest.h>

#include <string>

#include "tests/domains/fetch/scoped_temp_file.hpp"

namespace dempref {
namespace {

using testing::ScopedTempFile;

const std::string kFetchConfig = std::string(DEMPREF_SOURCE_DIR) + "/configs/fetch.json";

// The options a command line gives when a command registered the session flags.
SessionOptions Parse(const std::string& command_line,
                     const std::vector<std::string>& without = {}) {
  CLI::App app;
  SessionFlags flags;
  flags.AddTo(&app, without);
  app.parse(command_line);
  return flags.Options();
}

std::string ErrorOf(const std::string& command_line) {
  try {
    Parse(command_line);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(SessionFlags, WithoutFlagsTheConfigIsTheSession) {
  const SessionOptions o = Parse("-c " + kFetchConfig);
  EXPECT_EQ(o.domain, "fetch");
  EXPECT_EQ(o.demonstrations_path, "configs/fetch_demonstration.json");
  EXPECT_EQ(o.optimizer.num_starts, 6);
  EXPECT_EQ(o.num_queries, 25);
}

TEST(SessionFlags, FlagsWinOverTheConfigsKeys) {
  const ScopedTempFile config(
      "session.json",
      R"({"num_queries": 25, "objective": "volume_removal", "sampler": {"num_samples": 5000, "burn_in": 10},
          "optimizer": {"num_starts": 8, "threads": 2}, "seed": 4, "iterated_correction": true})");
  const SessionOptions o =
      Parse("-c " + config.path() +
            " --queries 2 --objective information_gain --samples 300 --starts 3 --threads 1"
            " --seed 9 --no-ic --options 2 --answer-model pick_best --human noisy");
  EXPECT_EQ(o.num_queries, 2);
  EXPECT_EQ(o.objective, ObjectiveKind::kInformationGain);
  EXPECT_EQ(o.sampler.num_samples, 300);
  EXPECT_EQ(o.sampler.burn_in, 10);  // the config's keys that no flag sets stay
  EXPECT_EQ(o.optimizer.num_starts, 3);
  EXPECT_EQ(o.optimizer.threads, 1);
  EXPECT_EQ(o.seed, 9U);
  EXPECT_FALSE(o.iterated_correction);
  EXPECT_EQ(o.num_options, 2);
  EXPECT_EQ(o.answer_model, AnswerModel::kPickBest);
  EXPECT_EQ(o.human, "noisy");
}

TEST(SessionFlags, DemosWinsOverTheConfigsDemonstrationsFile) {
  // configs/fetch.json starts from the shipped demonstration; --demos 0 asks for none.
  const SessionOptions o = Parse("-c " + kFetchConfig + " --demos 0 --samples 200 --queries 0");
  EXPECT_EQ(o.num_demonstrations, 0);
  EXPECT_EQ(o.demonstrations_path, "");
  InProcessQueryGenerator generator;
  auto person = MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain));
  Session session(o, &generator, person.get());
  session.Start();  // would throw here if it still looked for the (relative) demonstrations file
  EXPECT_TRUE(session.demonstrations().empty());
  EXPECT_TRUE(session.incumbents().empty());
  EXPECT_EQ(Parse("-c " + kFetchConfig + " --demos 2").num_demonstrations, 2);
  EXPECT_EQ(Parse("-c " + kFetchConfig + " --demos 2").demonstrations_path, "");
}

TEST(SessionFlags, ADomainOtherThanTheConfigsDropsTheKeysThatDescribeIt) {
  const ScopedTempFile config("fetch.json",
                              R"({"domain": "fetch", "domain_options": {"scene": "test"},
      "w_true": [1, 0, 0], "demonstrations_path": "fetch_demos.json", "num_queries": 4})");
  const SessionOptions lander = Parse("-c " + config.path() + " --domain lander");
  EXPECT_EQ(lander.domain, "lander");
  EXPECT_EQ(lander.domain_options, nlohmann::json::object());
  EXPECT_EQ(lander.w_true.size(), 0);
  EXPECT_EQ(lander.demonstrations_path, "");
  EXPECT_EQ(lander.num_queries, 4);
  const SessionOptions fetch =
      Parse("-c " + config.path() + " --domain fetch");  // the config's own domain
  EXPECT_EQ(fetch.domain_options, nlohmann::json({{"scene", "test"}}));
  EXPECT_EQ(fetch.w_true.size(), 3);
  EXPECT_EQ(fetch.demonstrations_path, "fetch_demos.json");
  // A config without "domain" is on the default domain, Driver.
  const ScopedTempFile driver("driver.json", R"({"domain_options": {"steps": 12}})");
  EXPECT_EQ(Parse("-c " + driver.path() + " --domain driver").domain_options,
            nlohmann::json({{"steps", 12}}));
  EXPECT_EQ(Parse("-c " + driver.path() + " --domain lander").domain_options,
            nlohmann::json::object());
}

TEST(SessionFlags, ErrorsNameTheFlagOrTheConfigFile) {
  EXPECT_EQ(ErrorOf("--samples 1e12"),
            "--samples: session.sampler.num_samples must be an integer in [1, 10000000], got 1e12");
  EXPECT_EQ(
      ErrorOf("--samples 2147483648"),
      "--samples: session.sampler.num_samples must be an integer in [1, 10000000], got 2147483648");
  EXPECT_EQ(ErrorOf("--samples many"), "--samples: expected a number, got \"many\"");
  EXPECT_EQ(ErrorOf("--queries -1"),
            "--queries: session.num_queries must be an integer in [0, 1000000], got -1");
  EXPECT_EQ(ErrorOf("--objective volume"),
            "--objective: session.objective must be one of \"information_gain\", "
            "\"volume_removal\", got \"volume\"");
  // The domain is checked before anything else.
  EXPECT_EQ(ErrorOf("--domain nope --samples 0"),
            "--domain: session.domain: unknown domain \"nope\" (known: driver, lander, fetch)");
  const ScopedTempFile config("bad.json", R"({"sampler": {"num_samples": 1e12}})");
  EXPECT_EQ(ErrorOf("-c " + config.path()),
            config.path() +
                ": session.sampler.num_samples must be an integer in [1, 10000000], got 1e12");
  // The flag that fixes the config's bad key wins.
  EXPECT_EQ(Parse("-c " + config.path() + " --samples 100").sampler.num_samples, 100);
  const ScopedTempFile unknown("unknown.json", R"({"num_querys": 3})");
  EXPECT_EQ(ErrorOf("-c " + unknown.path())
                .rfind(unknown.path() + ": session: unknown key \"num_querys\", did you mean "
                                        "\"num_queries\"? (valid keys: ",
                       0),
            0U);
  const ScopedTempFile array("array.json", "[1, 2]");
  EXPECT_EQ(ErrorOf("-c " + array.path()), array.path() + " must be a JSON object, got [1,2]");
  const ScopedTempFile sampler("sampler.json", R"({"sampler": 3})");
  EXPECT_NE(ErrorOf("-c " + sampler.path() + " --samples 10").find("sampler must be a JSON object"),
            std::string::npos);
}

TEST(SessionFlags, ACommandMayLeaveFlagsOutAndThenRefusesThem) {
  EXPECT_THROW(Parse("--csv x.csv", {"--csv"}), CLI::ParseError);
  EXPECT_EQ(Parse("--answers a.jsonl", {"--csv"}).answers_path, "a.jsonl");
}

}  // namespace
}  // namespace dempref
