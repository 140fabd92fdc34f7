// libFuzzer target: the body of dempref-web's POST /api/answer against an open Driver query.
// Every body gets a verdict: a refusal carries {"error": why}; only an acceptance (202: recorded,
// being sent) publishes an answer, and that answer is a valid one for the query.
#include <cstdlib>
#include <string>

#include "interface/web/web_state.hpp"
#include "learning/answer_model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, std::size_t size) {
  dempref::ReceivedQuery query;
  query.session_id = 0x5eed;
  query.query_id = 3;
  query.posterior_version = 2;
  query.domain = "driver";
  query.model = dempref::AnswerModel::kRanking;
  query.features = Eigen::MatrixXd::Zero(3, 4);
  dempref::WebState state;
  state.SetQuery(query, nlohmann::json::object());
  const dempref::WebPostVerdict verdict =
      state.PostAnswer(std::string(reinterpret_cast<const char*>(data), size));
  if (verdict.publish.has_value() != (verdict.http_status == 202)) std::abort();
  if (!verdict.publish) {
    const auto error = verdict.body.find("error");
    if (error == verdict.body.end() || !error->is_string() || error->get<std::string>().empty())
      std::abort();
  } else {
    dempref::ValidateAnswer(query.model, 3, *verdict.publish);  // throws (a finding) if invalid
  }
  return 0;
}
