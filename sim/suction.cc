#include "sim/suction.h"

#include <algorithm>
#include <limits>

#include <cmath>
#include <stdexcept>
#include <string>

namespace twinpick::sim {

namespace {

constexpr double kSealDistance = 0.001;  // m
constexpr double kSealCosine = 0.9659;   // cos(15 deg)
constexpr int kSealContacts = 3;
// s an overload must last before the seal breaks: air leaks in past the lip over time, not at
// once. At the instant of sealing on a parcel pressed onto the table, the weld reads 10-40 ms of
// peel moment (heavy_parcels: 4.4-6.9 N m against a 3.6 N m limit, gone once the parcel is free of
// the table); at 3 steps (6 ms) half of those seals broke before the lift
constexpr double kOverloadTime = 0.05;

}  // namespace

std::string suction_weld_name(int parcel) { return "suction_" + std::to_string(parcel); }

int sealed_parcel(const World& world) {
  const mjModel* m = world.model();
  for (const ParcelSpec& p : world.spec().parcels) {
    const int eq = mj_name2id(m, mjOBJ_EQUALITY, suction_weld_name(p.index).c_str());
    if (eq >= 0 && m->eq_active[eq]) return p.index;
  }
  return -1;
}

SuctionTool::SuctionTool(World& world) : world_(world) {
  const mjModel* m = world.model();
  actuator_ = mj_name2id(m, mjOBJ_ACTUATOR, "suction");
  pad_geom_ = mj_name2id(m, mjOBJ_GEOM, "suction_pad");
  cup_body_ = mj_name2id(m, mjOBJ_BODY, "suction_cup");
  if (actuator_ < 0 || pad_geom_ < 0 || cup_body_ < 0) {
    throw std::invalid_argument("the robot has no suction tool (robot.tool is not suction)");
  }
  pad_contype_ = m->geom_contype[pad_geom_];
  pad_conaffinity_ = m->geom_conaffinity[pad_geom_];
  for (const ParcelSpec& p : world.spec().parcels) {
    const int eq = mj_name2id(m, mjOBJ_EQUALITY, suction_weld_name(p.index).c_str());
    if (eq < 0) throw std::logic_error("scene lacks the suction weld of parcel " + p.id);
    welds_.push_back(eq);
  }
  max_force_ = world.spec().robot.suction_force;
  const double radius = std::sqrt(max_force_ / (world.spec().robot.suction_vacuum_pa * M_PI));
  max_moment_ = max_force_ * radius;  // peeling about the rim
}

void SuctionTool::seal(int parcel) {
  mjModel* m = world_.model();
  const int eq = welds_[parcel];
  // weld data: anchor (3), pose of body2 in body1 (pos 3, quat 4), torque scale
  const Eigen::Isometry3d X_CP =
      world_.X_WB(cup_body_).inverse() * world_.X_WB(world_.parcel_body(parcel));
  const Eigen::Quaterniond q(X_CP.linear());
  mjtNum* data = m->eq_data + eq * mjNEQDATA;
  for (int k = 0; k < 3; ++k) data[k] = 0.0;
  for (int k = 0; k < 3; ++k) data[3 + k] = X_CP.translation()[k];
  data[6] = q.w();
  data[7] = q.x();
  data[8] = q.y();
  data[9] = q.z();
  m->eq_active[eq] = 1;
  m->geom_contype[pad_geom_] = 0;
  m->geom_conaffinity[pad_geom_] = 0;
  held_ = parcel;
  overload_steps_ = 0;
}

void SuctionTool::release() {
  mjModel* m = world_.model();
  if (held_ >= 0) m->eq_active[welds_[held_]] = 0;
  m->geom_contype[pad_geom_] = pad_contype_;
  m->geom_conaffinity[pad_geom_] = pad_conaffinity_;
  held_ = -1;
  overload_steps_ = 0;
}

void SuctionTool::update() {
  mjModel* m = world_.model();
  mjData* d = world_.data();
  // the adhesion pull brings the face onto the pad once the lip touches it all round; once
  // sealed the weld holds the parcel alone (with the pull on, the weld would carry the pull as a
  // compression on top of the load)
  d->ctrl[actuator_] = 0.0;
  if (!vacuum_) {
    release();
    broken_from_ = -1;
    return;
  }
  if (held_ >= 0) {
    // the weld's constraint rows: 3 force, 3 moment
    double t2 = 0.0;
    int row = 0;
    Eigen::Vector3d f_rows = Eigen::Vector3d::Zero();
    for (int i = 0; i < d->nefc; ++i) {
      if (d->efc_type[i] != mjCNSTR_EQUALITY || d->efc_id[i] != welds_[held_]) continue;
      if (row < 3) f_rows[row] = d->efc_force[i];
      if (row >= 3) t2 += d->efc_force[i] * d->efc_force[i];
      ++row;
    }
    // a cup fails in tension (pull-off beyond vacuum x area) and by peeling (a moment beyond
    // what the rest of the vacuum force holds at the rim); pushing the parcel onto the pad
    // (compression) is carried by the rim and breaks nothing
    const Eigen::Vector3d axis = world_.X_WB(cup_body_).linear().col(2);
    const double tension = f_rows.dot(axis);  // > 0: the weld pulls the parcel toward the cup
    const double shear = (f_rows - tension * axis).norm();
    const double moment = std::sqrt(t2);
    // pressed onto the face, the compliant lip conforms and the rim carries any moment
    const double peel_limit = tension <= 0.0 ? std::numeric_limits<double>::infinity()
                                             : std::max(0.0, max_force_ - tension) * (max_moment_ / max_force_);
    const bool overloaded = tension > max_force_ || shear > max_force_ || moment > peel_limit;
    overload_steps_ = overloaded ? overload_steps_ + 1 : 0;
    if (overload_steps_ >= std::max(1, static_cast<int>(std::lround(kOverloadTime / m->opt.timestep)))) {
      broken_from_ = held_;
      release();
      ++breaks_;
    }
    return;
  }
  // seal on the parcel the pad lies flat on
  const Eigen::Vector3d axis = world_.X_WB(cup_body_).linear().col(2);
  std::vector<int> flat(welds_.size(), 0), lip(welds_.size(), 0);
  for (int i = 0; i < d->ncon; ++i) {
    const mjContact& c = d->contact[i];
    int other = -1;
    if (c.geom1 == pad_geom_) other = c.geom2;
    if (c.geom2 == pad_geom_) other = c.geom1;
    if (other < 0) continue;
    const int parcel = world_.parcel_of_body(m->geom_bodyid[other]);
    if (parcel < 0) continue;
    ++lip[parcel];
    if (c.dist > kSealDistance) continue;
    const Eigen::Vector3d n(c.frame[0], c.frame[1], c.frame[2]);
    if (std::abs(n.dot(axis)) >= kSealCosine) ++flat[parcel];
  }
  // no pull before the lip touches the face all round: air flows in past an open lip (a pull on
  // the contacts along one edge alone flipped a light disc off the table)
  for (int n : lip)
    if (n >= kSealContacts) d->ctrl[actuator_] = 1.0;
  if (broken_from_ >= 0 && lip[broken_from_] == 0) broken_from_ = -1;
  for (std::size_t p = 0; p < flat.size(); ++p) {
    if (static_cast<int>(p) == broken_from_) continue;
    // (the pad meets a cylinder on its core, a box: sim/scene.cc)
    if (flat[p] >= kSealContacts) {
      seal(static_cast<int>(p));
      return;
    }
  }
}

}  // namespace twinpick::sim
