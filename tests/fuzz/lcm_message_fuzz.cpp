// libFuzzer target, built once per LCM message type (DEMPREF_FUZZ_MESSAGE names it): the bytes are
// decoded as the bus decodes them (a message must use every byte) and validated; a refusal says
// why. A valid message must encode again to bytes that decode to the same bytes and stay valid:
// the validator decides on the message, not on how its bytes happened to be written.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "bus/messages.hpp"
#include "bus/validation.hpp"

namespace {

using Message = dempref_lcm::DEMPREF_FUZZ_MESSAGE;

template <class T>
auto SetLengthsIfAny(T* msg, int) -> decltype(dempref::bus::SetLengths(msg), void()) {
  dempref::bus::SetLengths(msg);
}
template <class T>
void SetLengthsIfAny(T*, long) {}

std::vector<uint8_t> Encode(const Message& msg) {
  std::vector<uint8_t> bytes(static_cast<std::size_t>(msg.getEncodedSize()));
  if (msg.encode(bytes.data(), 0, static_cast<int>(bytes.size())) != static_cast<int>(bytes.size()))
    std::abort();  // a decoded message that cannot be encoded again
  return bytes;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  Message msg;
  if (size > 1 << 24 || msg.decode(data, 0, static_cast<int>(size)) != static_cast<int>(size))
    return 0;
  std::string why;
  const bool valid = dempref::bus::IsValid(msg, &why);
  if (!valid && why.empty()) std::abort();  // a refusal must say why
  // LCM writes a string up to its first NUL, so only a valid message (its texts have none) must
  // survive the round trip; it is what a process may forward or store.
  if (!valid) return 0;
  SetLengthsIfAny(&msg, 0);
  const std::vector<uint8_t> once = Encode(msg);
  Message again;
  if (again.decode(once.data(), 0, static_cast<int>(once.size())) != static_cast<int>(once.size()))
    std::abort();
  if (Encode(again) != once) std::abort();
  if (!dempref::bus::IsValid(again, &why)) std::abort();
  return 0;
}
