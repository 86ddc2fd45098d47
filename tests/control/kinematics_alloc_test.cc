// The kinematics hot paths never allocate: malloc is interposed in this test executable and
// counts calls while a test has counting switched on (every other test is unaffected).
// Sanitizer builds interpose malloc themselves, so there the test only runs the calls.
#include <atomic>
#include <catch2/catch.hpp>
#include <cstddef>
#include <cstdlib>
#include <random>

#include "control/chain.h"
#include "control/ik.h"
#include "control/robot_description.h"
#include "control/ur_ik.h"
#include "tests/support/temp_dir.h"

#if defined(__SANITIZE_ADDRESS__)
#define TWINPICK_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define TWINPICK_COUNT_MALLOC 0
#endif
#endif
#ifndef TWINPICK_COUNT_MALLOC
#define TWINPICK_COUNT_MALLOC 1
#endif

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_mallocs{0};
}  // namespace

#if TWINPICK_COUNT_MALLOC
extern "C" void* __libc_malloc(std::size_t size);  // glibc's own allocator
extern "C" void* malloc(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_mallocs.fetch_add(1);
  return __libc_malloc(size);
}
#endif

namespace twinpick::control {
namespace {

// heap allocations made by f()
template <typename F>
long mallocs_in(F f) {
  g_mallocs = 0;
  g_counting = true;
  f();
  g_counting = false;
  return g_mallocs.load();
}

}  // namespace

TEST_CASE("Kinematics and IK hot paths do not allocate", "[kinematics]") {
  const RobotDescription ur5e =
      load_robot_description(testing::source_path("models/ur5e/ur5e.urdf"));
  const RobotDescription so101 =
      load_robot_description(testing::source_path("models/so101/so101.urdf"));
  const Chain chain(ur5e), arm(so101);
  ChainData kin(chain);
  IkData data(chain), arm_data(arm);
  const UrIk ur_ik(chain);
  Eigen::VectorXd q(6), q_target(6), seed(6), q_out(6), q5(5), seed5 = Eigen::VectorXd::Zero(5);
  q << 0.3, -1.2, 1.4, -0.7, 1.1, 0.5;
  q_target << -0.4, -1.9, 2.0, -1.1, -1.3, 2.0;
  seed << 1.0, -0.5, 0.5, 0.2, 0.3, -0.3;
  const Eigen::Isometry3d X = tip_pose(chain, q_target, kin);
  Eigen::Isometry3d X_far = X;
  X_far.translation().x() += 3.0;
  IkOptions top_down;
  top_down.mode = IkMode::kPositionAxis;
  Eigen::Isometry3d X_down = Eigen::Isometry3d::Identity();
  X_down.linear() = Eigen::AngleAxisd(3.14159265358979323846, Eigen::Vector3d::UnitX()).matrix();
  X_down.translation() << 0.2, 0.05, 0.05;
  UrIkSolutions all;
  IkResult r1, r2, r3, r4;
  double w = 0;

  const long n = mallocs_in([&] {
    forward_kinematics(chain, q, kin);
    jacobian(chain, q, kin);
    w = manipulability(chain, q, kin);
    ur_ik.solve_all(X, seed, all);
    r1 = ur_ik.solve(X, seed, q_out);
    r2 = solve_ik(chain, X, seed, IkOptions(), data, q_out);
    r3 = solve_ik(chain, X_far, seed, IkOptions(), data, q_out);
    r4 = solve_ik(arm, X_down, seed5, top_down, arm_data, q5);
  });
  CHECK(w > 0);
  CHECK(r1.ok());
  CHECK(r2.ok());
  CHECK(r3.status == IkStatus::kUnreachable);
  CHECK(r4.ok());
#if TWINPICK_COUNT_MALLOC
  CHECK(n == 0);
  // the counter works: a vector allocates
  CHECK(mallocs_in([] {
          void* (*volatile allocate)(std::size_t) = std::malloc;
          std::free(allocate(64));
        }) == 1);
#else
  (void)n;
#endif
}

}  // namespace twinpick::control
