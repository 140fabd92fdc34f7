#pragma once
// Loads gym's original Fetch Reach model (robot.xml, shared.xml and reach.xml with STL meshes) from
// a local copy of gym's robotics assets, for comparison tests and benchmarks only: the project
// never ships those files. The XML is patched in memory so MuJoCo 2.2 compiles it: autolimits on
// and absolute mesh/texture directories; optionally the DemPref changes (0.5 ms timestep, the stock
// table replaced by the DemPref table, obstacle and goal).
//
// Mocap welds get the identity relative pose, as gym's reset_mocap_welds sets at env setup (the
// compiler would derive it from qpos0). Names keep gym's "robot0:" prefix. The mobile base still
// has its three slide joints: gym's FetchReach sets them to (0.4049, 0.48, 0) at setup, which
// kGymBaseSlides gives.

#include <array>
#include <string>

#include "domains/fetch/fetch_simulator.hpp"
#include "domains/fetch/mujoco_support.hpp"

namespace dempref {

// gym FetchReach's initial qpos of robot0:slide0..2.
inline constexpr std::array<double, 3> kGymBaseSlides = {0.4049, 0.48, 0.0};

// True when `assets_dir` holds fetch/reach.xml, fetch/shared.xml, fetch/robot.xml and stls/fetch.
bool GymFetchAssetsPresent(const std::string& assets_dir);

// Loads gym's Fetch Reach from `assets_dir` (laid out as gym's robotics/assets). With `scene`, the
// DemPref timestep and that scene's boxes replace gym's table; without it the model is gym's as is.
// Throws std::invalid_argument naming the file on missing files or unexpected content.
MjModelPtr LoadGymFetchModel(const std::string& assets_dir, const FetchScene* scene);

}  // namespace dempref
