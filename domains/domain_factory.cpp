#include <stdexcept>

#include "domains/domain.hpp"
#include "domains/driver/driver_domain.hpp"
#include "domains/fetch/fetch_domain.hpp"
#include "domains/lander/lander_domain.hpp"

namespace dempref {

std::vector<std::string> DomainNames() { return {"driver", "lander", "fetch"}; }

std::unique_ptr<Domain> MakeDomain(const std::string& name, const nlohmann::json& options) {
  if (name == "driver") return MakeDriverDomain(options);
  if (name == "lander") return MakeLanderDomain(options);
  if (name == "fetch") return MakeFetchDomain(options);
  std::string known;
  for (const auto& n : DomainNames()) known += (known.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown domain \"" + name + "\" (known: " + known + ")");
}

}  // namespace dempref
