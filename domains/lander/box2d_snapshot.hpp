#pragma once
// Exact snapshots of a Box2D 2.4.1 world, restored into another world that the same code built
// (same bodies, fixtures and joints, created in the same order). Box2D has no world copy; stepping
// depends on state its API cannot set (joint warm-start impulses, sleep timers, contact manifolds
// and their order, the broad-phase tree), so the snapshot reads and writes those members directly.
// After RestoreWorld the target world steps bit-for-bit like the source would have;
// lander_domain_test checks this.
//
// Limits: revolute joints only; a snapshot must be taken between steps (not inside a callback).

#include <box2d/box2d.h>

#include <cstdint>
#include <vector>

namespace dempref {

// Stable handles to a world's objects in creation-determined order (world lists are newest first).
struct Box2dWorldLayout {
  b2World* world = nullptr;
  std::vector<b2Body*> bodies;           // world body list order
  std::vector<b2Fixture*> fixtures;      // per body, its fixture list order
  std::vector<b2FixtureProxy*> proxies;  // per fixture, its broad-phase proxies
  std::vector<b2RevoluteJoint*> joints;  // world joint list order

  // Throws std::invalid_argument if the world has a joint that is not revolute or is locked.
  static Box2dWorldLayout Of(b2World* world);
};

// Everything that carries over from one Box2D step to the next.
struct Box2dSnapshot {
  struct Body {
    std::uint16_t flags = 0;
    b2Transform xf;
    b2Sweep sweep;
    b2Vec2 linear_velocity;
    float angular_velocity = 0.0f;
    b2Vec2 force;
    float torque = 0.0f;
    float sleep_time = 0.0f;
  };
  struct RevoluteJoint {
    b2Vec2 impulse;
    float motor_impulse = 0.0f;
    float lower_impulse = 0.0f;
    float upper_impulse = 0.0f;
  };
  struct Contact {
    int proxy_a = -1;  // index into Box2dWorldLayout::proxies
    int proxy_b = -1;
    std::uint32_t flags = 0;
    b2Manifold manifold;
    std::int32_t toi_count = 0;
    float toi = 0.0f;
    float friction = 0.0f;
    float restitution = 0.0f;
    float restitution_threshold = 0.0f;
    float tangent_speed = 0.0f;
  };

  float inv_dt0 = 0.0f;
  bool new_contacts = false;
  bool step_complete = true;
  std::vector<Body> bodies;
  std::vector<RevoluteJoint> joints;
  std::vector<b2AABB> proxy_aabbs;
  std::vector<std::int32_t> proxy_ids;
  std::vector<Contact> contacts;  // world contact list order
  // Broad-phase dynamic tree, node for node; node_proxy[i] is the proxy index of a leaf, else -1.
  std::int32_t proxy_count = 0;
  std::int32_t tree_root = 0;
  std::int32_t tree_node_count = 0;
  std::int32_t tree_free_list = 0;
  std::int32_t tree_insertion_count = 0;
  std::vector<b2TreeNode> tree_nodes;
  std::vector<int> node_proxy;
};

// Copies the world's state into `snapshot` (reusing its storage). Throws std::logic_error if the
// world is mid-step or has broad-phase moves pending (a snapshot is taken after Step()).
void CaptureWorld(const Box2dWorldLayout& layout, Box2dSnapshot* snapshot);

// Makes `layout`'s world continue exactly as the captured one. Throws std::invalid_argument if the
// world's structure differs from the captured one. No contact listener callbacks fire.
void RestoreWorld(const Box2dSnapshot& snapshot, const Box2dWorldLayout& layout);

// Box2D fills its contact-type table lazily on the first contact, unsynchronised; call this (it is
// idempotent and thread-safe) before worlds step on several threads. Also checks that the loaded
// library is 2.4.1 (std::runtime_error otherwise). Box2D's profiling counters (b2_gjkCalls,
// b2_toi*) stay unsynchronised globals that concurrent worlds race on; Box2D never reads them while
// simulating, so results are unaffected, but ThreadSanitizer will report them.
void InitializeBox2dOnce();

}  // namespace dempref
