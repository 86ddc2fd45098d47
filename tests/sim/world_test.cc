// World's step guard against MuJoCo 2.2.2's phantom box-box contacts (mujoco issue 3476): two
// parcels of the default cell, as they touched at a corner at t = 15.294 s of its seed-1
// episode, get a second contact 17 cm deep from the box-box collider.
#include <catch2/catch.hpp>
#include <cmath>
#include <string>
#include <vector>

#include "sim/world.h"

namespace twinpick::sim {
namespace {

// the two boxes, free, no gravity (the poses are the episode's, to the last bit)
const char* kTwoBoxes = R"(<mujoco><option timestep="0.002" gravity="0 0 0"/><worldbody>
  <body name="a"><freejoint/><geom name="a" type="box" density="200" solref="0.004 1"
    size="0.069283262197083195 0.065874829441574551 0.033937015299672232"/></body>
  <body name="b"><freejoint/><geom name="b" type="box" density="200" solref="0.004 1"
    size="0.080694663653264567 0.059866662694515238 0.048554235228072076"/></body>
  </worldbody></mujoco>)";

void place(const mjModel* m, mjData* d) {
  const double pa[3] = {0.75573574577099623, 0.093603508188538034, 0.18321597503860013};
  const double Ra[9] = {-0.3329931072886903,  0.93810686122048126, -0.095242361527214076,
                        -0.77976819356601523, -0.21717317245966988, 0.58719449713582705,
                        0.5301671008286134,   0.26979868438311594, 0.80382306206286702};
  const double pb[3] = {0.67472275145550997, -0.051163811769831015, 0.18973169844197565};
  const double Rb[9] = {-0.87490357347975989, 0.41679696288298623, -0.2466252802205508,
                        -0.29326279129171778, -0.050688148215455975, 0.95468719844474637,
                        0.38540974605753936,  0.90758525955526992,  0.1665782827437492};
  mj_resetData(m, d);
  for (int k = 0; k < 3; ++k) {
    d->qpos[k] = pa[k];
    d->qpos[7 + k] = pb[k];
  }
  mju_mat2Quat(d->qpos + 3, Ra);
  mju_mat2Quat(d->qpos + 10, Rb);
}

double speed(const mjData* d, int body) {
  const double* v = d->qvel + 6 * body;
  return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
}

TEST_CASE("a phantom box-box contact is left out of the step instead of firing the boxes apart",
          "[world]") {
  const ModelPtr model = compile_mjcf(kTwoBoxes, {});
  const mjModel* m = model.get();
  DataPtr data(mj_makeData(m));
  mjData* d = data.get();

  // MuJoCo's collider: the true corner contact and a phantom as deep as a box is wide
  place(m, d);
  mj_forward(m, d);
  double deepest = 0.0, shallowest = 1.0;
  for (int i = 0; i < d->ncon; ++i) {
    deepest = std::min(deepest, d->contact[i].dist);
    shallowest = std::min(shallowest, std::abs(d->contact[i].dist));
  }
  INFO(d->ncon << " contacts, deepest " << deepest << " m");
  REQUIRE(deepest < -0.1);
  CHECK(shallowest < 0.001);

  // a plain step fires the boxes apart
  mj_step(m, d);
  CHECK(std::max(speed(d, 0), speed(d, 1)) > 5.0);

  // the guarded step takes it again without that pair: the boxes stay at rest
  place(m, d);
  mj_forward(m, d);
  std::vector<double> scratch;
  CHECK(step_without_phantoms(m, d, scratch) == 1);
  CHECK(std::max(speed(d, 0), speed(d, 1)) < 0.05);
  CHECK(d->time == Approx(0.002));

  // a contact as deep as the boxes truly overlap is no phantom (a jaw squeezes a parcel so)
  mj_resetData(m, d);
  d->qpos[9] = 0.033937015299672232 + 0.048554235228072076 - 0.05;  // b on a, 5 cm into it
  mj_forward(m, d);
  REQUIRE(d->ncon > 0);
  CHECK(d->contact[0].dist < -kPhantomDepth);
  CHECK(step_without_phantoms(m, d, scratch) == 0);

  // a step with no phantom is mj_step's, to the bit
  DataPtr plain(mj_makeData(m));
  mjData* p = plain.get();
  for (mjData* x : {d, p}) {
    mj_resetData(m, x);
    x->qpos[2] = 0.0;
    x->qpos[9] = 0.2;  // b well above a
    x->qvel[8] = -0.5;
  }
  for (int i = 0; i < 50; ++i) {
    CHECK(step_without_phantoms(m, d, scratch) == 0);
    mj_step(m, p);
  }
  for (int k = 0; k < m->nq; ++k) CHECK(d->qpos[k] == p->qpos[k]);
}

}  // namespace
}  // namespace twinpick::sim
