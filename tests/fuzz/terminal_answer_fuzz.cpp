// libFuzzer target: what a person types into dempref-terminal (the first byte picks the answer
// model and the number of options). A parsed answer is always valid for the query; anything else
// is refused with a message saying what is wrong.
#include <string>

#include "interface/interface_client.hpp"
#include "learning/answer_model.hpp"
#include "tests/fuzz/fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  const auto model =
      (data[0] & 1) ? dempref::AnswerModel::kRanking : dempref::AnswerModel::kPickBest;
  const int num_options = 2 + (data[0] >> 1) % 7;
  const std::string text(reinterpret_cast<const char*>(data + 1), size - 1);
  dempref::Answer answer;
  if (dempref::fuzz::AcceptedOrClearError(
          [&] { answer = dempref::ParseAnswerText(text, model, num_options); }))
    dempref::ValidateAnswer(model, num_options, answer);  // throws (a finding) if invalid
  return 0;
}
