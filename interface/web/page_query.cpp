#include "interface/web/page_query.hpp"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "bus/ids.hpp"
#include "domains/trajectory_io.hpp"
#include "learning/answer_model.hpp"

namespace dempref {

PageQueryBuilder::PageQueryBuilder(std::map<std::string, nlohmann::json> domain_options)
    : domain_options_(std::move(domain_options)) {}

PageQueryBuilder::DomainEntry* PageQueryBuilder::Entry(const std::string& name, std::string* why) {
  auto it = domains_.find(name);
  if (it != domains_.end()) return &it->second;
  try {
    const auto options = domain_options_.find(name);
    DomainEntry entry;
    entry.domain = MakeDomain(
        name, options == domain_options_.end() ? nlohmann::json::object() : options->second);
    entry.workspace = entry.domain->MakeWorkspace();
    return &domains_.emplace(name, std::move(entry)).first->second;
  } catch (const std::exception& e) {
    *why = e.what();
    return nullptr;
  }
}

nlohmann::json PageQueryBuilder::Build(const ReceivedQuery& query) {
  const int n = static_cast<int>(query.features.rows());
  nlohmann::json warnings = nlohmann::json::array();
  nlohmann::json features = nlohmann::json::array();
  for (int r = 0; r < n; ++r) features.push_back(VectorToJson(query.features.row(r).transpose()));
  nlohmann::json feature_names = nlohmann::json::array();
  if (query.display.is_object() && query.display.contains("feature_names") &&
      query.display["feature_names"].is_array()) {
    feature_names = query.display["feature_names"];
  }
  const nlohmann::json* shown = nullptr;
  if (query.display.is_object() && query.display.contains("options") &&
      query.display["options"].is_array() &&
      query.display["options"].size() == static_cast<std::size_t>(n)) {
    shown = &query.display["options"];
  } else {
    warnings.push_back("the query carries no trajectories to draw (features only)");
  }
  std::string why;
  DomainEntry* entry = Entry(query.domain, &why);
  if (!entry) warnings.push_back("domain \"" + query.domain + "\" cannot be made here: " + why);
  if (entry && feature_names.empty()) feature_names = entry->domain->FeatureNames();

  nlohmann::json options = nlohmann::json::array();
  for (int i = 0; i < n; ++i) {
    nlohmann::json option = {{"index", i}, {"viewer", nullptr}, {"geometry", "none"}};
    const nlohmann::json* sent = shown ? &(*shown)[static_cast<std::size_t>(i)] : nullptr;
    if (sent && entry) {
      try {
        const Trajectory given = TrajectoryFromJson(*sent, fmt::format("option {}", i + 1));
        const Trajectory rolled =
            entry->domain->Rollout(*entry->workspace, given.scenario, given.controls);
        const Eigen::VectorXd expected = query.features.row(i).transpose();
        const double scale = std::max(1.0, expected.lpNorm<Eigen::Infinity>());
        const double error = (rolled.features - expected).lpNorm<Eigen::Infinity>();
        if (rolled.features.size() != expected.size() || !(error <= kFeatureTolerance * scale)) {
          throw std::runtime_error(fmt::format(
              "rolled out here, option {}'s features differ from the query's by {:.3g}: start "
              "dempref-web with the session's domain options (-c session.json)",
              i + 1, error));
        }
        option["viewer"] = entry->domain->ViewerJson(rolled);
        option["geometry"] = "web";
      } catch (const std::exception& e) {
        warnings.push_back(e.what());
      }
    }
    if (option["geometry"] == "none" && sent && sent->is_object() && sent->contains("viewer")) {
      option["viewer"] = (*sent)["viewer"];
      option["geometry"] = "coordinator";
    }
    options.push_back(std::move(option));
  }
  return {{"session", bus::Hex(query.session_id)},
          {"query_id", query.query_id},
          {"posterior_version", query.posterior_version},
          {"domain", query.domain},
          {"answer_model", ToString(query.model)},
          {"num_options", n},
          {"feature_names", feature_names},
          {"features", features},
          {"published_utime", query.utime},
          {"options", options},
          {"warnings", warnings}};
}

}  // namespace dempref
