#include <stdexcept>

#include "common/json_option.hpp"
#include "domains/domain.hpp"
#include "domains/driver/driver_domain.hpp"
#include "domains/fetch/fetch_domain.hpp"
#include "domains/lander/lander_domain.hpp"

namespace dempref {

namespace {

// Every domain MakeDomain knows: the one list the factory, the option checks and the names read.
struct DomainEntry {
  const char* name;
  std::unique_ptr<Domain> (*make)(const nlohmann::json& options);
  void (*check_options)(const nlohmann::json& options, const std::string& path);
  Eigen::VectorXd true_weight;  // reference facts §2-4, before normalisation
};

const std::vector<DomainEntry>& Domains() {
  static const std::vector<DomainEntry> domains = {
      {"driver", MakeDriverDomain,
       [](const nlohmann::json& o, const std::string& p) { DriverOptions::FromJson(o, p); },
       Eigen::Vector4d(0.5, -0.2, 0.2, -0.7)},
      {"lander", MakeLanderDomain,
       [](const nlohmann::json& o, const std::string& p) { LanderOptionsFromJson(o, p); },
       Eigen::Vector4d(-0.4, 0.4, -0.2, -0.7)},
      {"fetch", MakeFetchDomain,
       [](const nlohmann::json& o, const std::string& p) { FetchOptionsFromJson(o, p); },
       Eigen::Vector3d(-0.9, -0.3, 0.6)},
  };
  return domains;
}

const DomainEntry& Find(const std::string& name) {
  std::string known;
  for (const auto& d : Domains()) {
    if (d.name == name) return d;
    known += (known.empty() ? "" : ", ") + std::string(d.name);
  }
  throw std::invalid_argument("unknown domain \"" + name + "\" (known: " + known + ")");
}

}  // namespace

std::vector<std::string> DomainNames() {
  std::vector<std::string> names;
  for (const auto& d : Domains()) names.push_back(d.name);
  return names;
}

void CheckDomainName(const std::string& name) { Find(name); }

std::string ReadDomainName(const nlohmann::json& value, const std::string& path) {
  const std::string name = ReadJsonText(value, path);
  try {
    CheckDomainName(name);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(path + ": " + e.what());
  }
  return name;
}

void CheckDomainOptions(const std::string& name, const nlohmann::json& options,
                        const std::string& path) {
  Find(name).check_options(options, path);
}

std::unique_ptr<Domain> MakeDomain(const std::string& name, const nlohmann::json& options) {
  return Find(name).make(options);
}

Eigen::VectorXd DefaultTrueWeight(const std::string& domain) {
  return Find(domain).true_weight.normalized();
}

}  // namespace dempref
