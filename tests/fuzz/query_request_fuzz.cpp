// libFuzzer target: a query_request_t as a worker takes it: decoded, validated by the bus, then
// decoded into a QueryRequestSpec (the settings JSON inside it) and its domain made, as the
// worker's DomainCache makes it (Driver and Lander; Fetch loads a model per input, too slow).
#include <cstdlib>

#include "bus/validation.hpp"
#include "service/query_task.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dempref_lcm::query_request_t msg;
  if (size > 1 << 24 || msg.decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
    return 0;
  if (!dempref::bus::IsValid(msg, nullptr)) return 0;
  dempref::QueryRequestSpec spec;
  if (!dempref::fuzz::AcceptedOrClearError([&] { spec = dempref::ParseQueryRequest(msg); }))
    return 0;
  if (spec.num_options != msg.num_options) std::abort();
  if (spec.domain != "driver" && spec.domain != "lander") return 0;
  static dempref::DomainCache cache;
  dempref::fuzz::AcceptedOrClearError([&] { cache.Get(spec.domain, spec.domain_options); });
  return 0;
}
