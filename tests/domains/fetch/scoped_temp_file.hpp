#pragma once
// A file in a fresh directory under /tmp, removed with its directory when the test ends.

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <stdexcept>
#include <string>

namespace dempref::testing {

class ScopedTempFile {
 public:
  ScopedTempFile(const std::string& name, const std::string& text) {
    char dir[] = "/tmp/dempref_fetch_test_XXXXXX";
    if (mkdtemp(dir) == nullptr) throw std::runtime_error("mkdtemp failed");
    dir_ = dir;
    path_ = dir_ + "/" + name;
    std::ofstream(path_) << text;
  }
  ~ScopedTempFile() {
    std::remove(path_.c_str());
    rmdir(dir_.c_str());
  }
  ScopedTempFile(const ScopedTempFile&) = delete;
  ScopedTempFile& operator=(const ScopedTempFile&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string dir_, path_;
};

}  // namespace dempref::testing
