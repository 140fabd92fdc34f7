#include "domains/trajectory_io.hpp"

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "common/json_option.hpp"

namespace dempref {
namespace {

std::invalid_argument Bad(const std::string& where, const std::string& what) {
  return std::invalid_argument(where + ": " + what);
}

const nlohmann::json& Field(const nlohmann::json& json, const char* key, const std::string& where) {
  if (!json.is_object()) throw Bad(where, "expected a JSON object");
  auto it = json.find(key);
  if (it == json.end()) throw Bad(where, std::string("missing field \"") + key + "\"");
  return *it;
}

void CheckSize(const std::string& where, const char* field, Eigen::Index got, int want) {
  if (got != want) {
    throw Bad(where, std::string(field) + " has " + std::to_string(got) +
                         " values, the domain needs " + std::to_string(want));
  }
}

}  // namespace

const std::vector<std::string> kTrajectoryKeys = {"domain",   "scenario",      "controls", "states",
                                                  "features", "feature_names", "viewer"};

nlohmann::json VectorToJson(const Eigen::VectorXd& v) {
  return nlohmann::json(std::vector<double>(v.data(), v.data() + v.size()));
}

nlohmann::json MatrixToJson(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) rows.push_back(VectorToJson(m.row(r).transpose()));
  return rows;
}

Eigen::VectorXd VectorFromJson(const nlohmann::json& json, const std::string& where) {
  if (!json.is_array()) throw Bad(where, "expected an array of numbers");
  Eigen::VectorXd v(static_cast<Eigen::Index>(json.size()));
  for (size_t i = 0; i < json.size(); ++i) {
    if (!json[i].is_number()) throw Bad(where + "[" + std::to_string(i) + "]", "not a number");
    v[static_cast<Eigen::Index>(i)] = json[i].get<double>();
    if (!std::isfinite(v[static_cast<Eigen::Index>(i)])) {
      throw Bad(where + "[" + std::to_string(i) + "]", "not finite");
    }
  }
  return v;
}

Eigen::MatrixXd MatrixFromJson(const nlohmann::json& json, const std::string& where) {
  if (!json.is_array()) throw Bad(where, "expected an array of rows");
  if (json.empty()) return Eigen::MatrixXd(0, 0);
  Eigen::MatrixXd m;
  for (size_t r = 0; r < json.size(); ++r) {
    Eigen::VectorXd row = VectorFromJson(json[r], where + "[" + std::to_string(r) + "]");
    if (r == 0) m.resize(static_cast<Eigen::Index>(json.size()), row.size());
    if (row.size() != m.cols()) {
      throw Bad(where + "[" + std::to_string(r) + "]", "row has " + std::to_string(row.size()) +
                                                           " values, row 0 has " +
                                                           std::to_string(m.cols()));
    }
    m.row(static_cast<Eigen::Index>(r)) = row.transpose();
  }
  return m;
}

nlohmann::json TrajectoryToJson(const Trajectory& t) {
  return {{"domain", t.domain},
          {"scenario", VectorToJson(t.scenario)},
          {"controls", VectorToJson(t.controls)},
          {"states", MatrixToJson(t.states)},
          {"features", VectorToJson(t.features)}};
}

Trajectory TrajectoryFromJson(const nlohmann::json& json, const std::string& where) {
  Trajectory t;
  const auto& domain = Field(json, "domain", where);
  CheckKnownKeys(json, where, kTrajectoryKeys);
  if (!domain.is_string()) throw Bad(where + ".domain", "expected a string");
  t.domain = domain.get<std::string>();
  t.scenario = json.contains("scenario") ? VectorFromJson(json["scenario"], where + ".scenario")
                                         : Eigen::VectorXd();
  t.controls = VectorFromJson(Field(json, "controls", where), where + ".controls");
  t.states = json.contains("states") ? MatrixFromJson(json["states"], where + ".states")
                                     : Eigen::MatrixXd();
  t.features = json.contains("features") ? VectorFromJson(json["features"], where + ".features")
                                         : Eigen::VectorXd();
  return t;
}

void ValidateTrajectory(const Domain& domain, const Trajectory& t, const std::string& where) {
  if (t.domain != domain.Name()) {
    throw Bad(where,
              "trajectory is for domain \"" + t.domain + "\", expected \"" + domain.Name() + "\"");
  }
  CheckSize(where, "scenario", t.scenario.size(), domain.ScenarioDim());
  CheckSize(where, "controls", t.controls.size(), domain.ControlDim());
  CheckSize(where, "features", t.features.size(), domain.FeatureDim());
  if (t.states.size() > 0 && t.states.cols() != domain.StateDim()) {
    throw Bad(where, "states have " + std::to_string(t.states.cols()) +
                         " columns, the domain has " + std::to_string(domain.StateDim()));
  }
  if (!t.scenario.allFinite() || !t.controls.allFinite() || !t.features.allFinite() ||
      !t.states.allFinite()) {
    throw Bad(where, "contains a value that is not finite");
  }
}

nlohmann::json ReadJsonFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open for reading");
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::runtime_error(path + ": invalid JSON: " + e.what());
  }
}

void WriteJsonFile(const std::string& path, const nlohmann::json& json) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::trunc);
    if (!out) throw std::runtime_error(tmp + ": cannot open for writing");
    out << json.dump(1) << "\n";
    out.flush();
    if (!out) throw std::runtime_error(tmp + ": write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    throw std::runtime_error(path + ": cannot rename " + tmp + " into place");
  }
}

void SaveDemonstrations(const std::string& path, const DemonstrationSet& set) {
  nlohmann::json demos = nlohmann::json::array();
  for (const auto& d : set.demonstrations) demos.push_back(TrajectoryToJson(d));
  WriteJsonFile(path, {{"domain", set.domain},
                       {"domain_options", set.domain_options.is_null() ? nlohmann::json::object()
                                                                       : set.domain_options},
                       {"demonstrations", demos}});
}

DemonstrationSet LoadDemonstrations(const std::string& path) {
  return DemonstrationsFromJson(ReadJsonFile(path), path);
}

DemonstrationSet DemonstrationsFromJson(const nlohmann::json& json, const std::string& path) {
  DemonstrationSet set;
  const auto& domain = Field(json, "domain", path);
  CheckKnownKeys(json, path, {"domain", "domain_options", "demonstrations"});
  if (!domain.is_string()) throw Bad(path + ".domain", "expected a string");
  set.domain = domain.get<std::string>();
  set.domain_options = json.value("domain_options", nlohmann::json::object());
  const auto& demos = Field(json, "demonstrations", path);
  if (!demos.is_array()) throw Bad(path + ".demonstrations", "expected an array");
  for (size_t i = 0; i < demos.size(); ++i) {
    set.demonstrations.push_back(
        TrajectoryFromJson(demos[i], path + ".demonstrations[" + std::to_string(i) + "]"));
  }
  return set;
}

}  // namespace dempref
