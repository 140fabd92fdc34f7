// `dempref reproduce --quick`: every condition of the paper's three experiments runs, every CSV,
// figure and the report is written and checked (by the command itself and here), a second call
// runs nothing again, and an interrupted run (a partial result, a result cut short) runs again.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;

struct Finished {
  int status = -1;     // exit status
  std::string output;  // stdout and stderr together
};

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

std::string Read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Every finished run's result file and when it was written.
std::map<fs::path, fs::file_time_type> Results(const fs::path& out) {
  std::map<fs::path, fs::file_time_type> results;
  for (const auto& e : fs::recursive_directory_iterator(out / "runs")) {
    const std::string name = e.path().filename().string();
    if (name.rfind("seed-", 0) == 0 && e.path().extension() == ".json")
      results[e.path()] = fs::last_write_time(e.path());
  }
  return results;
}

// A fresh output folder, removed when the test passes (kept to look at when it fails).
class Reproduce : public ::testing::Test {
 protected:
  void SetUp() override {
    out_ = fs::temp_directory_path() / ("dempref_reproduce_" + std::to_string(::getpid()));
    fs::remove_all(out_);
  }
  void TearDown() override {
    if (!HasFailure()) fs::remove_all(out_);
  }
  fs::path out_;
};

// 28 conditions (main: 4 per domain on 3 domains; update and IC: 4 per domain on 2) x 2 methods.
constexpr int kConditionsAndMethods = 56;
constexpr int kQuickSeeds = 2, kQuickQueries = 4;

// One test: ctest runs every TEST in a process of its own, and the quick run is the costly part.
TEST_F(Reproduce, QuickRunWritesEveryFileResumesWithoutRerunningAndRefusesOtherSettings) {
  const Finished first = Dempref("reproduce --quick --out " + out_.string());
  ASSERT_EQ(first.status, 0) << first.output;
  EXPECT_NE(first.output.find("checked 56 CSVs, 3 figures and the report"), std::string::npos)
      << first.output;
  EXPECT_NE(first.output.find("report " + (out_ / "report.md").string()), std::string::npos);
  EXPECT_EQ(Results(out_).size(), static_cast<size_t>(kConditionsAndMethods * kQuickSeeds));

  int csvs = 0;
  for (const auto& e : fs::directory_iterator(out_ / "csv")) {
    ++csvs;
    std::ifstream in(e.path());
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "query,seed_0,seed_1") << e.path();
    int rows = 0;
    while (std::getline(in, line)) {
      EXPECT_EQ(line.rfind(std::to_string(rows) + ",", 0), 0u) << e.path() << ": " << line;
      const double m = std::stod(line.substr(line.rfind(',') + 1));
      EXPECT_GE(m, -1.0);
      EXPECT_LE(m, 1.0);
      ++rows;
    }
    EXPECT_EQ(rows, kQuickQueries + 1) << e.path();
  }
  EXPECT_EQ(csvs, kConditionsAndMethods);

  for (const char* figure : {"main", "update", "ic"}) {
    const std::string png = Read(out_ / "figures" / (std::string(figure) + ".png"));
    ASSERT_GT(png.size(), 20000u) << figure;  // three to six panels of curves, not an empty frame
    EXPECT_EQ(png.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8)) << figure;
  }
  const std::string report = Read(out_ / "report.md");
  for (const char* want : {"figures/main.png", "| Fetch Reach | 1 demonstration, noisy person |",
                           "| Lunar Lander | 5 options, ranking (Rank) | volume removal (paper) |",
                           "| Driver | worst demonstration, IC (3 options) |"}) {
    EXPECT_NE(report.find(want), std::string::npos) << want;
  }

  // A run's session file says what it ran: the paper's method uses the min(1, exp) pair update
  // in the main experiment, this project's the exact one.
  const auto session = [&](const std::string& method) {
    return nlohmann::json::parse(
        Read(out_ / "runs" / "main" / "lander" / "demos1" / method / "session.json"));
  };
  EXPECT_EQ(session("volume_removal")["answer_model"], "approx_pair");
  EXPECT_EQ(session("information_gain")["answer_model"], "ranking");
  EXPECT_EQ(session("information_gain")["num_options"], 2);

  // A second call runs nothing again.
  const auto before = Results(out_);
  const Finished again = Dempref("reproduce --quick --out " + out_.string());
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_NE(again.output.find("112 finished already, 0 to run"), std::string::npos) << again.output;
  EXPECT_EQ(Results(out_), before);  // not one result written again

  // One run stopped while writing (its partial file), one result cut short: both run again.
  const fs::path folder = out_ / "runs" / "update" / "driver" / "options3-ranking";
  const fs::path stopped = folder / "information_gain" / "seed-1.json";
  const fs::path cut = folder / "volume_removal" / "seed-0.json";
  fs::remove(stopped);
  std::ofstream(stopped.string() + ".tmp") << "{\"records\": [";
  const std::string whole = Read(cut);
  std::ofstream(cut, std::ios::trunc) << whole.substr(0, whole.size() / 2);
  const Finished resumed = Dempref("reproduce --quick --out " + out_.string());
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_NE(resumed.output.find("110 finished already, 2 to run"), std::string::npos)
      << resumed.output;
  EXPECT_FALSE(fs::exists(stopped.string() + ".tmp"));
  // The same seed gives the same session: the rerun results equal the ones they replace.
  const auto m_of = [](const std::string& text) {
    std::vector<double> m;
    for (const auto& r : nlohmann::json::parse(text)["records"]) m.push_back(r["m"]);
    return m;
  };
  EXPECT_EQ(m_of(Read(cut)), m_of(whole));
  const auto after = Results(out_);
  EXPECT_EQ(after.size(), before.size());
  for (const auto& [path, time] : before) {
    if (path != stopped && path != cut) {
      EXPECT_EQ(after.at(path), time) << path;
    }
  }

  // A folder of other settings is refused with what differs; a bad flag is named.
  const Finished other = Dempref("reproduce --quick --queries 3 --out " + out_.string());
  EXPECT_NE(other.status, 0);
  EXPECT_NE(other.output.find("holds runs made with other settings (queries: [4] there, [3] now)"),
            std::string::npos)
      << other.output;
  const Finished bad = Dempref("reproduce --quick --domains driver,moon --out " + out_.string());
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.output.find("--domains: unknown moon (known: driver, lander, fetch)"),
            std::string::npos)
      << bad.output;
}

}  // namespace
