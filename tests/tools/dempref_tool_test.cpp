// The built `dempref` binary, run as a process on temporary files: bad input is exit status 2 with
// a message that names what was wrong and where; a query's objective defaults to information gain.

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

namespace {

struct Finished {
  int status = -1;     // exit status
  std::string output;  // stdout and stderr together
};

// Runs `dempref ARGS` to completion.
Finished Dempref(const std::string& args) {
  Finished run;
  std::FILE* pipe = ::popen((std::string(DEMPREF_TOOL_BIN) + " " + args + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return run;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, pipe)) > 0;) run.output.append(buf, n);
  const int raw = ::pclose(pipe);
  run.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  return run;
}

// A file in a fresh directory, removed with it when the test ends.
class TempFile {
 public:
  explicit TempFile(const std::string& text) {
    char dir[] = "/tmp/dempref_tool_test_XXXXXX";
    if (::mkdtemp(dir) == nullptr) std::abort();
    dir_ = dir;
    path_ = dir_ + "/input.json";
    std::ofstream(path_) << text;
  }
  ~TempFile() {
    std::remove(path_.c_str());
    std::remove((dir_ + "/out.json").c_str());
    ::rmdir(dir_.c_str());
  }
  const std::string& path() const { return path_; }
  std::string out() const { return dir_ + "/out.json"; }

 private:
  std::string dir_, path_;
};

// The input is read before it is checked (its JSON once dangled: keys came out as garbage).
TEST(DemprefTool, EvaluateRollsOutTheControlsItWasGiven) {
  const TempFile in(
      R"({"domain": "driver", "domain_options": {"steps": 2}, "controls": [0.1, 0.5, -0.2, 0.3]})");
  const Finished run = Dempref("evaluate -i " + in.path() + " -o " + in.out());
  ASSERT_EQ(run.status, 0) << run.output;
  std::ifstream file(in.out());
  const nlohmann::json out = nlohmann::json::parse(file);
  EXPECT_EQ(out["controls"], nlohmann::json({0.1, 0.5, -0.2, 0.3}));
  EXPECT_EQ(out["features"].size(), 4U);
}

TEST(DemprefTool, AnUnknownKeyOfAPosteriorSpecIsNamedWithTheValidKeys) {
  const TempFile spec(R"({"feature_dim": 4, "bogus": 1})");
  const Finished run = Dempref("posterior -i " + spec.path());
  EXPECT_EQ(run.status, 2) << run.output;
  EXPECT_EQ(run.output, "dempref: error: " + spec.path() +
                            ": unknown key \"bogus\" (valid keys: feature_dim, domain, "
                            "domain_options, demonstrations, "
                            "queries, beta_demo, beta_pref, sampler, w_true)\n");
}

TEST(DemprefTool, AnUnknownDomainIsNamedWithTheKnownOnes) {
  const Finished run = Dempref("simulate --domain nope --samples 0");
  EXPECT_EQ(run.status, 2) << run.output;
  EXPECT_EQ(run.output,
            "dempref: error: --domain: session.domain: unknown domain \"nope\" (known: driver, "
            "lander, fetch)\n");
}

TEST(DemprefTool, AnOutOfRangeIntegerIsReportedAsWritten) {
  const TempFile config(R"({"sampler": {"num_samples": 1e12}})");
  const Finished run = Dempref("simulate -c " + config.path());
  EXPECT_EQ(run.status, 2) << run.output;
  EXPECT_EQ(run.output,
            "dempref: error: " + config.path() +
                ": session.sampler.num_samples must be an integer in [1, 10000000], got 1e12\n");
  const Finished flag = Dempref("simulate --samples 4294967296");
  EXPECT_EQ(flag.status, 2) << flag.output;
  EXPECT_EQ(flag.output,
            "dempref: error: --samples: session.sampler.num_samples must be an integer in [1, "
            "10000000], got 4294967296\n");
}

TEST(DemprefTool, AQueryOptimisesInformationGainUnlessToldOtherwise) {
  const TempFile request(R"({"domain": "driver", "sampler": {"num_samples": 300, "burn_in": 100},
                             "optimizer": {"num_starts": 1, "max_evaluations_per_start": 3}})");
  const Finished run = Dempref("query -i " + request.path() + " -o " + request.out());
  ASSERT_EQ(run.status, 0) << run.output;
  std::ifstream in(request.out());
  const nlohmann::json out = nlohmann::json::parse(in);
  EXPECT_EQ(out.at("objective_kind"), "information_gain");
  EXPECT_EQ(out.at("answer_model"), "ranking");
  EXPECT_EQ(out.at("options").size(), 3U);
}

TEST(DemprefTool, ExperimentRefusesThePerSessionCsvFlag) {
  const Finished run = Dempref("experiment --csv x.csv --seeds 1 --queries 0");
  EXPECT_NE(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("--csv"), std::string::npos) << run.output;
}

// A config's per-session files would be overwritten (csv, answers) or refused (journal) by the
// second seed: the experiment refuses them up front, naming the key and the file.
TEST(DemprefTool, ExperimentRefusesPerSessionFilesFromAConfig) {
  for (const std::string key : {"csv_path", "answers_path", "journal_path"}) {
    const TempFile config(R"({"domain": "driver", ")" + key + R"(": "one-session.out"})");
    const Finished run = Dempref("experiment -c " + config.path() + " --seeds 2 --queries 0");
    EXPECT_NE(run.status, 0) << key << ": " << run.output;
    EXPECT_NE(run.output.find(key), std::string::npos) << run.output;
    EXPECT_NE(run.output.find("one-session.out"), std::string::npos) << run.output;
  }
}

TEST(DemprefTool, KeygenWritesAnOwnerOnlyKeyAndNeverOverwritesOne) {
  const TempFile dir("");
  const std::string key = dir.out();  // removed with the folder
  const Finished first = Dempref("keygen " + key);
  EXPECT_EQ(first.status, 0) << first.output;
  struct stat st {};
  ASSERT_EQ(::stat(key.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600U);
  std::ifstream in(key);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line.size(), 64U);
  EXPECT_EQ(line.find_first_not_of("0123456789abcdef"), std::string::npos) << line;
  const Finished again = Dempref("keygen " + key);
  EXPECT_EQ(again.status, 2);
  EXPECT_NE(again.output.find("key file '" + key + "' exists"), std::string::npos) << again.output;
  std::ifstream same(key);
  std::string still;
  std::getline(same, still);
  EXPECT_EQ(still, line);
}

}  // namespace
