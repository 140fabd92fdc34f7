#pragma once
// The command-line flags that set up a session, shared by `dempref simulate|experiment` and
// `dempref-coordinator`: a session JSON file plus flags written over its keys.
//
// The rule: a flag the user gave wins over the config. Its value replaces the config's key and
// goes through the same strict reading as the file (an error names the flag); where a config key
// would undo what the flag says, the flag drops that key too: --demos N (N simulated
// demonstrations) drops the config's demonstrations_path, and --domain D, when D is not the
// config's domain, drops the keys that describe that other domain (domain_options, w_true,
// demonstrations_path).

#include <CLI/CLI.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "domains/trajectory_io.hpp"
#include "session/session.hpp"

namespace dempref {

class SessionFlags {
 public:
  SessionFlags() {
    for (const Spec& spec : Specs()) flags_.push_back({&spec, nullptr, ""});
  }
  // AddTo keeps pointers into this object.
  SessionFlags(const SessionFlags&) = delete;
  SessionFlags& operator=(const SessionFlags&) = delete;

  // Registers -c/--config and every flag on `app` (a subcommand or the main app) except those
  // named in `without` (flags a command has no use for, which it then refuses).
  void AddTo(CLI::App* app, const std::vector<std::string>& without = {}) {
    app->add_option("-c,--config", config_,
                    "session JSON (see the README); flags given win over it");
    for (Flag& flag : flags_) {
      bool skip = false;
      for (const auto& w : without) skip = skip || w == flag.spec->name;
      if (skip) continue;
      if (flag.spec->kind == Kind::kSwitch) {
        flag.option = app->add_flag(flag.spec->name, flag.spec->help);
      } else {
        flag.option = app->add_option(flag.spec->name, flag.value, flag.spec->help)
                          ->type_name(flag.spec->kind == Kind::kInteger  ? "INT"
                                      : flag.spec->kind == Kind::kNumber ? "NUMBER"
                                                                         : "TEXT");
      }
    }
  }

  // The config file's JSON (an empty object without one) with the given flags written over it.
  nlohmann::json ToJson() const {
    nlohmann::json json = config_.empty() ? nlohmann::json::object() : ReadJsonFile(config_);
    ExpectJsonObject(json, config_);
    for (const Flag& flag : flags_) {
      if (!Given(flag)) continue;
      const nlohmann::json value = FlagValue(flag);
      const bool changes_domain =
          flag.spec->pointer == "/domain" &&
          value !=
              (json.contains("domain") ? json["domain"] : nlohmann::json(SessionOptions{}.domain));
      for (const auto& key : changes_domain ? kDomainKeys : flag.spec->drops) json.erase(key);
      const nlohmann::json::json_pointer pointer(flag.spec->pointer);
      const auto parent = pointer.parent_pointer();
      if (!parent.empty() && json.contains(parent))
        ExpectJsonObject(json[parent], config_ + ":" + parent.to_string());
      json[pointer] = value;
    }
    return json;
  }

  // The session the config and the flags describe. An error names the flag that caused it, or
  // else the config file.
  SessionOptions Options() const {
    const nlohmann::json json = ToJson();
    try {
      return SessionOptions::FromJson(json);
    } catch (const std::invalid_argument& e) {
      const std::string message = e.what();
      for (const Flag& flag : flags_) {
        std::string path = SessionOptionsFields().owner() + flag.spec->pointer;
        for (char& c : path) c = c == '/' ? '.' : c;
        const bool names_it =
            message.rfind(path + " ", 0) == 0 || message.rfind(path + ":", 0) == 0;
        if (Given(flag) && names_it) throw std::invalid_argument(flag.spec->name + ": " + message);
      }
      if (!config_.empty()) throw std::invalid_argument(config_ + ": " + message);
      throw;
    }
  }

  const std::string& config() const { return config_; }

 private:
  // kInteger and kNumber: read as a JSON number (1000, 1e3); they differ in the help's type name.
  enum class Kind { kInteger, kNumber, kText, kSwitch };
  struct Spec {
    std::string name;     // "--samples"
    std::string pointer;  // the session JSON key it sets, "/sampler/num_samples"
    Kind kind;
    std::string help;
    std::vector<std::string> drops;  // config keys that would undo the flag
  };
  struct Flag {
    const Spec* spec;
    CLI::Option* option;  // null until AddTo, and for flags a command leaves out
    std::string value;    // as typed; read as JSON (numbers) or kept as a string
  };

  // The keys of a session config that describe its domain.
  inline static const std::vector<std::string> kDomainKeys = {"domain_options", "w_true",
                                                              "demonstrations_path"};

  static const std::vector<Spec>& Specs() {
    static const std::vector<Spec> specs = {
        {"--domain",
         "/domain",
         Kind::kText,
         "driver, lander or fetch; one other than the config's also drops the config's "
         "domain_options, w_true and "
         "demonstrations_path",
         {}},
        {"--queries", "/num_queries", Kind::kInteger, "number of queries", {}},
        {"--demos",
         "/num_demonstrations",
         Kind::kInteger,
         "number of simulated demonstrations (0: none); drops the config's demonstrations_path",
         {"demonstrations_path"}},
        {"--options", "/num_options", Kind::kInteger, "options per query", {}},
        {"--answer-model",
         "/answer_model",
         Kind::kText,
         "ranking (the default), pick_best, approx_pair, or pick_best_weak / approx_pair_weak "
         "(\"about the same\" allowed)",
         {}},
        {"--objective",
         "/objective",
         Kind::kText,
         "information_gain (the default) or volume_removal",
         {}},
        {"--human", "/human", Kind::kText, "optimal or noisy (simulated person)", {}},
        {"--same-threshold",
         "/human_same_threshold",
         Kind::kNumber,
         "the simulated person finds options about the same when their rewards differ by less",
         {}},
        {"--no-ic", "/iterated_correction", Kind::kSwitch, "turn iterated correction off", {}},
        {"--samples", "/sampler/num_samples", Kind::kInteger, "posterior samples", {}},
        {"--starts", "/optimizer/num_starts", Kind::kInteger, "optimisation starts per query", {}},
        {"--evaluations",
         "/optimizer/max_evaluations_per_start",
         Kind::kInteger,
         "max objective evaluations per start",
         {}},
        {"--threads",
         "/optimizer/threads",
         Kind::kInteger,
         "optimisation threads in this process",
         {}},
        {"--seed", "/seed", Kind::kInteger, "session seed", {}},
        {"--csv", "/csv_path", Kind::kText, "per-iteration CSV to write", {}},
        {"--answers",
         "/answers_path",
         Kind::kText,
         "append every answer to this JSON-lines journal",
         {}},
        {"--journal",
         "/journal_path",
         Kind::kText,
         "crash-safe session journal to create (resume from it with --resume)",
         {}},
    };
    return specs;
  }

  static bool Given(const Flag& flag) { return flag.option != nullptr && flag.option->count() > 0; }

  static nlohmann::json FlagValue(const Flag& flag) {
    switch (flag.spec->kind) {
      case Kind::kSwitch:
        return false;  // --no-ic is the one switch: it turns iterated correction off
      case Kind::kText:
        return flag.value;
      case Kind::kInteger:
      case Kind::kNumber:
        break;
    }
    const nlohmann::json number = nlohmann::json::parse(flag.value, nullptr, false);
    if (!number.is_number()) {
      throw std::invalid_argument(flag.spec->name + ": expected a number, got \"" + flag.value +
                                  "\"");
    }
    return number;
  }

  std::string config_;
  std::vector<Flag> flags_;
};

}  // namespace dempref
