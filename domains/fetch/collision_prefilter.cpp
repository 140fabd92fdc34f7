#include "domains/fetch/collision_prefilter.hpp"

#include <mujoco/mujoco.h>

#include <atomic>
#include <cmath>
#include <mutex>

// Declared in MuJoCo's engine_collision_driver.h (not an installed header); libmujoco 2.2 exports
// it as data: the narrow-phase function for each (type1 <= type2) pair of geom types, or null.
extern "C" {
MJAPI extern mjfCollision mjCOLLISIONFUNC[mjNGEOMTYPES][mjNGEOMTYPES];
}

namespace dempref {
namespace {

mjfCollision g_capsule_box = nullptr;  // MuJoCo's own functions, called for pairs not ruled out
mjfCollision g_box_box = nullptr;
std::atomic<bool> g_enabled{true};

// Component `axis` of world vector v in the frame whose rotation (row-major, columns = axes) is r.
inline mjtNum AlongAxis(const mjtNum* r, int axis, const mjtNum* v) {
  return v[0] * r[axis] + v[1] * r[3 + axis] + v[2] * r[6 + axis];
}

// True when the interval [center - extent, center + extent] misses [-half, half].
inline bool Separated(mjtNum center, mjtNum extent, mjtNum half) {
  return center - extent > half || center + extent < -half;
}

// Capsule g1 (radius size[0], half-length size[1] along its local z) against box g2: the capsule's
// extent along each box axis is |z·axis| half-length + radius.
int CapsuleBox(const mjModel* m, const mjData* d, mjContact* con, int g1, int g2, mjtNum margin) {
  if (g_enabled.load(std::memory_order_relaxed)) {
    const mjtNum* capsule_mat = d->geom_xmat + 9 * g1;
    const mjtNum* box_mat = d->geom_xmat + 9 * g2;
    const mjtNum* half = m->geom_size + 3 * g2;
    const mjtNum capsule_z[3] = {capsule_mat[2], capsule_mat[5], capsule_mat[8]};
    mjtNum offset[3];
    mju_sub3(offset, d->geom_xpos + 3 * g1, d->geom_xpos + 3 * g2);
    const mjtNum reach = m->geom_size[3 * g1] + margin, half_length = m->geom_size[3 * g1 + 1];
    for (int k = 0; k < 3; ++k) {
      const mjtNum extent = std::fabs(AlongAxis(box_mat, k, capsule_z)) * half_length + reach;
      if (Separated(AlongAxis(box_mat, k, offset), extent, half[k])) return 0;
    }
  }
  return g_capsule_box(m, d, con, g1, g2, margin);
}

// True when box `b` lies more than `margin` outside box `a` along one of a's face axes.
bool SeparatedOnFacesOf(const mjModel* m, const mjData* d, int a, int b, mjtNum margin) {
  const mjtNum* a_mat = d->geom_xmat + 9 * a;
  const mjtNum* b_mat = d->geom_xmat + 9 * b;
  const mjtNum* a_half = m->geom_size + 3 * a;
  const mjtNum* b_half = m->geom_size + 3 * b;
  mjtNum offset[3];
  mju_sub3(offset, d->geom_xpos + 3 * b, d->geom_xpos + 3 * a);
  for (int k = 0; k < 3; ++k) {
    mjtNum extent = margin;
    for (int j = 0; j < 3; ++j) {
      const mjtNum b_axis[3] = {b_mat[j], b_mat[3 + j], b_mat[6 + j]};
      extent += b_half[j] * std::fabs(AlongAxis(a_mat, k, b_axis));
    }
    if (Separated(AlongAxis(a_mat, k, offset), extent, a_half[k])) return true;
  }
  return false;
}

int BoxBox(const mjModel* m, const mjData* d, mjContact* con, int g1, int g2, mjtNum margin) {
  if (g_enabled.load(std::memory_order_relaxed) &&
      (SeparatedOnFacesOf(m, d, g1, g2, margin) || SeparatedOnFacesOf(m, d, g2, g1, margin))) {
    return 0;
  }
  return g_box_box(m, d, con, g1, g2, margin);
}

}  // namespace

void InstallCollisionPrefilters() {
  static std::once_flag once;
  std::call_once(once, [] {
    // Wrap only what is there; a MuJoCo without these entries keeps its table as it is.
    if (mjCOLLISIONFUNC[mjGEOM_CAPSULE][mjGEOM_BOX] != nullptr) {
      g_capsule_box = mjCOLLISIONFUNC[mjGEOM_CAPSULE][mjGEOM_BOX];
      mjCOLLISIONFUNC[mjGEOM_CAPSULE][mjGEOM_BOX] = CapsuleBox;
    }
    if (mjCOLLISIONFUNC[mjGEOM_BOX][mjGEOM_BOX] != nullptr) {
      g_box_box = mjCOLLISIONFUNC[mjGEOM_BOX][mjGEOM_BOX];
      mjCOLLISIONFUNC[mjGEOM_BOX][mjGEOM_BOX] = BoxBox;
    }
  });
}

bool SetCollisionPrefiltersEnabled(bool enabled) { return g_enabled.exchange(enabled); }

}  // namespace dempref
