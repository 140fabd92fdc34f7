#pragma once
// The command-line flags that set up a session, shared by `dempref simulate|experiment` and
// `dempref-coordinator`: a session JSON file plus flags that override its keys.

#include <CLI/CLI.hpp>
#include <string>

#include "session/session.hpp"
#include "domains/trajectory_io.hpp"

namespace dempref {

struct SessionFlags {
  std::string config, domain, answer_model, objective, human, csv, answers;
  int queries = -1, demos = -1, num_options = -1, samples = -1, starts = -1, evaluations = -1, threads = -1;
  long long seed = -1;
  bool no_ic = false;

  // Registers every flag on `app` (a subcommand or the main app).
  void AddTo(CLI::App* app) {
    app->add_option("-c,--config", config, "session JSON (see the README)");
    app->add_option("--domain", domain, "driver, lander or fetch");
    app->add_option("--queries", queries, "number of queries");
    app->add_option("--demos", demos, "number of demonstrations");
    app->add_option("--options", num_options, "options per query");
    app->add_option("--answer-model", answer_model, "ranking, pick_best or approx_pair");
    app->add_option("--objective", objective, "information_gain or volume_removal");
    app->add_option("--human", human, "optimal or noisy (simulated person)");
    app->add_flag("--no-ic", no_ic, "turn iterated correction off");
    app->add_option("--samples", samples, "posterior samples");
    app->add_option("--starts", starts, "optimisation starts per query");
    app->add_option("--evaluations", evaluations, "max objective evaluations per start");
    app->add_option("--threads", threads, "optimisation threads in this process");
    app->add_option("--seed", seed, "session seed");
    app->add_option("--csv", csv, "per-iteration CSV to write");
    app->add_option("--answers", answers, "append every answer to this JSON-lines journal");
  }

  // The config file's JSON (empty object without one) with the given flags written over it.
  nlohmann::json ToJson() const {
    nlohmann::json json = config.empty() ? nlohmann::json::object() : ReadJsonFile(config);
    if (!domain.empty()) json["domain"] = domain;
    if (queries >= 0) json["num_queries"] = queries;
    if (demos >= 0) json["num_demonstrations"] = demos;
    if (num_options >= 0) json["num_options"] = num_options;
    if (!answer_model.empty()) json["answer_model"] = answer_model;
    if (!objective.empty()) json["objective"] = objective;
    if (!human.empty()) json["human"] = human;
    if (no_ic) json["iterated_correction"] = false;
    if (samples >= 0) json["sampler"]["num_samples"] = samples;
    if (starts >= 0) json["optimizer"]["num_starts"] = starts;
    if (evaluations >= 0) json["optimizer"]["max_evaluations_per_start"] = evaluations;
    if (threads >= 0) json["optimizer"]["threads"] = threads;
    if (seed >= 0) json["seed"] = seed;
    if (!csv.empty()) json["csv_path"] = csv;
    if (!answers.empty()) json["answers_path"] = answers;
    return json;
  }

  SessionOptions Options() const { return SessionOptions::FromJson(ToJson()); }
};

}  // namespace dempref
