#include <stdexcept>

#include "domains/domain.hpp"
#include "domains/driver/driver_domain.hpp"
#include "domains/fetch/fetch_domain.hpp"
#include "domains/lander/lander_domain.hpp"

namespace dempref {

std::vector<std::string> DomainNames() { return {"driver", "lander", "fetch"}; }

namespace {

std::invalid_argument UnknownDomain(const std::string& name) {
  std::string known;
  for (const auto& n : DomainNames()) known += (known.empty() ? "" : ", ") + n;
  return std::invalid_argument("unknown domain \"" + name + "\" (known: " + known + ")");
}

}  // namespace

std::unique_ptr<Domain> MakeDomain(const std::string& name, const nlohmann::json& options) {
  if (name == "driver") return MakeDriverDomain(options);
  if (name == "lander") return MakeLanderDomain(options);
  if (name == "fetch") return MakeFetchDomain(options);
  throw UnknownDomain(name);
}

Eigen::VectorXd DefaultTrueWeight(const std::string& domain) {
  Eigen::VectorXd w;
  if (domain == "driver") {
    w = Eigen::Vector4d(0.5, -0.2, 0.2, -0.7);
  } else if (domain == "lander") {
    w = Eigen::Vector4d(-0.4, 0.4, -0.2, -0.7);
  } else if (domain == "fetch") {
    w = Eigen::Vector3d(-0.9, -0.3, 0.6);
  } else {
    throw UnknownDomain(domain);
  }
  return w.normalized();
}

}  // namespace dempref
