#include "domains/lander/box2d_snapshot.hpp"

#include <cstring>
#include <mutex>
#include <stdexcept>
#include <string>

namespace dempref {
namespace {

// Box2D keeps the state we must copy in private members. Access checks do not apply to the names in
// an explicit instantiation ([temp.explicit]), so Grant<> hands out member pointers without
// touching the library or its headers. Each Tag names one member; Member(Tag{}) returns its
// pointer.
template <typename Tag, typename Tag::Type kMember>
struct Grant {
  friend typename Tag::Type Member(Tag) { return kMember; }
};

#define DEMPREF_B2_MEMBER(TagName, Class, MemberType, member) \
  struct TagName {                                            \
    using Type = MemberType Class::*;                         \
    friend Type Member(TagName);                              \
  };                                                          \
  template struct Grant<TagName, &Class::member>

DEMPREF_B2_MEMBER(WorldInvDt0, b2World, float, m_inv_dt0);
DEMPREF_B2_MEMBER(WorldNewContacts, b2World, bool, m_newContacts);
DEMPREF_B2_MEMBER(WorldStepComplete, b2World, bool, m_stepComplete);

DEMPREF_B2_MEMBER(BodyFlags, b2Body, uint16, m_flags);
DEMPREF_B2_MEMBER(BodyXf, b2Body, b2Transform, m_xf);
DEMPREF_B2_MEMBER(BodySweep, b2Body, b2Sweep, m_sweep);
DEMPREF_B2_MEMBER(BodyLinearVelocity, b2Body, b2Vec2, m_linearVelocity);
DEMPREF_B2_MEMBER(BodyAngularVelocity, b2Body, float, m_angularVelocity);
DEMPREF_B2_MEMBER(BodyForce, b2Body, b2Vec2, m_force);
DEMPREF_B2_MEMBER(BodyTorque, b2Body, float, m_torque);
DEMPREF_B2_MEMBER(BodySleepTime, b2Body, float, m_sleepTime);

DEMPREF_B2_MEMBER(FixtureProxies, b2Fixture, b2FixtureProxy*, m_proxies);
DEMPREF_B2_MEMBER(FixtureProxyCount, b2Fixture, int32, m_proxyCount);

DEMPREF_B2_MEMBER(RevoluteImpulse, b2RevoluteJoint, b2Vec2, m_impulse);
DEMPREF_B2_MEMBER(RevoluteMotorImpulse, b2RevoluteJoint, float, m_motorImpulse);
DEMPREF_B2_MEMBER(RevoluteLowerImpulse, b2RevoluteJoint, float, m_lowerImpulse);
DEMPREF_B2_MEMBER(RevoluteUpperImpulse, b2RevoluteJoint, float, m_upperImpulse);

DEMPREF_B2_MEMBER(ContactFlags, b2Contact, uint32, m_flags);
DEMPREF_B2_MEMBER(ContactToiCount, b2Contact, int32, m_toiCount);
DEMPREF_B2_MEMBER(ContactToi, b2Contact, float, m_toi);

DEMPREF_B2_MEMBER(BroadPhaseTree, b2BroadPhase, b2DynamicTree, m_tree);
DEMPREF_B2_MEMBER(BroadPhaseProxyCount, b2BroadPhase, int32, m_proxyCount);
DEMPREF_B2_MEMBER(BroadPhaseMoveCount, b2BroadPhase, int32, m_moveCount);

DEMPREF_B2_MEMBER(TreeRoot, b2DynamicTree, int32, m_root);
DEMPREF_B2_MEMBER(TreeNodes, b2DynamicTree, b2TreeNode*, m_nodes);
DEMPREF_B2_MEMBER(TreeNodeCount, b2DynamicTree, int32, m_nodeCount);
DEMPREF_B2_MEMBER(TreeNodeCapacity, b2DynamicTree, int32, m_nodeCapacity);
DEMPREF_B2_MEMBER(TreeFreeList, b2DynamicTree, int32, m_freeList);
DEMPREF_B2_MEMBER(TreeInsertionCount, b2DynamicTree, int32, m_insertionCount);

#undef DEMPREF_B2_MEMBER

// The world's contact manager is only exposed const; the world itself is not const, so this is
// sound.
b2ContactManager& ContactManager(b2World* world) {
  return const_cast<b2ContactManager&>(world->GetContactManager());
}

int ProxyIndex(const Box2dWorldLayout& layout, const b2Fixture* fixture, int child) {
  int index = 0;
  for (const b2Fixture* f : layout.fixtures) {
    const int count = f->*Member(FixtureProxyCount{});
    if (f == fixture) {
      if (child < 0 || child >= count) break;
      return index + child;
    }
    index += count;
  }
  throw std::logic_error("Box2D snapshot: a contact refers to a fixture outside the layout");
}

int LeafProxyIndex(const Box2dWorldLayout& layout, const void* user_data) {
  for (std::size_t i = 0; i < layout.proxies.size(); ++i) {
    if (layout.proxies[i] == user_data) return static_cast<int>(i);
  }
  throw std::logic_error("Box2D snapshot: a broad-phase leaf belongs to no fixture of the layout");
}

void RequireSameStructure(const Box2dSnapshot& snapshot, const Box2dWorldLayout& layout) {
  auto mismatch = [](const std::string& what, std::size_t captured, std::size_t target) {
    return std::invalid_argument("RestoreWorld: the target world has " + std::to_string(target) +
                                 " " + what + ", the snapshot " + std::to_string(captured));
  };
  if (snapshot.bodies.size() != layout.bodies.size()) {
    throw mismatch("bodies", snapshot.bodies.size(), layout.bodies.size());
  }
  if (snapshot.joints.size() != layout.joints.size()) {
    throw mismatch("revolute joints", snapshot.joints.size(), layout.joints.size());
  }
  if (snapshot.proxy_ids.size() != layout.proxies.size()) {
    throw mismatch("broad-phase proxies", snapshot.proxy_ids.size(), layout.proxies.size());
  }
  for (std::size_t i = 0; i < layout.proxies.size(); ++i) {
    if (layout.proxies[i]->proxyId != snapshot.proxy_ids[i]) {
      throw std::invalid_argument("RestoreWorld: proxy " + std::to_string(i) +
                                  " has another broad-phase id; the worlds were built differently");
    }
  }
}

}  // namespace

Box2dWorldLayout Box2dWorldLayout::Of(b2World* world) {
  if (world == nullptr) throw std::invalid_argument("Box2dWorldLayout::Of: null world");
  if (world->IsLocked()) throw std::invalid_argument("Box2dWorldLayout::Of: the world is mid-step");
  Box2dWorldLayout layout;
  layout.world = world;
  for (b2Body* body = world->GetBodyList(); body != nullptr; body = body->GetNext()) {
    layout.bodies.push_back(body);
    for (b2Fixture* fixture = body->GetFixtureList(); fixture != nullptr;
         fixture = fixture->GetNext()) {
      layout.fixtures.push_back(fixture);
      b2FixtureProxy* proxies = fixture->*Member(FixtureProxies{});
      const int count = fixture->*Member(FixtureProxyCount{});
      for (int i = 0; i < count; ++i) layout.proxies.push_back(proxies + i);
    }
  }
  for (b2Joint* joint = world->GetJointList(); joint != nullptr; joint = joint->GetNext()) {
    if (joint->GetType() != e_revoluteJoint) {
      throw std::invalid_argument("Box2dWorldLayout::Of: only revolute joints can be snapshotted");
    }
    layout.joints.push_back(static_cast<b2RevoluteJoint*>(joint));
  }
  return layout;
}

void CaptureWorld(const Box2dWorldLayout& layout, Box2dSnapshot* snapshot) {
  b2World* world = layout.world;
  if (world->IsLocked()) throw std::logic_error("CaptureWorld: the world is mid-step");
  b2ContactManager& manager = ContactManager(world);
  b2BroadPhase& broad_phase = manager.m_broadPhase;
  if (broad_phase.*Member(BroadPhaseMoveCount{}) != 0) {
    // Pending moves are only possible before the first Step() or after teleporting a body.
    throw std::logic_error(
        "CaptureWorld: broad-phase moves are pending; capture right after Step()");
  }
  Box2dSnapshot& s = *snapshot;
  s.inv_dt0 = world->*Member(WorldInvDt0{});
  s.new_contacts = world->*Member(WorldNewContacts{});
  s.step_complete = world->*Member(WorldStepComplete{});

  s.bodies.resize(layout.bodies.size());
  for (std::size_t i = 0; i < layout.bodies.size(); ++i) {
    const b2Body* b = layout.bodies[i];
    Box2dSnapshot::Body& out = s.bodies[i];
    out.flags = b->*Member(BodyFlags{});
    out.xf = b->*Member(BodyXf{});
    out.sweep = b->*Member(BodySweep{});
    out.linear_velocity = b->*Member(BodyLinearVelocity{});
    out.angular_velocity = b->*Member(BodyAngularVelocity{});
    out.force = b->*Member(BodyForce{});
    out.torque = b->*Member(BodyTorque{});
    out.sleep_time = b->*Member(BodySleepTime{});
  }
  s.joints.resize(layout.joints.size());
  for (std::size_t i = 0; i < layout.joints.size(); ++i) {
    const b2RevoluteJoint* j = layout.joints[i];
    s.joints[i] = {j->*Member(RevoluteImpulse{}), j->*Member(RevoluteMotorImpulse{}),
                   j->*Member(RevoluteLowerImpulse{}), j->*Member(RevoluteUpperImpulse{})};
  }
  s.proxy_aabbs.resize(layout.proxies.size());
  s.proxy_ids.resize(layout.proxies.size());
  for (std::size_t i = 0; i < layout.proxies.size(); ++i) {
    s.proxy_aabbs[i] = layout.proxies[i]->aabb;
    s.proxy_ids[i] = layout.proxies[i]->proxyId;
  }

  s.contacts.clear();
  for (b2Contact* c = manager.m_contactList; c != nullptr; c = c->GetNext()) {
    Box2dSnapshot::Contact out;
    out.proxy_a = ProxyIndex(layout, c->GetFixtureA(), c->GetChildIndexA());
    out.proxy_b = ProxyIndex(layout, c->GetFixtureB(), c->GetChildIndexB());
    out.flags = c->*Member(ContactFlags{});
    out.manifold = *c->GetManifold();
    out.toi_count = c->*Member(ContactToiCount{});
    out.toi = c->*Member(ContactToi{});
    out.friction = c->GetFriction();
    out.restitution = c->GetRestitution();
    out.restitution_threshold = c->GetRestitutionThreshold();
    out.tangent_speed = c->GetTangentSpeed();
    s.contacts.push_back(out);
  }

  const b2DynamicTree& tree = broad_phase.*Member(BroadPhaseTree{});
  s.proxy_count = broad_phase.*Member(BroadPhaseProxyCount{});
  s.tree_root = tree.*Member(TreeRoot{});
  s.tree_node_count = tree.*Member(TreeNodeCount{});
  s.tree_free_list = tree.*Member(TreeFreeList{});
  s.tree_insertion_count = tree.*Member(TreeInsertionCount{});
  const int capacity = tree.*Member(TreeNodeCapacity{});
  const b2TreeNode* nodes = tree.*Member(TreeNodes{});
  s.tree_nodes.assign(nodes, nodes + capacity);
  s.node_proxy.assign(capacity, -1);
  for (int i = 0; i < capacity; ++i) {
    // Leaves have height 0 and a fixture proxy as user data; free nodes have height -1.
    if (nodes[i].height == 0) s.node_proxy[i] = LeafProxyIndex(layout, nodes[i].userData);
  }
}

void RestoreWorld(const Box2dSnapshot& s, const Box2dWorldLayout& layout) {
  b2World* world = layout.world;
  if (world->IsLocked()) throw std::logic_error("RestoreWorld: the world is mid-step");
  RequireSameStructure(s, layout);
  b2ContactManager& manager = ContactManager(world);
  b2BroadPhase& broad_phase = manager.m_broadPhase;

  // The user's listener must not hear about the contacts we tear down and rebuild.
  b2ContactListener* listener = manager.m_contactListener;
  manager.m_contactListener = nullptr;
  while (manager.m_contactList != nullptr) manager.Destroy(manager.m_contactList);

  b2DynamicTree& tree = broad_phase.*Member(BroadPhaseTree{});
  const int capacity = static_cast<int>(s.tree_nodes.size());
  b2TreeNode*& nodes = tree.*Member(TreeNodes{});
  if (tree.*Member(TreeNodeCapacity{}) != capacity) {
    // Same allocator the tree uses when it grows, so its destructor frees this block correctly.
    b2Free(nodes);
    nodes = static_cast<b2TreeNode*>(b2Alloc(capacity * static_cast<int32>(sizeof(b2TreeNode))));
    tree.*Member(TreeNodeCapacity{}) = capacity;
  }
  std::memcpy(static_cast<void*>(nodes), s.tree_nodes.data(), capacity * sizeof(b2TreeNode));
  for (int i = 0; i < capacity; ++i) {
    nodes[i].userData = s.node_proxy[i] >= 0 ? layout.proxies[s.node_proxy[i]] : nullptr;
  }
  tree.*Member(TreeRoot{}) = s.tree_root;
  tree.*Member(TreeNodeCount{}) = s.tree_node_count;
  tree.*Member(TreeFreeList{}) = s.tree_free_list;
  tree.*Member(TreeInsertionCount{}) = s.tree_insertion_count;
  broad_phase.*Member(BroadPhaseProxyCount{}) = s.proxy_count;
  broad_phase.*Member(BroadPhaseMoveCount{}) = 0;
  for (std::size_t i = 0; i < layout.proxies.size(); ++i)
    layout.proxies[i]->aabb = s.proxy_aabbs[i];

  // AddPair prepends, so creating the contacts oldest first rebuilds the world list and every
  // body's contact list in the captured order (the solver visits contacts in that order).
  for (auto it = s.contacts.rbegin(); it != s.contacts.rend(); ++it) {
    b2FixtureProxy* proxy_a = layout.proxies[it->proxy_a];
    b2FixtureProxy* proxy_b = layout.proxies[it->proxy_b];
    b2Contact* before = manager.m_contactList;
    manager.AddPair(proxy_a, proxy_b);
    b2Contact* c = manager.m_contactList;
    if (c == before || c->GetFixtureA() != proxy_a->fixture ||
        c->GetFixtureB() != proxy_b->fixture || c->GetChildIndexA() != proxy_a->childIndex ||
        c->GetChildIndexB() != proxy_b->childIndex) {
      manager.m_contactListener = listener;
      throw std::logic_error("RestoreWorld: Box2D did not recreate a captured contact as it was");
    }
    c->*Member(ContactFlags{}) = it->flags;
    *c->GetManifold() = it->manifold;
    c->*Member(ContactToiCount{}) = it->toi_count;
    c->*Member(ContactToi{}) = it->toi;
    c->SetFriction(it->friction);
    c->SetRestitution(it->restitution);
    c->SetRestitutionThreshold(it->restitution_threshold);
    c->SetTangentSpeed(it->tangent_speed);
  }

  // Bodies last: AddPair wakes bodies, which would reset their sleep timers.
  for (std::size_t i = 0; i < layout.bodies.size(); ++i) {
    b2Body* b = layout.bodies[i];
    const Box2dSnapshot::Body& in = s.bodies[i];
    b->*Member(BodyFlags{}) = in.flags;
    b->*Member(BodyXf{}) = in.xf;
    b->*Member(BodySweep{}) = in.sweep;
    b->*Member(BodyLinearVelocity{}) = in.linear_velocity;
    b->*Member(BodyAngularVelocity{}) = in.angular_velocity;
    b->*Member(BodyForce{}) = in.force;
    b->*Member(BodyTorque{}) = in.torque;
    b->*Member(BodySleepTime{}) = in.sleep_time;
  }
  for (std::size_t i = 0; i < layout.joints.size(); ++i) {
    b2RevoluteJoint* j = layout.joints[i];
    j->*Member(RevoluteImpulse{}) = s.joints[i].impulse;
    j->*Member(RevoluteMotorImpulse{}) = s.joints[i].motor_impulse;
    j->*Member(RevoluteLowerImpulse{}) = s.joints[i].lower_impulse;
    j->*Member(RevoluteUpperImpulse{}) = s.joints[i].upper_impulse;
  }
  world->*Member(WorldInvDt0{}) = s.inv_dt0;
  world->*Member(WorldNewContacts{}) = s.new_contacts;
  world->*Member(WorldStepComplete{}) = s.step_complete;
  manager.m_contactListener = listener;
}

void InitializeBox2dOnce() {
  static std::once_flag once;
  std::call_once(once, [] {
    // The member pointers above are compiled against the 2.4.1 headers (restitution thresholds are
    // new in 2.4.1); another library would lay its objects out differently. 2.4.1 itself still
    // reports 2.4.0: upstream did not bump b2_version for that release.
    if (b2_version.major != 2 || b2_version.minor != 4 || b2_version.revision > 1) {
      throw std::runtime_error("Box2D snapshots need Box2D 2.4.1, the loaded library reports " +
                               std::to_string(b2_version.major) + "." +
                               std::to_string(b2_version.minor) + "." +
                               std::to_string(b2_version.revision));
    }
    // One contact between every shape pair we use (edge-polygon) fills b2Contact's registry;
    // the registry is global and filled for all types at once.
    b2World world(b2Vec2(0.0f, -10.0f));
    b2BodyDef ground_def;
    b2Body* ground = world.CreateBody(&ground_def);
    b2EdgeShape edge;
    edge.SetTwoSided(b2Vec2(-1.0f, 0.0f), b2Vec2(1.0f, 0.0f));
    ground->CreateFixture(&edge, 0.0f);
    b2BodyDef box_def;
    box_def.type = b2_dynamicBody;
    box_def.position.Set(0.0f, 0.05f);
    b2Body* box = world.CreateBody(&box_def);
    b2PolygonShape shape;
    shape.SetAsBox(0.1f, 0.1f);
    box->CreateFixture(&shape, 1.0f);
    world.Step(0.02f, 1, 1);
    if (world.GetContactCount() == 0)
      throw std::logic_error("InitializeBox2dOnce: no contact was made");
  });
}

}  // namespace dempref
