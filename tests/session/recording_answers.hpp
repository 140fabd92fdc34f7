#pragma once
// A session test's simulated person that remembers every query it was shown and every answer it
// gave (the session's own person for its options and the domain's true weight).

#include <memory>
#include <vector>

#include "domains/domain.hpp"
#include "session/session.hpp"

namespace dempref::testing {

class RecordingAnswers : public AnswerSource {
 public:
  explicit RecordingAnswers(const SessionOptions& o)
      : inner_(MakeSimulatedAnswerSource(o, DefaultTrueWeight(o.domain))) {}
  Answer Ask(const ShownQuery& q) override {
    shown.push_back(q);
    answers.push_back(inner_->Ask(q));
    return answers.back();
  }
  std::vector<ShownQuery> shown;
  std::vector<Answer> answers;

 private:
  std::unique_ptr<AnswerSource> inner_;
};

}  // namespace dempref::testing
