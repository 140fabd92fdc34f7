#include "domains/fetch/mujoco_support.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>

#include "scoped_temp_file.hpp"

namespace dempref {
namespace {

const char* const kPendulum =
    "<mujoco><worldbody><body pos=\"0 0 1\"><joint type=\"hinge\" axis=\"0 1 0\"/>"
    "<geom type=\"capsule\" fromto=\"0 0 0 0 0 -0.5\" size=\"0.05\"/></body></worldbody></mujoco>";

using testing::ScopedTempFile;

TEST(MujocoSupport, LoadsModelsFromMemoryIncludingIncludedFiles) {
  const MjModelPtr model = LoadMjcfFromMemory(
      {{"top.xml", "<mujoco><worldbody><include file=\"part.xml\"/></worldbody></mujoco>"},
       {"part.xml", "<mujoco><body name=\"b\"><joint/><geom size=\"0.1\"/></body></mujoco>"}},
      "test model");
  ASSERT_NE(model, nullptr);
  EXPECT_GE(mj_name2id(model.get(), mjOBJ_BODY, "b"), 0);
}

TEST(MujocoSupport, CompileErrorsAreExceptionsWithMujocosMessage) {
  // MuJoCo 2.2 rejects a range without limited unless autolimits is on.
  const std::string bad =
      "<mujoco><worldbody><body><joint range=\"0 1\"/><geom "
      "size=\"0.1\"/></body></worldbody></mujoco>";
  try {
    LoadMjcfFromMemory({{"bad.xml", bad}}, "my model");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("my model"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("autolimits"), std::string::npos) << e.what();
  }
  EXPECT_THROW(LoadMjcfFromMemory({{"x.xml", "<mujoco><worldbody>"}}, "truncated"),
               std::invalid_argument);
  // The process is fine afterwards.
  EXPECT_NE(LoadMjcfFromMemory({{"ok.xml", kPendulum}}, "ok"), nullptr);
}

TEST(MujocoSupport, FileErrorsNameThePath) {
  try {
    LoadMjcfFromFile("/nonexistent/dir/model.xml");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/model.xml"), std::string::npos)
        << e.what();
  }
  const ScopedTempFile garbage("garbage.xml", "this is not XML <<<");
  try {
    LoadMjcfFromFile(garbage.path());
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(garbage.path()), std::string::npos) << e.what();
  }
  const ScopedTempFile good("pendulum.xml", kPendulum);
  EXPECT_NE(LoadMjcfFromFile(good.path()), nullptr);
}

TEST(MujocoSupport, FatalEngineErrorsBecomeExceptionsThroughMujocosCFrames) {
  MjModelPtr model = LoadMjcfFromMemory({{"p.xml", kPendulum}}, "pendulum");
  // A data stack too small for one step: mj_stackAlloc calls mju_error deep inside mj_step, whose
  // default handler would exit the process.
  model->nstack = 10;
  MjDataPtr data = MakeMjData(*model);
  for (int attempt = 0; attempt < 3; ++attempt) {
    try {
      mj_step(model.get(), data.get());
      FAIL() << "mj_step did not fail";
    } catch (const MujocoError& e) {
      EXPECT_NE(std::string(e.what()).find("MuJoCo error"), std::string::npos) << e.what();
    }
    mj_resetData(model.get(), data.get());
  }
  // Another model still simulates normally afterwards.
  const MjModelPtr fine = LoadMjcfFromMemory({{"p.xml", kPendulum}}, "pendulum");
  MjDataPtr fine_data = MakeMjData(*fine);
  fine_data->qpos[0] = 0.5;
  for (int i = 0; i < 100; ++i) mj_step(fine.get(), fine_data.get());
  EXPECT_TRUE(std::isfinite(fine_data->qpos[0]));
  EXPECT_NE(fine_data->qpos[0], 0.5);
}

TEST(MujocoSupport, WarningsAreRecordedNotPrinted) {
  const MjModelPtr model = LoadMjcfFromMemory({{"p.xml", kPendulum}}, "pendulum");
  MjDataPtr data = MakeMjData(*model);
  data->qvel[0] = std::nan("");
  mj_step(model.get(), data.get());
  EXPECT_EQ(data->warning[mjWARN_BADQVEL].number, 1);
  EXPECT_NE(LastMujocoWarning().find("QVEL"), std::string::npos) << LastMujocoWarning();
}

}  // namespace
}  // namespace dempref
