#pragma once
// Exact early-outs in front of MuJoCo 2.2's capsule-box and box-box narrow phase.
//
// Why: MuJoCo 2.2 passes a geom pair to the narrow phase when the geoms' bounding spheres overlap.
// The table (a 0.3 x 0.706 x 0.3 box) and the obstacle have spheres of radius 0.82 and 0.52 m, so
// almost every arm link is narrow-phased against them at every physics step, and those calls find
// nothing: on random Fetch rollouts they were about a quarter of the rollout time.
//
// What: a separating-axis test on the box's face axes (and, for two boxes, on both boxes' face
// axes). A pair that is separated by more than the contact margin along such an axis has no point
// within the margin, so MuJoCo's function would return no contact; the test returns 0 without
// calling it. Every other pair goes to MuJoCo's function unchanged, so simulations are bit for bit
// the same with and without the early-outs (tests/domains/fetch/collision_prefilter_test.cpp).
//
// How: MuJoCo's collision table mjCOLLISIONFUNC is a process-wide array exported by libmujoco; the
// early-outs wrap two of its entries. Installing is once per process, before the first model loads
// (the loaders in mujoco_support.hpp do it), because rewriting the table while another thread
// simulates would be a data race.

namespace dempref {

// Wraps the capsule-box and box-box entries of MuJoCo's collision table (once per process).
void InstallCollisionPrefilters();

// Switches the early-outs off (false) or on again (true) and returns the previous setting. For
// tests and benchmarks that compare both; call it only while no thread is simulating.
bool SetCollisionPrefiltersEnabled(bool enabled);

}  // namespace dempref
