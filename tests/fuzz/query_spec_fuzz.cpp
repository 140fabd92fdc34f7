// libFuzzer target: the JSON inputs of `dempref query` and `dempref posterior` (the first byte
// picks which), read as the tool reads them.
#include "tests/fuzz/fuzz_input.hpp"
#include "tools/cli_json.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const bool query = data[0] & 1;
  const auto json = dempref::fuzz::ParseJson(data + 1, size - 1);
  if (!json) return 0;
  dempref::fuzz::AcceptedOrClearError([&] {
    if (query) {
      dempref::QuerySpecFromJson(*json, "request.json");
    } else {
      dempref::PosteriorSpecFromJson(*json, "spec.json");
    }
  });
  return 0;
}
