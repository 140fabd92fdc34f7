#include "bus/validation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <string_view>
#include <vector>

namespace dempref::bus {
namespace {

using dempref_lcm::candidate_t;

// Collects the first problem found; every check below returns false once one is set.
class Checker {
 public:
  Checker(const char* type, std::string* why) : type_(type), why_(why) {}

  bool ok() const { return ok_; }

  template <class... Args>
  bool Fail(const char* field, fmt::format_string<Args...> format, Args&&... args) {
    if (ok_) {
      ok_ = false;
      if (why_ != nullptr) {
        *why_ = fmt::format("{}.{}: {}", type_, field,
                            fmt::format(format, std::forward<Args>(args)...));
      }
    }
    return false;
  }

  bool Range(const char* field, int64_t value, int64_t lo, int64_t hi) {
    if (!ok_) return false;
    if (value < lo || value > hi) return Fail(field, "{} is outside [{}, {}]", value, lo, hi);
    return true;
  }

  bool AtLeast(const char* field, int64_t value, int64_t lo) {
    if (!ok_) return false;
    if (value < lo) return Fail(field, "{} is below {}", value, lo);
    return true;
  }

  bool Session(int64_t session_id) {
    if (!ok_) return false;
    if (session_id == 0)
      return Fail("session_id", "0 is not a session (ids are random and non-zero)");
    return true;
  }

  bool Finite(const char* field, double value) {
    if (!ok_) return false;
    if (!std::isfinite(value)) return Fail(field, "{} is not finite", value);
    return true;
  }

  bool Finite(const char* field, const std::vector<double>& values) {
    if (!ok_) return false;
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (!std::isfinite(values[i])) return Fail(field, "element {} is {}", i, values[i]);
    }
    return true;
  }

  // Declared length against the vector it counts, and against what the dimensions imply.
  template <class V>
  bool Length(const char* field, int64_t declared, const V& values, int64_t expected) {
    if (!ok_) return false;
    if (declared != static_cast<int64_t>(values.size())) {
      return Fail(field, "length field says {} but the array has {}", declared, values.size());
    }
    if (declared != expected)
      return Fail(field, "has {} elements, the dimensions need {}", declared, expected);
    return true;
  }

  // Text without NUL (LCM strings end at the first NUL, so encode would cut it) or other bytes
  // the rule forbids.
  bool Text(const char* field, const std::string& text, std::size_t min_length,
            std::size_t max_length, TextRule rule) {
    if (!ok_) return false;
    std::string problem;
    if (!IsValidText(text, min_length, max_length, rule, &problem)) {
      return Fail(field, "{}", problem);
    }
    return true;
  }

  bool Id(const char* field, const std::string& id) {
    return Text(field, id, 1, kMaxIdLength, TextRule::kId);
  }

