#pragma once
// What the multiprocess tests need to run real processes: start one (argv, log file), wait for it
// with a timeout, signal it by pid, read the JSON files the services write, and wait for a line in
// a log. Every process a test starts is killed by pid when its Process object goes away, and every
// one gets the test program's deployment key through $DEMPREF_KEY_FILE (TestKeyFile()), so the
// services authenticate their messages in every test without a flag.

#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "bus/auth.hpp"

namespace dempref::testing {

inline double Now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// The key every process of this test program uses: written once into a private folder (removed at
// exit) and exported as $DEMPREF_KEY_FILE, which every service reads when it has no --key-file.
// A key already named in the environment is kept. A test that wants a process without the key
// gives it --insecure or another --key-file.
inline const std::string& TestKeyFile() {
  struct KeyFile {
    KeyFile() {
      if (const char* given = std::getenv(bus::kKeyFileEnv); given && *given) {
        path = given;
        return;
      }
      std::string pattern = "/tmp/dempref-test-key.XXXXXX";
      if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
      dir = pattern;
      path = dir + "/session.key";
      bus::AuthKey::WriteNewFile(path);
      setenv(bus::kKeyFileEnv, path.c_str(), 1);
    }
    ~KeyFile() {
      if (dir.empty()) return;
      std::error_code ignored;
      std::filesystem::remove_all(dir, ignored);
    }
    std::string dir, path;
  };
  static const KeyFile key;
  return key.path;
}

class Process {
 public:
  // Starts argv[0] with stdout and stderr appended to `log` (stdout to `stdout_path` when given)
  // and stdin from `stdin_path`.
  Process(std::vector<std::string> argv, const std::string& log,
          const std::string& stdin_path = "/dev/null", const std::string& stdout_path = "")
      : argv_(std::move(argv)) {
    TestKeyFile();
    pid_ = fork();
    if (pid_ < 0) throw std::runtime_error("fork failed");
    if (pid_ == 0) {
      const int in = open(stdin_path.c_str(), O_RDONLY);
      const int err = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      const int out =
          stdout_path.empty() ? err : open(stdout_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (in < 0 || err < 0 || out < 0) _exit(126);
      dup2(in, 0);
      dup2(out, 1);
      dup2(err, 2);
      std::vector<char*> args;
      for (auto& a : argv_) args.push_back(a.data());
      args.push_back(nullptr);
      execv(args[0], args.data());
      _exit(127);
    }
  }
  ~Process() {
    if (Running()) {
      kill(pid_, SIGKILL);
      WaitFor(5.0);
    }
  }
  Process(const Process&) = delete;
  Process& operator=(const Process&) = delete;

  pid_t pid() const { return pid_; }
  const std::string& name() const { return argv_.front(); }

  bool Running() {
    if (status_) return false;
    int status = 0;
    const pid_t r = waitpid(pid_, &status, WNOHANG);
    if (r == pid_) {
      status_ = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      return false;
    }
    return r == 0;
  }
  // The exit status (128 + signal when killed), or nullopt if still running after `seconds`.
  std::optional<int> WaitFor(double seconds) {
    const double end = Now() + seconds;
    while (Running()) {
      if (Now() > end) return std::nullopt;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return status_;
  }
  void Signal(int sig) {
    if (Running()) kill(pid_, sig);
  }
  // SIGTERM, then SIGKILL if it has not left after `seconds`; returns the exit status.
  int Stop(double seconds = 10.0) {
    Signal(SIGTERM);
    if (auto s = WaitFor(seconds)) return *s;
    kill(pid_, SIGKILL);
    return WaitFor(5.0).value_or(-1);
  }

 private:
  std::vector<std::string> argv_;
  pid_t pid_ = -1;
  std::optional<int> status_;
};

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

inline nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open");
  return nlohmann::json::parse(in);
}

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::trunc);
  out << text;
}

// Waits until the file contains `text`; false after `seconds`.
inline bool WaitForText(const std::string& path, const std::string& text, double seconds) {
  const double end = Now() + seconds;
  while (ReadText(path).find(text) == std::string::npos) {
    if (Now() > end) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return true;
}

// Removes a test's folder when the test passed (a failed test keeps its logs for a look).
class DirCleanup {
 public:
  explicit DirCleanup(std::string dir) : dir_(std::move(dir)) {}
  ~DirCleanup() {
    if (!::testing::Test::HasFailure()) {
      std::error_code ignored;
      std::filesystem::remove_all(dir_, ignored);
    }
  }
  DirCleanup(const DirCleanup&) = delete;
  DirCleanup& operator=(const DirCleanup&) = delete;

 private:
  std::string dir_;
};

// A fresh folder for one test's logs and stats.
inline std::string TempDir(const std::string& name) {
  std::string pattern = "/tmp/dempref-" + name + ".XXXXXX";
  if (mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
  return pattern;
}

// Counter of one channel of a process's "bus" stats (0 when absent).
inline int64_t BusCount(const nlohmann::json& stats, const std::string& channel,
                        const std::string& field) {
  const auto& bus = stats.at("bus");
  if (!bus.contains(channel)) return 0;
  return bus[channel].value(field, int64_t{0});
}
inline int64_t BusDrop(const nlohmann::json& stats, const std::string& channel,
                       const std::string& reason) {
  const auto& bus = stats.at("bus");
  if (!bus.contains(channel)) return 0;
  return bus[channel]["drops"].value(reason, int64_t{0});
}

}  // namespace dempref::testing
