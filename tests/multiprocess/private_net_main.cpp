// The main() of the service tests that run on one simulated host: re-executes the test program
// inside a private network namespace of its own (scripts/netns/private-net.sh), then runs it.

#include <gtest/gtest.h>

#include "service_fixture.hpp"

int main(int argc, char** argv) {
  dempref::testing::ReexecInNamespace(argc, argv,
                                      dempref::testing::kSource + "/scripts/netns/private-net.sh",
                                      "DEMPREF_SERVICE_TEST_REEXECED");
  ::testing::InitGoogleTest(&argc, argv);
  return RUN_ALL_TESTS();
}
