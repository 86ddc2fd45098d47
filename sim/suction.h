// The suction tool's physics: vacuum pull, seal, hold and break.
//
// MuJoCo's adhesion alone cannot hold a heavy parcel under a small cup: the contacts on one edge
// of the pad separate as soon as the parcel tilts and the adhesion force, distributed over the
// remaining contacts on the hinge line, has no moment left (measured: a 2 kg box peels off a
// 35 mm pad at 29 deg of tilt). So the tool works as a real vacuum cup does:
//   - vacuum on: the adhesion actuator pulls what the pad touches onto the pad, once the pad
//     touches one parcel with >= 3 contacts (air flows in past an open lip: a pull on the
//     contacts of one edge flipped a light disc off the table);
//   - seal: when the pad lies flat on one parcel face (>= 3 contacts, normals within 15 deg of the
//     cup axis, within 1 mm), a weld between cup and parcel holds it rigidly at the sealed pose;
//   - hold: once sealed the adhesion pull is off and the weld alone holds the parcel: the pad's
//     contacts are off too, so the weld carries the load and not the squeeze of a pad pressed into
//     the face (with them on, the push of a guarded touch read as a pull-off of 16-30 N and broke
//     the seal of a 60 g parcel as the lift began);
//   - break: if the weld has to carry more than the cup can for 3 steps in a row: a pull-off
//     (tension along the cup axis) or shear above vacuum x area, or a moment above what is left
//     of that force (vacuum x area - tension) times the cup radius (peeling about the rim).
//     Pushing the parcel onto the pad (compression) is carried by the rim and breaks nothing,
//     nor does a moment while pressed (a real cup's lip conforms to a slightly tilted face);
//   - after a break the cup must leave the parcel before it can seal on it again (a real cup
//     that lost its seal under load has let go);
//   - vacuum off: release.
// sealed() is what a vacuum switch on a real cup reports; it is the tool's own signal.
#pragma once

#include <string>
#include <vector>

#include "sim/world.h"

namespace twinpick::sim {

// The name of the weld (an equality, off until the cup seals) between the suction cup and the
// parcel of that index, as the scene builder writes it.
std::string suction_weld_name(int parcel);

// The parcel (index) whose suction weld is on in `world`: what a cup holds, read from the
// simulation's state (for the evaluator, which may know what the tool's own signal does not
// say: which parcel). -1 when none is, or the robot has no suction tool.
int sealed_parcel(const World& world);

class SuctionTool {
 public:
  // Throws std::invalid_argument if the world's robot has no suction tool.
  explicit SuctionTool(World& world);

  void set_vacuum(bool on) { vacuum_ = on; }
  bool vacuum() const { return vacuum_; }
  // Call once before every mj_step.
  void update();
  bool sealed() const { return held_ >= 0; }
  int held_parcel() const { return held_; }             // parcel index, -1 when none
  int seal_breaks() const { return breaks_; }           // seals lost under load since construction
  double capacity_force() const { return max_force_; }  // N
  double capacity_moment() const { return max_moment_; }  // N m

 private:
  void seal(int parcel);
  void release();

  World& world_;
  int actuator_ = -1;
  int pad_geom_ = -1;
  int cup_body_ = -1;
  std::vector<int> welds_;  // equality id per parcel
  bool vacuum_ = false;
  int held_ = -1;
  int overload_steps_ = 0;
  int breaks_ = 0;
  int broken_from_ = -1;  // parcel whose seal broke; no re-seal until the pad leaves it
  double max_force_ = 0.0;
  double max_moment_ = 0.0;
  int pad_contype_ = 0;
  int pad_conaffinity_ = 0;
};

}  // namespace twinpick::sim
