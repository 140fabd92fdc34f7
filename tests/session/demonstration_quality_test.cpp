#include "session/demonstration_quality.hpp"

#include <gtest/gtest.h>

#include "session/session.hpp"

namespace dempref {
namespace {

TEST(DemonstrationQuality, ADemonstrationOfTheTrueWeightBeatsOneOfItsOpposite) {
  const auto demo_domain = MakeDomain("driver", {{"steps", 50}, {"store_initial_state", false}});
  const Eigen::VectorXd w = DefaultTrueWeight("driver");
  const Trajectory good = SimulateDemonstration(*demo_domain, w);
  const Trajectory bad = SimulateDemonstration(*demo_domain, -w);
  const Trajectory mid = SimulateDemonstration(*demo_domain, Eigen::Vector4d(1, 0, 0, 0));
  SamplerOptions sampler;
  sampler.num_samples = 5000;
  const DemonstrationSelection s = SelectDemonstrations({bad, good, mid}, w, 0.1, sampler);
  EXPECT_EQ(s.best, 1);
  EXPECT_EQ(s.worst, 0);
  EXPECT_EQ(s.median, 2);
  ASSERT_EQ(s.scores.size(), 3u);
  EXPECT_LT(s.scores[0].m, s.scores[1].m);
  EXPECT_LT(s.scores[1].m, s.scores[2].m);
  EXPECT_THROW(SelectDemonstrations({}, w, 0.1, sampler), std::invalid_argument);
  EXPECT_THROW(SelectDemonstrations({good}, Eigen::Vector3d(1, 0, 0), 0.1, sampler),
               std::invalid_argument);
}

}  // namespace
}  // namespace dempref
