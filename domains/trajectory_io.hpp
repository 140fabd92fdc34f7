#pragma once
// Trajectories and demonstrations as JSON files, so a demonstration recorded once (by a person or a
// simulated one) can be used later. Errors name the file and the field that was wrong.

#include <string>
#include <vector>

#include "domains/domain.hpp"

namespace dempref {

nlohmann::json TrajectoryToJson(const Trajectory& trajectory);
// The keys a trajectory may have: TrajectoryToJson's, plus "feature_names" and "viewer" (what
// `dempref evaluate` and the coordinator's display add; read back, they are ignored).
extern const std::vector<std::string> kTrajectoryKeys;
// `where` prefixes error messages (a file name, "demonstrations[2]"). An unknown key is an error
// that names it and lists the valid ones.
Trajectory TrajectoryFromJson(const nlohmann::json& json, const std::string& where);

// Checks sizes against the domain (scenario, controls, features) and that every number is finite.
// Throws std::invalid_argument naming `where` and the field.
void ValidateTrajectory(const Domain& domain, const Trajectory& trajectory,
                        const std::string& where);

// A demonstrations file: {"domain": name, "domain_options": {...}, "demonstrations":
// [trajectory...]}.
struct DemonstrationSet {
  std::string domain;
  nlohmann::json domain_options;
  std::vector<Trajectory> demonstrations;
};
void SaveDemonstrations(const std::string& path, const DemonstrationSet& set);
DemonstrationSet LoadDemonstrations(const std::string& path);
// The same from parsed JSON; `where` (the file name) prefixes error messages.
DemonstrationSet DemonstrationsFromJson(const nlohmann::json& json, const std::string& where);

// Reads a whole JSON file; throws std::runtime_error naming the path on I/O or parse errors.
nlohmann::json ReadJsonFile(const std::string& path);
// Writes atomically (temporary file then rename), so a crash never leaves half a file.
void WriteJsonFile(const std::string& path, const nlohmann::json& json);

// Eigen <-> JSON helpers for the wire and file formats.
nlohmann::json VectorToJson(const Eigen::VectorXd& v);
nlohmann::json MatrixToJson(const Eigen::MatrixXd& m);  // array of rows
// Throw std::invalid_argument naming `where` when the value is not an array of finite numbers.
Eigen::VectorXd VectorFromJson(const nlohmann::json& json, const std::string& where);
Eigen::MatrixXd MatrixFromJson(const nlohmann::json& json, const std::string& where);

}  // namespace dempref
