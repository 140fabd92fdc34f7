#include "domains/lander/lander_world.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace dempref {
namespace {

using C = LanderConstants;

constexpr std::uint16_t kGroundCategory = 0x0001;
constexpr std::uint16_t kLanderCategory = 0x0010;
constexpr std::uint16_t kLegCategory = 0x0020;

b2Vec2 ToB2(double x, double y) { return b2Vec2(static_cast<float>(x), static_cast<float>(y)); }

}  // namespace

const char* LanderTerminationName(LanderTermination termination) {
  switch (termination) {
    case LanderTermination::kRunning:
      return "running";
    case LanderTermination::kCrashed:
      return "crashed";
    case LanderTermination::kOutOfBounds:
      return "out_of_bounds";
    case LanderTermination::kAsleep:
      return "asleep";
  }
  return "unknown";
}

void LanderWorld::ContactListener::BeginContact(b2Contact* contact) {
  const b2Body* a = contact->GetFixtureA()->GetBody();
  const b2Body* b = contact->GetFixtureB()->GetBody();
  if (a == owner_->lander_ || b == owner_->lander_) owner_->game_over_ = true;
  for (int i = 0; i < 2; ++i) {
    if (a == owner_->legs_[i] || b == owner_->legs_[i]) owner_->leg_contact_[i] = true;
  }
}

void LanderWorld::ContactListener::EndContact(b2Contact* contact) {
  // gym clears the flag when any one of the leg's contacts ends, even if another one persists.
  const b2Body* a = contact->GetFixtureA()->GetBody();
  const b2Body* b = contact->GetFixtureB()->GetBody();
  for (int i = 0; i < 2; ++i) {
    if (a == owner_->legs_[i] || b == owner_->legs_[i]) owner_->leg_contact_[i] = false;
  }
}

LanderWorld::LanderWorld(const LanderScenario& scenario)
    : scenario_(scenario),
      world_(std::make_unique<b2World>(b2Vec2(0.0f, static_cast<float>(C::kGravity)))),
      listener_(this) {
  InitializeBox2dOnce();
  world_->SetContactListener(&listener_);

  // Creation order fixes Box2D's list order and proxy ids, hence the solver order: keep gym's.
  b2BodyDef ground_def;
  ground_ = world_->CreateBody(&ground_def);
  {
    b2EdgeShape bottom;
    bottom.SetTwoSided(ToB2(0.0, 0.0), ToB2(C::kWorldW, 0.0));
    b2FixtureDef def;  // pybox2d's shapes= path: Box2D's default fixture (friction 0.2)
    def.shape = &bottom;
    ground_->CreateFixture(&def);
  }
  for (int i = 0; i + 1 < C::kTerrainChunks; ++i) {
    b2EdgeShape edge;
    edge.SetTwoSided(ToB2(scenario.chunk_x[i], scenario.smooth_y[i]),
                     ToB2(scenario.chunk_x[i + 1], scenario.smooth_y[i + 1]));
    b2FixtureDef def;
    def.shape = &edge;
    def.density = 0.0f;
    def.friction = 0.1f;
    ground_->CreateFixture(&def);
  }

  const double initial_y = C::kViewportH / C::kScale;
  {
    b2BodyDef def;
    def.type = b2_dynamicBody;
    def.position = ToB2(C::kViewportW / C::kScale / 2, initial_y);
    def.angle = 0.0f;
    lander_ = world_->CreateBody(&def);
    std::array<b2Vec2, C::kLanderPolyPx.size()> vertices;
    for (std::size_t k = 0; k < vertices.size(); ++k) {
      vertices[k] = ToB2(C::kLanderPolyPx[k][0] / C::kScale, C::kLanderPolyPx[k][1] / C::kScale);
    }
    b2PolygonShape hull;
    hull.Set(vertices.data(), static_cast<int32>(vertices.size()));
    b2FixtureDef fixture;
    fixture.shape = &hull;
    fixture.density = 5.0f;
    fixture.friction = 0.1f;
    fixture.restitution = 0.0f;
    fixture.filter.categoryBits = kLanderCategory;
    fixture.filter.maskBits = kGroundCategory;
    lander_->CreateFixture(&fixture);
  }
  lander_->ApplyForceToCenter(ToB2(scenario.initial_force_x, scenario.initial_force_y), true);

  for (int n = 0; n < 2; ++n) {
    const int i = n == 0 ? -1 : +1;
    b2BodyDef def;
    def.type = b2_dynamicBody;
    def.position = ToB2(C::kViewportW / C::kScale / 2 - i * C::kLegAwayPx / C::kScale, initial_y);
    def.angle = static_cast<float>(i * 0.05);
    legs_[n] = world_->CreateBody(&def);
    b2PolygonShape box;
    box.SetAsBox(static_cast<float>(C::kLegWPx / C::kScale),
                 static_cast<float>(C::kLegHPx / C::kScale));
    b2FixtureDef fixture;  // friction stays Box2D's default 0.2, as in gym
    fixture.shape = &box;
    fixture.density = 1.0f;
    fixture.restitution = 0.0f;
    fixture.filter.categoryBits = kLegCategory;
    fixture.filter.maskBits = kGroundCategory;
    legs_[n]->CreateFixture(&fixture);

    b2RevoluteJointDef joint;
    joint.bodyA = lander_;
    joint.bodyB = legs_[n];
    joint.localAnchorA = ToB2(0.0, 0.0);
    joint.localAnchorB = ToB2(i * C::kLegAwayPx / C::kScale, C::kLegDownPx / C::kScale);
    joint.enableMotor = true;
    joint.enableLimit = true;
    joint.maxMotorTorque = static_cast<float>(C::kLegSpringTorque);
    joint.motorSpeed = static_cast<float>(+0.3 * i);
    if (i == -1) {
      joint.lowerAngle = static_cast<float>(+0.9 - 0.5);
      joint.upperAngle = static_cast<float>(+0.9);
    } else {
      joint.lowerAngle = static_cast<float>(-0.9);
      joint.upperAngle = static_cast<float>(-0.9 + 0.5);
    }
    world_->CreateJoint(&joint);
  }
  layout_ = Box2dWorldLayout::Of(world_.get());
}

