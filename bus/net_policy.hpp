#pragma once
// The project's network rule, checked before an LCM instance is created: udpm (multicast) only
// inside a private network namespace made by scripts/netns/, tcpq only to 127.0.0.1 / localhost;
// memq:// and file:// anywhere. LCM's default URL is udpm, so an unset URL is checked as that.

#include <string>

namespace dempref::bus {

// LCM's built-in default when neither a URL nor $LCM_DEFAULT_URL is given.
inline constexpr char kLcmDefaultUrl[] = "udpm://239.255.76.67:7667?ttl=0";

// The URL an LCM instance given `url` would use: url, else $LCM_DEFAULT_URL, else kLcmDefaultUrl.
std::string EffectiveLcmUrl(const std::string& url);

// True when this process runs in a network namespace made by scripts/netns/ (its $DEMPREF_NETNS
// names the namespace the process is in, as readlink /proc/self/ns/net prints it).
bool InPrivateNetns();

// Whether `url` obeys the rule above; else *why (if given) says what is wrong.
bool UrlAllowed(const std::string& url, std::string* why);

}  // namespace dempref::bus
