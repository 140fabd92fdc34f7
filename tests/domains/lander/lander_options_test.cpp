#include <gtest/gtest.h>

#include <string>

#include "domains/lander/lander_domain.hpp"

namespace dempref {
namespace {

using nlohmann::json;

// Expects LanderOptionsFromJson(options) to throw std::invalid_argument mentioning `needle`.
void ExpectRejected(const json& options, const std::string& needle) {
  try {
    LanderOptionsFromJson(options);
    ADD_FAILURE() << "accepted " << options.dump();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos)
        << options.dump() << " -> " << e.what();
  }
}

TEST(LanderOptionsTest, DefaultsAreTheReferenceSetup) {
  const LanderOptions o;
  EXPECT_EQ(o.seed, 77u);
  EXPECT_EQ(o.chunks, 10);
  EXPECT_EQ(o.steps, 150);
  EXPECT_FALSE(o.reproduce_velocity_mask_bug);
  EXPECT_EQ(o.jacobian_threads, 1);
  EXPECT_EQ(o.fd_scheme, LanderOptions::FdScheme::kCentral);
  EXPECT_DOUBLE_EQ(o.fd_step, 1e-3);
  EXPECT_EQ(o.jacobian_restart, LanderOptions::JacobianRestart::kSnapshot);
  std::string why = "untouched";
  EXPECT_TRUE(o.IsValid(&why));
  EXPECT_TRUE(o.IsValid(nullptr));
}

TEST(LanderOptionsTest, EmptyAndNullJsonGiveDefaults) {
  EXPECT_EQ(LanderOptionsToJson(LanderOptionsFromJson(json::object())),
            LanderOptionsToJson(LanderOptions{}));
  EXPECT_EQ(LanderOptionsToJson(LanderOptionsFromJson(json())),
            LanderOptionsToJson(LanderOptions{}));
}

TEST(LanderOptionsTest, OptionsRoundTripThroughTheFactory) {
  const json custom = {{"seed", 12345},         {"chunks", 5},
                       {"steps", 100},          {"reproduce_velocity_mask_bug", true},
                       {"jacobian_threads", 3}, {"fd_scheme", "forward"},
                       {"fd_step", 0.004},      {"jacobian_restart", "replay"}};
  const std::unique_ptr<Domain> domain = MakeLanderDomain(custom);
  EXPECT_EQ(domain->Options(), custom);
  EXPECT_EQ(MakeLanderDomain(domain->Options())->Options(), custom);
  EXPECT_EQ(domain->ControlDim(), 10);

  const std::unique_ptr<Domain> defaults = MakeLanderDomain(json::object());
  EXPECT_EQ(MakeLanderDomain(defaults->Options())->Options(), defaults->Options());
  EXPECT_EQ(defaults->Options().size(), 8u);
  EXPECT_EQ(defaults->DemonstrationOptions(), defaults->Options());
}

TEST(LanderOptionsTest, LargeSeedsRoundTrip) {
  const json o = {{"seed", 18446744073709551615ull}};
  EXPECT_EQ(LanderOptionsFromJson(o).seed, 18446744073709551615ull);
  EXPECT_EQ(MakeLanderDomain(o)->Options()["seed"].get<std::uint64_t>(), 18446744073709551615ull);
}

TEST(LanderOptionsTest, UnknownKeyIsNamedWithTheValidKeys) {
  ExpectRejected({{"chunk", 10}},
                 "lander_options: unknown key \"chunk\", did you mean \"chunks\"?");
  ExpectRejected(
      {{"seed", 77}, {"horizon", 150}},
      "unknown key \"horizon\" (valid keys: seed, chunks, steps, reproduce_velocity_mask_bug, "
      "jacobian_threads, fd_scheme, fd_step, jacobian_restart)");
}

TEST(LanderOptionsTest, BadValuesNameTheirKeyAndTheValueAsWritten) {
  ExpectRejected({{"seed", -1}},
                 "lander_options.seed must be an integer in [0, 18446744073709551615], got -1");
  ExpectRejected({{"seed", 1.5}}, "lander_options.seed");
  ExpectRejected({{"seed", "77"}}, "got \"77\"");
  ExpectRejected({{"chunks", 0}}, "lander_options.chunks must be an integer in [1, 1000], got 0");
  ExpectRejected({{"chunks", 2.5}}, "lander_options.chunks");
  ExpectRejected({{"chunks", 4294967296ll}}, "got 4294967296");  // not narrowed to 0
  ExpectRejected({{"steps", 0}}, "lander_options.steps");
  ExpectRejected({{"steps", 1010}, {"chunks", 10}}, "lander_options.steps");
  ExpectRejected({{"steps", 151}}, "lander_options: steps (151) must be a multiple of chunks (10)");
  ExpectRejected({{"reproduce_velocity_mask_bug", 1}},
                 "lander_options.reproduce_velocity_mask_bug must be true or false, got 1");
  ExpectRejected({{"jacobian_threads", 0}}, "lander_options.jacobian_threads");
  ExpectRejected({{"jacobian_threads", "two"}}, "lander_options.jacobian_threads");
  ExpectRejected({{"fd_step", 0.0}},
                 "lander_options.fd_step must be a number in (0, 0.5], got 0.0");
  ExpectRejected({{"fd_step", -1e-3}}, "got -0.001");
  ExpectRejected({{"fd_step", 0.75}}, "lander_options.fd_step");
  ExpectRejected({{"fd_step", "small"}}, "lander_options.fd_step");
  ExpectRejected(
      {{"fd_scheme", "sideways"}},
      "lander_options.fd_scheme must be one of \"central\", \"forward\", got \"sideways\"");
  ExpectRejected({{"fd_scheme", 2}}, "lander_options.fd_scheme");
  ExpectRejected({{"jacobian_restart", "rebuild"}}, "lander_options.jacobian_restart");
  ExpectRejected(json::array({1, 2}), "lander_options must be a JSON object, got [1,2]");
}

TEST(LanderOptionsTest, AnIntegerMayBeWrittenAsAWholeFloat) {
  EXPECT_EQ(LanderOptionsFromJson({{"steps", 100.0}, {"chunks", 1e1}}).steps, 100);
}

TEST(LanderOptionsTest, IsValidExplainsAndTheConstructorRefuses) {
  LanderOptions o;
  o.steps = 145;  // not a multiple of the 10 chunks
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_EQ(why, "steps (145) must be a multiple of chunks (10)");
  EXPECT_FALSE(o.IsValid(nullptr));
  EXPECT_THROW(LanderDomain{o}, std::invalid_argument);
}

}  // namespace
}  // namespace dempref
