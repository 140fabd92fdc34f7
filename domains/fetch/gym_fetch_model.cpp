#include "domains/fetch/gym_fetch_model.hpp"

#include <cstdio>
#include <fstream>
#include <regex>
#include <sstream>
#include <stdexcept>

namespace dempref {
namespace {

std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::invalid_argument("gym Fetch model: cannot read \"" + path + "\"");
  std::ostringstream out;
  out << in.rdbuf();
  return out.str();
}

// Replaces the first match of `pattern` in `text`; throws naming `what` if there is none.
std::string ReplaceOnce(const std::string& text, const std::string& pattern,
                        const std::string& replacement, const std::string& what) {
  const std::regex re(pattern);
  std::smatch match;
  if (!std::regex_search(text, match, re)) {
    throw std::invalid_argument("gym Fetch model: reach.xml has no " + what + " to patch");
  }
  return match.prefix().str() + replacement + match.suffix().str();
}

std::string BoxBody(const char* name, const FetchBox& box) {
  char text[400];
  std::snprintf(text, sizeof(text),
                "<body name=\"%s\" pos=\"%.17g %.17g %.17g\"><geom type=\"box\" mass=\"2000\" "
                "size=\"%.17g %.17g %.17g\"/></body>\n",
                name, box.center[0], box.center[1], box.center[2], box.half_size[0],
                box.half_size[1], box.half_size[2]);
  return text;
}

}  // namespace

bool GymFetchAssetsPresent(const std::string& assets_dir) {
  for (const char* file : {"/fetch/reach.xml", "/fetch/shared.xml", "/fetch/robot.xml",
                           "/stls/fetch/gripper_link.stl"}) {
    if (!std::ifstream(assets_dir + file).good()) return false;
  }
  return true;
}

MjModelPtr LoadGymFetchModel(const std::string& assets_dir, const FetchScene* scene) {
  const std::string fetch_dir = assets_dir + "/fetch";
  std::string reach = ReadText(fetch_dir + "/reach.xml");
  reach = ReplaceOnce(reach, "meshdir=\"[^\"]*\"", "meshdir=\"" + assets_dir + "/stls/fetch\"",
                      "meshdir");
  reach = ReplaceOnce(reach, "texturedir=\"[^\"]*\"", "texturedir=\"" + assets_dir + "/textures\"",
                      "texturedir");
  reach = ReplaceOnce(reach, "<compiler ", "<compiler autolimits=\"true\" ", "<compiler> element");
  if (scene != nullptr) {
    reach = ReplaceOnce(reach, "timestep=\"[^\"]*\"", "timestep=\"0.0005\"", "timestep");
    reach = ReplaceOnce(reach, "<body[^>]*name=\"table0\"[^>]*>[\\s\\S]*?</body>",
                        BoxBody("table", scene->table) + BoxBody("obstacle", scene->obstacle) +
                            BoxBody("goal", scene->goal),
                        "table0 body");
  }
  MjModelPtr model = LoadMjcfFromMemory({{"reach.xml", reach},
                                         {"shared.xml", ReadText(fetch_dir + "/shared.xml")},
                                         {"robot.xml", ReadText(fetch_dir + "/robot.xml")}},
                                        "gym Fetch model in \"" + assets_dir + "\"");
  // gym's reset_mocap_welds: the compiler sets each weld's relative pose from qpos0 (mocap at the
  // origin), gym overwrites it with the identity so the mocap frame is the gripper's target frame.
  // MuJoCo 2.2's weld data is anchor (3), relative pose (3 + 4), torque scale (1).
  for (int e = 0; e < model->neq; ++e) {
    if (model->eq_type[e] != mjEQ_WELD) continue;
    mjtNum* data = model->eq_data + mjNEQDATA * e;
    const mjtNum identity[7] = {0, 0, 0, 1, 0, 0, 0};
    for (int k = 0; k < 7; ++k) data[3 + k] = identity[k];
  }
  return model;
}

}  // namespace dempref
