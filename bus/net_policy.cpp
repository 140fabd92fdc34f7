#include "bus/net_policy.hpp"

#include <unistd.h>

#include <cstdlib>
#include <string_view>

namespace dempref::bus {
namespace {

bool StartsWith(std::string_view text, std::string_view prefix) {
  return text.substr(0, prefix.size()) == prefix;
}

std::string CurrentNetns() {
  char buffer[128];
  const ssize_t n = readlink("/proc/self/ns/net", buffer, sizeof buffer - 1);
  if (n <= 0) return {};
  return std::string(buffer, static_cast<std::size_t>(n));
}

}  // namespace

std::string EffectiveLcmUrl(const std::string& url) {
  if (!url.empty()) return url;
  const char* env = std::getenv("LCM_DEFAULT_URL");
  if (env != nullptr && env[0] != '\0') return env;
  return kLcmDefaultUrl;
}

bool InPrivateNetns() {
  const char* marker = std::getenv("DEMPREF_NETNS");
  if (marker == nullptr || marker[0] == '\0') return false;
  const std::string current = CurrentNetns();
  return !current.empty() && current == marker;
}

bool UrlAllowed(const std::string& url, std::string* why) {
  auto fail = [&](std::string text) {
    if (why != nullptr) *why = std::move(text);
    return false;
  };
  if (StartsWith(url, "memq://") || StartsWith(url, "file://")) return true;
  if (StartsWith(url, "udpm://")) {
    if (InPrivateNetns()) return true;
    return fail("udpm URL '" + url +
                "' outside a private network namespace: run the process under "
                "scripts/netns/private-net.sh or on a scripts/netns/three-hosts.sh host");
  }
  if (StartsWith(url, "tcpq://")) {
    std::string_view rest = std::string_view(url).substr(7);
    const std::string_view host = rest.substr(0, rest.find_first_of(":/?"));
    if (host == "127.0.0.1" || host == "localhost") return true;
    return fail("tcpq URL '" + url + "' is not on 127.0.0.1 (tcpq is only allowed on loopback)");
  }
  return fail("LCM URL '" + url +
              "' has a provider this project does not allow (memq, file, udpm, tcpq)");
}

}  // namespace dempref::bus
