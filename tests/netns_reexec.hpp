#pragma once
// The re-exec of a test program into a network namespace made by scripts/netns/, shared by the
// udpm bus test and the multiprocess tests.

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "bus/net_policy.hpp"

namespace dempref::testing {

// Re-runs this test program under `script` (private-net.sh or three-hosts.sh) unless it already
// runs in a namespace made by scripts/netns/, or only lists its tests for ctest.
inline void ReexecInNamespace(int argc, char** argv, const std::string& script,
                              const char* marker) {
  bool listing = false;
  for (int i = 1; i < argc; ++i)
    listing = listing || std::strncmp(argv[i], "--gtest_list_tests", 18) == 0;
  if (listing || bus::InPrivateNetns() || std::getenv(marker) != nullptr) return;
  const std::string probe = "'" + script + "' true >/dev/null 2>&1";
  char self[4096];
  const ssize_t n = readlink("/proc/self/exe", self, sizeof self - 1);
  if (n <= 0 || std::system(probe.c_str()) != 0) return;  // the tests skip themselves
  self[n] = '\0';
  setenv(marker, "1", 1);
  std::vector<char*> args;
  args.push_back(const_cast<char*>(script.c_str()));
  args.push_back(self);
  for (int i = 1; i < argc; ++i) args.push_back(argv[i]);
  args.push_back(nullptr);
  execv(script.c_str(), args.data());
  std::perror("execv");
}

}  // namespace dempref::testing