LanderWorld::~LanderWorld() = default;

LanderEngines LanderEngines::FromAction(double main_engine, double side_engine) {
  // gym: np.clip(action, -1, +1).astype(np.float32); NaN never fires an engine.
  const double a0 = static_cast<float>(std::clamp(main_engine, -1.0, 1.0));
  const double a1 = static_cast<float>(std::clamp(side_engine, -1.0, 1.0));
  LanderEngines e;
  if (a0 > 0.0) e.main_power = (std::clamp(a0, 0.0, 1.0) + 1.0) * 0.5;  // 0.5..1
  if (std::abs(a1) > 0.5) {
    e.side_direction = a1 > 0.0 ? 1.0 : -1.0;
    e.side_power = std::clamp(std::abs(a1), 0.5, 1.0);
  }
  return e;
}

void LanderWorld::Step(double main_engine, double side_engine) {
  const std::size_t d = 2 * static_cast<std::size_t>(env_step_);
  if (d + 1 >= scenario_.dispersion.size()) {
    throw std::out_of_range("LanderWorld::Step: the scenario has dispersion for " +
                            std::to_string(scenario_.dispersion.size() / 2) + " env steps only");
  }
  const LanderEngines engines = LanderEngines::FromAction(main_engine, side_engine);
  const double d0 = scenario_.dispersion[d];
  const double d1 = scenario_.dispersion[d + 1];

  const double angle = lander_->GetAngle();
  const double tip_x = std::sin(angle);
  const double tip_y = std::cos(angle);
  const double side_x = -tip_y;
  const double side_y = tip_x;

  if (engines.main_power > 0.0) {
    const double m_power = engines.main_power;
    const double ox = tip_x * (4 / C::kScale + 2 * d0) + side_x * d1;
    const double oy = -tip_y * (4 / C::kScale + 2 * d0) - side_y * d1;
    const b2Vec2 position = lander_->GetPosition();
    const double px = position.x + ox;
    const double py = position.y + oy;
    lander_->ApplyLinearImpulse(
        ToB2(-ox * C::kMainEnginePower * m_power, -oy * C::kMainEnginePower * m_power),
        ToB2(px, py), true);
  }
  if (engines.side_power > 0.0) {
    const double direction = engines.side_direction;
    const double s_power = engines.side_power;
    const double lever = 3 * d1 + direction * C::kSideEngineAwayPx / C::kScale;
    const double ox = tip_x * d0 + side_x * lever;
    const double oy = -tip_y * d0 - side_y * lever;
    const b2Vec2 position = lander_->GetPosition();
    const double px = position.x + ox - tip_x * 17 / C::kScale;
    const double py = position.y + oy + tip_y * C::kSideEngineHeightPx / C::kScale;
    lander_->ApplyLinearImpulse(
        ToB2(-ox * C::kSideEnginePower * s_power, -oy * C::kSideEnginePower * s_power),
        ToB2(px, py), true);
  }

  world_->Step(static_cast<float>(1.0 / C::kFps), C::kVelocityIterations, C::kPositionIterations);
  ++env_step_;
}

void LanderWorld::Observe(double* observation) const {
  const b2Vec2 position = lander_->GetPosition();
  const b2Vec2 velocity = lander_->GetLinearVelocity();
  const double half_w = C::kViewportW / C::kScale / 2;
  const double half_h = C::kViewportH / C::kScale / 2;
  const double values[kObservationSize] = {
      (position.x - half_w) / half_w,
      (position.y - (scenario_.helipad_y + C::kLegDownPx / C::kScale)) / half_h,
      velocity.x * half_w / C::kFps,
      velocity.y * half_h / C::kFps,
      lander_->GetAngle(),
      20.0 * lander_->GetAngularVelocity() / C::kFps,
      leg_contact_[0] ? 1.0 : 0.0,
      leg_contact_[1] ? 1.0 : 0.0};
  for (int i = 0; i < kObservationSize; ++i) observation[i] = static_cast<float>(values[i]);
}

LanderTermination LanderWorld::Termination() const {
  const double half_w = C::kViewportW / C::kScale / 2;
  const double x = (lander_->GetPosition().x - half_w) / half_w;
  if (game_over_) return LanderTermination::kCrashed;
  if (std::abs(x) >= 1.0) return LanderTermination::kOutOfBounds;
  if (!lander_->IsAwake()) return LanderTermination::kAsleep;
  return LanderTermination::kRunning;
}

void LanderWorld::Capture(LanderWorldSnapshot* snapshot) const {
  CaptureWorld(layout_, &snapshot->box2d);
  snapshot->env_step = env_step_;
  snapshot->game_over = game_over_;
  snapshot->leg_contact = leg_contact_;
}

void LanderWorld::Restore(const LanderWorldSnapshot& snapshot) {
  RestoreWorld(snapshot.box2d, layout_);
  env_step_ = snapshot.env_step;
  game_over_ = snapshot.game_over;
  leg_contact_ = snapshot.leg_contact;
}

}  // namespace dempref
