#include "domains/fetch/collision_prefilter.hpp"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <vector>

#include "domains/fetch/fetch_simulator.hpp"
#include "domains/fetch/mujoco_support.hpp"

extern "C" {
MJAPI extern mjfCollision mjCOLLISIONFUNC[mjNGEOMTYPES][mjNGEOMTYPES];
}

namespace dempref {
namespace {

// Restores the early-outs whatever a test did.
class PrefilterTest : public ::testing::Test {
 protected:
  void SetUp() override { InstallCollisionPrefilters(); }
  void TearDown() override { SetCollisionPrefiltersEnabled(true); }
};

// Two free bodies: a capsule and a box, then two boxes of other proportions.
constexpr const char* kShapesXml = R"(
<mujoco>
  <worldbody>
    <body name="a"><freejoint/><geom name="capsule" type="capsule" size="0.05 0.2"/></body>
    <body name="b"><freejoint/><geom name="box" type="box" size="0.3 0.1 0.05"/></body>
    <body name="c"><freejoint/><geom name="slab" type="box" size="0.02 0.4 0.25"/></body>
  </worldbody>
</mujoco>)";

// Random poses around the origin, close enough that about half the pairs touch.
void RandomPoses(const mjModel* m, mjData* d, std::mt19937* rng) {
  std::uniform_real_distribution<double> position(-0.45, 0.45), unit(-1.0, 1.0);
  for (int body = 0; body < 3; ++body) {
    double* q = d->qpos + 7 * body;
    for (int k = 0; k < 3; ++k) q[k] = position(*rng);
    for (int k = 3; k < 7; ++k) q[k] = unit(*rng);
    mju_normalize4(q + 3);
  }
  mj_kinematics(m, d);
}

// The contacts MuJoCo's table function finds for (g1, g2) with the early-outs on or off.
std::vector<mjContact> Collide(const mjModel* m, mjData* d, int g1, int g2, double margin,
                               bool prefilter) {
  SetCollisionPrefiltersEnabled(prefilter);
  std::vector<mjContact> contacts(mjMAXCONPAIR);
  const mjfCollision f = mjCOLLISIONFUNC[m->geom_type[g1]][m->geom_type[g2]];
  const int n = f(m, d, contacts.data(), g1, g2, margin);
  contacts.resize(static_cast<size_t>(n));
  return contacts;
}

TEST_F(PrefilterTest, NeverDropsAContactMujocoWouldFind) {
  MjModelPtr model = LoadMjcfFromMemory({{"shapes.xml", kShapesXml}}, "test shapes");
  MjDataPtr data = MakeMjData(*model);
  const int capsule = mj_name2id(model.get(), mjOBJ_GEOM, "capsule");
  const int box = mj_name2id(model.get(), mjOBJ_GEOM, "box");
  const int slab = mj_name2id(model.get(), mjOBJ_GEOM, "slab");
  std::mt19937 rng(7);
  int touching = 0, pairs = 0;
  for (int trial = 0; trial < 4000; ++trial) {
    RandomPoses(model.get(), data.get(), &rng);
    for (double margin : {0.0, 0.001, 0.05}) {
      for (auto [g1, g2] : {std::pair{capsule, box}, {capsule, slab}, {box, slab}, {slab, box}}) {
        const std::vector<mjContact> plain =
            Collide(model.get(), data.get(), g1, g2, margin, false);
        const std::vector<mjContact> filtered =
            Collide(model.get(), data.get(), g1, g2, margin, true);
        ASSERT_EQ(plain.size(), filtered.size()) << "trial " << trial << " margin " << margin;
        for (size_t i = 0; i < plain.size(); ++i) {
          ASSERT_EQ(0, std::memcmp(&plain[i], &filtered[i], sizeof(mjContact)));
        }
        touching += plain.empty() ? 0 : 1;
        ++pairs;
      }
    }
  }
  // The poses must exercise both outcomes, or the comparison proves little.
  EXPECT_GT(touching, pairs / 10);
  EXPECT_LT(touching, pairs * 9 / 10);
}

// Random 7-vector actions per control step: the arm sweeps through the table and the obstacle.
std::vector<double> FlailingActions(int steps, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<double> a(7 * static_cast<size_t>(steps));
  for (double& x : a) x = u(rng);
  return a;
}

TEST_F(PrefilterTest, FetchRolloutsAreBitIdenticalWithAndWithout) {
  const FetchSimulator sim = FetchSimulator::Embedded(FetchTrainScene(), 0.38);
  MjDataPtr data = sim.MakeData();
  long contacts = 0;
  for (unsigned seed = 1; seed <= 6; ++seed) {
    const std::vector<double> actions = FlailingActions(150, seed);
    std::vector<double> runs[2];
    for (bool prefilter : {false, true}) {
      SetCollisionPrefiltersEnabled(prefilter);
      sim.Reset(data.get());
      std::vector<double>& out = runs[prefilter ? 1 : 0];
      for (int t = 0; t < 150; ++t) {
        sim.Step(data.get(), actions.data() + 7 * t);
        out.insert(out.end(), data->qpos, data->qpos + sim.model().nq);
        out.insert(out.end(), data->qvel, data->qvel + sim.model().nv);
        if (!prefilter) contacts += data->ncon;
      }
    }
    EXPECT_EQ(runs[0], runs[1]) << "seed " << seed;
  }
  EXPECT_GT(contacts, 0) << "no rollout touched anything: the comparison proves little";
}

}  // namespace
}  // namespace dempref