  // Lower-case identifier [a-z0-9_], 1..kMaxNameLength.
  bool Name(const char* field, const std::string& name) {
    if (!ok_) return false;
    if (name.empty() || name.size() > static_cast<std::size_t>(kMaxNameLength)) {
      return Fail(field, "length {} is outside [1, {}]", name.size(), kMaxNameLength);
    }
    for (char c : name) {
      if (!((c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) {
        return Fail(field, "\"{}\" is not a lower-case name [a-z0-9_]", Excerpt(name));
      }
    }
    return true;
  }

  // Empty (= defaults) or a JSON text.
  bool Json(const char* field, const std::string& text, std::size_t max_bytes) {
    if (!ok_) return false;
    if (text.size() > max_bytes) return Fail(field, "{} bytes, at most {}", text.size(), max_bytes);
    if (text.empty()) return true;
    if (text.find('\0') != std::string::npos) return Fail(field, "holds a NUL byte");
    if (!nlohmann::json::accept(text)) return Fail(field, "is not valid JSON");
    return true;
  }

  bool AnswerModel(const char* field, const std::string& model) {
    if (!ok_) return false;
    if (model != kAnswerModelPickBest && model != kAnswerModelRanking &&
        model != kAnswerModelApproxPair && model != kAnswerModelPickBestWeak &&
        model != kAnswerModelApproxPairWeak) {
      return Fail(field, "\"{}\" is not \"{}\", \"{}\", \"{}\", \"{}\" or \"{}\"", Excerpt(model),
                  kAnswerModelRanking, kAnswerModelPickBest, kAnswerModelApproxPair,
                  kAnswerModelPickBestWeak, kAnswerModelApproxPairWeak);
    }
    return true;
  }

  // The paper's pair approximation is only defined for two options.
  bool OptionsFitModel(const std::string& model, int32_t num_options) {
    if (!ok_) return false;
    if ((model == kAnswerModelApproxPair || model == kAnswerModelApproxPairWeak) &&
        num_options != 2) {
      return Fail("num_options", "{} but \"{}\" needs 2", num_options, model);
    }
    return true;
  }

  bool Distinct(const char* field, std::vector<int32_t> values) {
    if (!ok_) return false;
    std::sort(values.begin(), values.end());
    const auto dup = std::adjacent_find(values.begin(), values.end());
    if (dup != values.end()) return Fail(field, "{} appears twice", *dup);
    return true;
  }

  bool Utime(int64_t utime) { return AtLeast("utime", utime, 0); }

 private:
  // Hostile text goes into logs: keep it short and printable.
  static std::string Excerpt(const std::string& text) {
    return SanitizeText(text, kMaxExcerptLength, TextRule::kDisplay);
  }

  const char* type_;
  std::string* why_;
  bool ok_ = true;
};

}  // namespace

bool IsAllowedByte(unsigned char c, TextRule rule) {
  const bool control = c < 0x20 || c == 0x7f;
  switch (rule) {
    case TextRule::kId:
      return c > 0x20 && c < 0x7f;
    case TextRule::kLine:
      return !control;
    case TextRule::kMultiline:
      return !control || c == '\n' || c == '\r' || c == '\t';
    case TextRule::kDisplay:
      return c >= 0x20 && c < 0x7f;
  }
  return false;
}

std::string SanitizeText(std::string_view text, std::size_t max_bytes, TextRule rule) {
  constexpr std::string_view kCut = "...";
  const bool cut = text.size() > max_bytes;
  const std::size_t kept =
      cut ? (max_bytes >= kCut.size() ? max_bytes - kCut.size() : max_bytes) : text.size();
  const char replacement = rule == TextRule::kId ? '_' : '?';
  std::string out(text.substr(0, kept));
  for (char& c : out) {
    if (!IsAllowedByte(static_cast<unsigned char>(c), rule)) c = replacement;
  }
  if (cut && max_bytes >= kCut.size()) out += kCut;
  return out;
}

bool IsValidText(std::string_view text, std::size_t min_bytes, std::size_t max_bytes, TextRule rule,
                 std::string* why) {
  auto fail = [&](std::string problem) {
    if (why != nullptr) *why = std::move(problem);
    return false;
  };
  if (text.size() < min_bytes || text.size() > max_bytes) {
    return fail(fmt::format("length {} is outside [{}, {}]", text.size(), min_bytes, max_bytes));
  }
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (IsAllowedByte(c, rule)) continue;
    const char* what = c < 0x20 || c == 0x7f ? "control character"
                       : c == ' '            ? "space"
                                             : "non-ASCII byte";
    return fail(fmt::format("{} 0x{:02x} at byte {}", what, static_cast<unsigned>(c), i));
  }
  return true;
}

bool IsUsableStatus(int8_t status) {
  return status == candidate_t::STATUS_CONVERGED || status == candidate_t::STATUS_NOT_CONVERGED ||
         status == candidate_t::STATUS_DEADLINE;
}

bool IsValid(const dempref_lcm::worker_heartbeat_t& m, std::string* why) {
  Checker c("worker_heartbeat_t", why);
  c.Utime(m.utime);
  c.Id("worker_id", m.worker_id);
  c.Text("host", m.host, 0, kMaxHostLength, TextRule::kLine);
  c.Range("pid", m.pid, 1, INT32_MAX);
  c.Range("threads", m.threads, 1, kMaxThreads);
  c.Range("num_domains", m.num_domains, 0, kMaxDomains);
  c.Length("domains", m.num_domains, m.domains, m.num_domains);
  for (const auto& d : m.domains) c.Name("domains", d);
  c.AtLeast("posterior_version", m.posterior_version, -1);
  c.Range("num_chunks", m.num_chunks, 0, INT32_MAX);
  c.Range("chunks_received", m.chunks_received, 0, m.num_chunks);
  c.AtLeast("request_id", m.request_id, -1);
  c.AtLeast("starts_in_progress", m.starts_in_progress, 0);
  c.AtLeast("starts_done_total", m.starts_done_total, 0);
  c.Text("status", m.status, 0, kMaxTextLength, TextRule::kMultiline);
  c.AtLeast("last_grant_seq", m.last_grant_seq, -1);
  c.Range("num_sent_starts", m.num_sent_starts, 0,
          m.request_id == -1 ? 0 : kMaxSentStartsPerHeartbeat);
  c.Length("sent_starts", m.num_sent_starts, m.sent_starts, m.num_sent_starts);
  for (const int32_t start : m.sent_starts) c.Range("sent_starts", start, 0, kMaxTotalStarts - 1);
  return c.ok();
}

bool IsValid(const dempref_lcm::sample_chunk_t& m, std::string* why) {
  Checker c("sample_chunk_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("posterior_version", m.posterior_version, 0);
  c.Range("num_samples", m.num_samples, 1, INT32_MAX);
  c.Range("dim", m.dim, 1, kMaxFeatureDim);
  c.Range("values_per_chunk", m.values_per_chunk, 1, kMaxValuesPerChunk);
  if (!c.ok()) return false;
  const int64_t total = static_cast<int64_t>(m.num_samples) * m.dim;
  const int64_t num_chunks = (total + m.values_per_chunk - 1) / m.values_per_chunk;
  if (m.num_chunks != num_chunks) {
    return c.Fail("num_chunks", "{} but {} values in chunks of {} make {}", m.num_chunks, total,
                  m.values_per_chunk, num_chunks);
  }
  c.Range("chunk_index", m.chunk_index, 0, num_chunks - 1);
  if (!c.ok()) return false;
  const int64_t first = static_cast<int64_t>(m.chunk_index) * m.values_per_chunk;
  const int64_t expected = std::min<int64_t>(m.values_per_chunk, total - first);
  c.Length("values", m.num_values, m.values, expected);
  c.Finite("values", m.values);
  if (!c.ok()) return false;
  const uint64_t checksum = ChunkChecksum(m);
  if (checksum != static_cast<uint64_t>(m.chunk_checksum)) {
    return c.Fail("chunk_checksum", "{:016x} but the chunk hashes to {:016x} (corrupted)",
                  static_cast<uint64_t>(m.chunk_checksum), checksum);
  }
  return true;
}

bool IsValid(const dempref_lcm::sample_resend_t& m, std::string* why) {
  Checker c("sample_resend_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("posterior_version", m.posterior_version, 0);
  c.Id("worker_id", m.worker_id);
  c.Range("num_indices", m.num_indices, m.request_all ? 0 : 1, kMaxResendIndices);
  c.Length("chunk_indices", m.num_indices, m.chunk_indices, m.num_indices);
  for (int32_t i : m.chunk_indices) c.AtLeast("chunk_indices", i, 0);
  c.Distinct("chunk_indices", m.chunk_indices);
  return c.ok();
}

bool IsValid(const dempref_lcm::query_request_t& m, std::string* why) {
  Checker c("query_request_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("request_id", m.request_id, 0);
  c.AtLeast("posterior_version", m.posterior_version, 0);
  c.Range("num_samples", m.num_samples, 1, INT32_MAX);
  c.Name("domain", m.domain);
  c.Json("domain_options_json", m.domain_options_json, kMaxSettingsJsonBytes);
  c.AnswerModel("answer_model", m.answer_model);
  c.Name("objective_kind", m.objective_kind);
  c.Finite("beta", m.beta);
  if (c.ok() && !(m.beta > 0.0)) c.Fail("beta", "{} must be > 0", m.beta);
  c.Range("num_options", m.num_options, kMinOptions, kMaxOptions);
  c.OptionsFitModel(m.answer_model, m.num_options);
  c.Range("num_new_options", m.num_new_options, 1, m.num_options);
  c.Range("feature_dim", m.feature_dim, 1, kMaxFeatureDim);
  if (c.ok() && m.sample_dim != m.feature_dim) {
    c.Fail("sample_dim", "{} differs from feature_dim {}", m.sample_dim, m.feature_dim);
  }
  if (!c.ok()) return false;
  const int64_t fixed = m.num_options - m.num_new_options;
  c.Length("fixed_features", m.num_fixed_feature_values, m.fixed_features, fixed * m.feature_dim);
  c.Finite("fixed_features", m.fixed_features);
  c.Range("fixed_x_dim", m.fixed_x_dim, 0, kMaxDecisionDim);
  if (!c.ok()) return false;
  c.Length("fixed_x", m.num_fixed_x_values, m.fixed_x, fixed * m.fixed_x_dim);
  c.Finite("fixed_x", m.fixed_x);
  c.Name("optimizer", m.optimizer);
  c.Json("optimizer_settings_json", m.optimizer_settings_json, kMaxSettingsJsonBytes);
  c.Range("total_starts", m.total_starts, 1, kMaxTotalStarts);
  c.AtLeast("deadline_utime", m.deadline_utime, 0);
  c.Range("speculative", m.speculative, 0, 1);
  return c.ok();
}

bool IsValid(const dempref_lcm::work_request_t& m, std::string* why) {
  Checker c("work_request_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("request_id", m.request_id, 0);
  c.Id("worker_id", m.worker_id);
  c.AtLeast("request_seq", m.request_seq, 0);
  c.Range("max_starts", m.max_starts, 1, kMaxStartsPerGrant);
  return c.ok();
}

bool IsValid(const dempref_lcm::work_grant_t& m, std::string* why) {
  Checker c("work_grant_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("request_id", m.request_id, 0);
  c.Id("worker_id", m.worker_id);
  c.AtLeast("request_seq", m.request_seq, 0);
  c.Range("num_starts", m.num_starts, 0, kMaxStartsPerGrant);
  c.Length("start_indices", m.num_starts, m.start_indices, m.num_starts);
  for (int32_t i : m.start_indices) c.Range("start_indices", i, 0, kMaxTotalStarts - 1);
  c.Distinct("start_indices", m.start_indices);
  c.Range("starts_remaining", m.starts_remaining, 0, kMaxTotalStarts);
  return c.ok();
}

bool IsValid(const dempref_lcm::candidate_t& m, std::string* why) {
  Checker c("candidate_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("request_id", m.request_id, 0);
  c.AtLeast("posterior_version", m.posterior_version, 0);
  c.Id("worker_id", m.worker_id);
  c.Range("start_index", m.start_index, 0, kMaxTotalStarts - 1);
  c.Range("status", m.status, candidate_t::STATUS_CONVERGED, candidate_t::STATUS_REJECTED);
  c.Text("message", m.message, 0, kMaxTextLength, TextRule::kMultiline);
  c.Finite("objective", m.objective);
  const int64_t min_dim = IsUsableStatus(m.status) ? 1 : 0;
  c.Range("x_dim", m.x_dim, min_dim, kMaxDecisionDim);
  c.Length("x", m.x_dim, m.x, m.x_dim);
  c.Finite("x", m.x);
  c.Range("num_new_options", m.num_new_options, min_dim, kMaxOptions);
  c.Range("feature_dim", m.feature_dim, min_dim, kMaxFeatureDim);
  if (!c.ok()) return false;
  c.Length("features", m.num_feature_values, m.features,
           static_cast<int64_t>(m.num_new_options) * m.feature_dim);
  c.Finite("features", m.features);
  c.AtLeast("evaluations", m.evaluations, 0);
  c.Finite("seconds", m.seconds);
  if (c.ok() && m.seconds < 0.0) c.Fail("seconds", "{} is negative", m.seconds);
  return c.ok();
}

bool IsValid(const dempref_lcm::query_t& m, std::string* why) {
  Checker c("query_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("query_id", m.query_id, 0);
  c.AtLeast("posterior_version", m.posterior_version, 0);
  c.Name("domain", m.domain);
  c.Range("num_options", m.num_options, kMinOptions, kMaxOptions);
  c.Range("feature_dim", m.feature_dim, 1, kMaxFeatureDim);
  if (!c.ok()) return false;
  c.Length("features", m.num_feature_values, m.features,
           static_cast<int64_t>(m.num_options) * m.feature_dim);
  c.Finite("features", m.features);
  c.AnswerModel("answer_model", m.answer_model);
  c.OptionsFitModel(m.answer_model, m.num_options);
  c.Json("trajectories_json", m.trajectories_json, kMaxTrajectoriesJsonBytes);
  c.AtLeast("deadline_utime", m.deadline_utime, 0);
  return c.ok();
}

bool IsValid(const dempref_lcm::answer_t& m, std::string* why) {
  Checker c("answer_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("query_id", m.query_id, 0);
  c.Id("interface_id", m.interface_id);
  c.AnswerModel("answer_model", m.answer_model);
  c.Range("num_options", m.num_options, kMinOptions, kMaxOptions);
  if (!c.ok()) return false;
  c.OptionsFitModel(m.answer_model, m.num_options);
  if (!c.ok()) return false;
  const int64_t expected = m.answer_model == kAnswerModelRanking ? m.num_options : 1;
  c.Length("answer_indices", m.num_answers, m.answer_indices, expected);
  const bool weak =
      m.answer_model == kAnswerModelPickBestWeak || m.answer_model == kAnswerModelApproxPairWeak;
  for (int32_t i : m.answer_indices) {
    // A weak model's one index may be kAnswerAboutTheSame ("about the same").
    if (weak && i == kAnswerAboutTheSame) continue;
    if (i == kAnswerAboutTheSame) {
      // answer_model passed its check above, so it is one of the known names.
      c.Fail("answer_indices",
             "{} (\"about the same\") is no answer of \"{}\" (only \"{}\" and \"{}\")", i,
             m.answer_model, kAnswerModelPickBestWeak, kAnswerModelApproxPairWeak);
    }
    c.Range("answer_indices", i, 0, m.num_options - 1);
  }
  // With "ranking", distinct and num_options long means a permutation.
  c.Distinct("answer_indices", m.answer_indices);
  return c.ok();
}

bool IsValid(const dempref_lcm::answer_ack_t& m, std::string* why) {
  Checker c("answer_ack_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.AtLeast("query_id", m.query_id, 0);
  c.Id("interface_id", m.interface_id);
  c.Text("message", m.message, 0, kMaxTextLength, TextRule::kMultiline);
  return c.ok();
}

bool IsValid(const dempref_lcm::session_status_t& m, std::string* why) {
  Checker c("session_status_t", why);
  c.Utime(m.utime);
  c.Session(m.session_id);
  c.Name("domain", m.domain);
  c.Text("state", m.state, 1, kMaxNameLength, TextRule::kLine);
  c.AtLeast("query_index", m.query_index, 0);
  c.AtLeast("num_queries", m.num_queries, -1);
  c.AtLeast("posterior_version", m.posterior_version, -1);
  c.AtLeast("workers_alive", m.workers_alive, 0);
  c.Finite("m", m.m);
  // A little slack: m is a cosine computed in floating point.
  if (c.ok() && std::abs(m.m) > 1.0 + 1e-9) c.Fail("m", "{} is outside [-1, 1]", m.m);
  c.Range("num_features", m.num_features, 0, kMaxFeatureDim);
  c.Length("posterior_mean", m.num_features, m.posterior_mean, m.num_features);
  c.Finite("posterior_mean", m.posterior_mean);
  c.Text("message", m.message, 0, kMaxTextLength, TextRule::kMultiline);
  return c.ok();
}

}  // namespace dempref::bus
