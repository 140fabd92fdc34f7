// The bus flags every service shares: a key is required (--key-file, else $DEMPREF_KEY_FILE)
// unless --insecure is asked for, the two contradict each other, and a bad key file is an error
// naming it.

#include "service/service_flags.hpp"

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "../error_of.hpp"

namespace dempref {
namespace {

using testing::ErrorOf;

class ServiceFlagsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string pattern = "/tmp/dempref-flags-test.XXXXXX";
    ASSERT_NE(mkdtemp(pattern.data()), nullptr);
    dir_ = pattern;
    unsetenv(bus::kKeyFileEnv);
  }
  void TearDown() override {
    unsetenv(bus::kKeyFileEnv);
    std::filesystem::remove_all(dir_);
  }
  // Parses args as a service would and applies them (a fresh log name each: spdlog keeps them).
  bus::BusOptions Apply(std::vector<std::string> args) {
    CLI::App app;
    ServiceFlags flags;
    flags.AddTo(app);
    std::vector<std::string> reversed(args.rbegin(), args.rend());
    app.parse(reversed);
    return flags.Apply("flags-test-" + std::to_string(++runs_));
  }
  std::string dir_;
  int runs_ = 0;
};

TEST_F(ServiceFlagsTest, WithoutAKeyOrInsecureAServiceRefusesToStartAndSaysWhatToDo) {
  const std::string error = ErrorOf([&] { Apply({"--url", "udpm://239.255.76.67:7667"}); });
  EXPECT_NE(error.find("no key"), std::string::npos) << error;
  EXPECT_NE(error.find("--key-file"), std::string::npos) << error;
  EXPECT_NE(error.find("dempref keygen"), std::string::npos) << error;
  EXPECT_NE(error.find("DEMPREF_KEY_FILE"), std::string::npos) << error;
  EXPECT_NE(error.find("--insecure"), std::string::npos) << error;
  const auto insecure = Apply({"--url", "udpm://239.255.76.67:7667", "--insecure"});
  EXPECT_EQ(insecure.key, nullptr);
  // memq:// stays inside the process: nobody else could send on it.
  EXPECT_EQ(Apply({"--url", "memq://"}).key, nullptr);
}

TEST_F(ServiceFlagsTest, TheKeyComesFromKeyFileElseTheEnvironment) {
  const std::string a = dir_ + "/a.key", b = dir_ + "/b.key";
  bus::AuthKey::WriteNewFile(a);
  bus::AuthKey::WriteNewFile(b);
  EXPECT_NE(Apply({"--url", "udpm://239.255.76.67:7667", "--key-file", a}).key, nullptr);
  setenv(bus::kKeyFileEnv, b.c_str(), 1);
  EXPECT_NE(Apply({"--url", "udpm://239.255.76.67:7667"}).key, nullptr);
  // --insecure wins over the environment (asked for on this command line) ...
  EXPECT_EQ(Apply({"--url", "udpm://239.255.76.67:7667", "--insecure"}).key, nullptr);
  // ... but not over a --key-file on the same line.
  EXPECT_NE(ErrorOf([&] {
              Apply({"--insecure", "--key-file", a});
            }).find("contradict"),
            std::string::npos);
  // The environment's file must be a good key too.
  ASSERT_EQ(chmod(b.c_str(), 0644), 0);
  const std::string error = ErrorOf([&] { Apply({"--url", "udpm://239.255.76.67:7667"}); });
  EXPECT_NE(error.find(b), std::string::npos) << error;
  EXPECT_NE(error.find("others"), std::string::npos) << error;
}

}  // namespace
}  // namespace dempref
