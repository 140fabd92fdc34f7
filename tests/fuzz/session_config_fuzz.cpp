// libFuzzer target: a session config (dempref simulate -c, dempref-coordinator -c). Accepted
// options must write out and read back to the same options (what --resume and the CSV rely on).
#include <cstdlib>

#include "session/session.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  const auto json = dempref::fuzz::ParseJson(data, size);
  if (!json) return 0;
  dempref::SessionOptions options;
  if (!dempref::fuzz::AcceptedOrClearError(
          [&] { options = dempref::SessionOptions::FromJson(*json); }))
    return 0;
  const nlohmann::json written = options.ToJson();
  if (dempref::SessionOptions::FromJson(written).ToJson() != written) std::abort();
  return 0;
}
