#include "bus/ids.hpp"

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <random>

#include "bus/validation.hpp"

namespace dempref::bus {

int64_t NowUtime() {
  using namespace std::chrono;
  return duration_cast<microseconds>(system_clock::now().time_since_epoch()).count();
}

std::string Hex(int64_t id) {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx", static_cast<unsigned long long>(id));
  return text;
}

int64_t NewSessionId() {
  std::random_device device;
  // Mix in the clock: random_device may be deterministic on some platforms.
  std::seed_seq seed{device(),
                     device(),
                     device(),
                     device(),
                     static_cast<unsigned>(NowUtime()),
                     static_cast<unsigned>(getpid())};
  std::mt19937_64 rng(seed);
  int64_t id = 0;
  while (id == 0) id = static_cast<int64_t>(rng() >> 1);
  return id;
}

std::string MakeProcessId() {
  char host[256] = {0};
  if (gethostname(host, sizeof host - 1) != 0 || host[0] == '\0')
    std::snprintf(host, sizeof host, "host");
  std::random_device device;
  char suffix[16];
  std::snprintf(suffix, sizeof suffix, "%04x", device() & 0xffffU);
  // worker_id and interface_id must pass validation (printable ASCII without spaces).
  return SanitizeText(std::string(host) + ":" + std::to_string(getpid()) + ":" + suffix,
                      kMaxIdLength, TextRule::kId);
}

}  // namespace dempref::bus
