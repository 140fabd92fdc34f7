#pragma once
// The domain work behind the page: each option of a query rolled out again with the real domain and
// turned into the geometry the page draws (Domain::ViewerJson), so the page only draws. The query's
// own features are the check: when the rollout here does not reproduce them (this process was
// given other domain options than the coordinator), the coordinator's viewer JSON is shown instead
// and the page says why.

#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "domains/domain.hpp"
#include "interface/interface_client.hpp"

namespace dempref {

class PageQueryBuilder {
 public:
  // Relative tolerance of the feature check (a re-simulation is bit-identical; the margin covers
  // the JSON round trip of the controls).
  static constexpr double kFeatureTolerance = 1e-6;

  // domain_options: per domain name, the options MakeDomain gets (a domain not listed gets {}).
  explicit PageQueryBuilder(std::map<std::string, nlohmann::json> domain_options = {});

  // The page's view of a query: ids, answer model, feature names and values, the query_t time
  // stamp, and per option its viewer geometry and where that came from ("web": rolled out here;
  // "coordinator": query_t's; "none"). Never throws for a bad query: what went wrong is listed in
  // "warnings".
  nlohmann::json Build(const ReceivedQuery& query);

 private:
  struct DomainEntry {
    std::unique_ptr<Domain> domain;
    std::unique_ptr<DomainWorkspace> workspace;
  };
  // Null (with *why set) when the domain cannot be made.
  DomainEntry* Entry(const std::string& name, std::string* why);

  std::map<std::string, nlohmann::json> domain_options_;
  std::map<std::string, DomainEntry> domains_;
};

}  // namespace dempref
