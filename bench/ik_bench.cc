// IK over 10,000 random reachable poses per solver (issue 4's targets): success rate (the
// solver says kOk and the true residuals are <= 1e-6 m / 1e-5 rad), median and p95 time per
// solve. Poses are FK of random in-limit q; seeds are other random in-limit q. Each case runs
// once (Iterations(1)) and times every solve on its own; the counters and a summary table
// printed at the end carry the figures. Also FK and Jacobian per call.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "control/chain.h"
#include "control/ik.h"
#include "control/robot_description.h"
#include "control/ur_ik.h"
#include "tests/support/arm_fixtures.h"

namespace twinpick::control {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kPoses = 10000;

using testing::random_q;

const RobotDescription& ur5e() {
  static const RobotDescription robot =
      load_robot_description(std::string(TWINPICK_MODELS_DIR) + "/ur5e/ur5e.urdf");
  return robot;
}
const RobotDescription& so101() {
  static const RobotDescription robot =
      load_robot_description(std::string(TWINPICK_MODELS_DIR) + "/so101/so101.urdf");
  return robot;
}

struct Case {
  std::vector<Eigen::Isometry3d> targets;
  std::vector<Eigen::VectorXd> seeds;
};

// full-pose targets: FK of random q; seeds: other random q
Case full_pose_case(const Chain& chain, unsigned seed) {
  Case c;
  ChainData kin(chain);
  std::mt19937 rng(seed);
  for (int n = 0; n < kPoses; ++n) {
    c.targets.push_back(tip_pose(chain, random_q(chain, rng), kin));
    c.seeds.push_back(random_q(chain, rng));
  }
  return c;
}

// SO-101 top-down targets: positions the arm reaches with tool z straight down (the pitch
// joints summing to pi/2), asked for with z down and the yaw free
Case top_down_case(const Chain& chain, unsigned seed) {
  Case c;
  ChainData kin(chain);
  std::mt19937 rng(seed);
  while (static_cast<int>(c.targets.size()) < kPoses) {
    Eigen::VectorXd q = random_q(chain, rng);
    q[3] = kPi / 2 - q[1] - q[2];
    if (!chain.within_limits(q)) continue;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.translation() = tip_pose(chain, q, kin).translation();
    X.linear() = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix();
    c.targets.push_back(X);
    c.seeds.push_back(random_q(chain, rng));
  }
  return c;
}

struct Summary {
  std::string name;
  double success_pct, median_us, p95_us, worst_position, worst_rotation;
};
std::vector<Summary>& summaries() {
  static std::vector<Summary> s;
  return s;
}

// times solve(i, q) for every target; success = solver ok and true residuals in tolerance
template <typename Solve>
void run_case(benchmark::State& state, const std::string& name, const Chain& chain, const Case& c,
              IkMode mode, Solve solve) {
  ChainData kin(chain);
  std::vector<double> us(c.targets.size());
  int ok = 0;
  double worst_p = 0, worst_r = 0;
  Eigen::VectorXd q(chain.dof());
  for (auto _ : state) {
    for (std::size_t i = 0; i < c.targets.size(); ++i) {
      const auto t0 = std::chrono::steady_clock::now();
      const IkResult r = solve(i, q);
      const auto t1 = std::chrono::steady_clock::now();
      benchmark::DoNotOptimize(q.data());
      us[i] = std::chrono::duration<double, std::micro>(t1 - t0).count();
      if (!r.ok()) continue;
      const IkResult check =
          ik_residuals(chain, c.targets[i], q, mode, Eigen::Vector3d::UnitZ(), kin);
      worst_p = std::max(worst_p, check.position_error);
      worst_r = std::max(worst_r, check.rotation_error);
      if (check.position_error <= 1e-6 && check.rotation_error <= 1e-5 && chain.within_limits(q)) {
        ++ok;
      }
    }
  }
  std::sort(us.begin(), us.end());
  Summary s{name,
            100.0 * ok / static_cast<double>(c.targets.size()),
            us[us.size() / 2],
            us[us.size() * 95 / 100],
            worst_p,
            worst_r};
  state.counters["success_pct"] = s.success_pct;
  state.counters["median_us"] = s.median_us;
  state.counters["p95_us"] = s.p95_us;
  state.counters["worst_pos_m"] = s.worst_position;
  state.counters["worst_rot_rad"] = s.worst_rotation;
  summaries().push_back(s);
}

void BM_AnalyticUr5e(benchmark::State& state) {
  const Chain chain(ur5e());
  const UrIk ik(chain);
  const Case c = full_pose_case(chain, 1);
  run_case(
      state, "analytic UR5e (full pose)", chain, c, IkMode::kFullPose,
      [&](std::size_t i, Eigen::VectorXd& q) { return ik.solve(c.targets[i], c.seeds[i], q); });
}

// run_case for the numeric solver with these options (their mode is also the residuals')
void run_numeric_case(benchmark::State& state, const std::string& name, const Chain& chain,
                      const Case& c, const IkOptions& options) {
  IkData data(chain);
  run_case(state, name, chain, c, options.mode, [&](std::size_t i, Eigen::VectorXd& q) {
    return solve_ik(chain, c.targets[i], c.seeds[i], options, data, q);
  });
}

void BM_NumericUr5eFullPose(benchmark::State& state) {
  const Chain chain(ur5e());
  run_numeric_case(state, "numeric UR5e (full pose)", chain, full_pose_case(chain, 2), IkOptions{});
}

void BM_NumericSo101TopDown(benchmark::State& state) {
  const Chain chain(so101());
  IkOptions options;
  options.mode = IkMode::kPositionAxis;
  run_numeric_case(state, "numeric SO-101 (position + z down)", chain, top_down_case(chain, 3),
                   options);
}

void BM_ForwardKinematicsUr5e(benchmark::State& state) {
  const Chain chain(ur5e());
  ChainData kin(chain);
  std::mt19937 rng(4);
  const Eigen::VectorXd q = random_q(chain, rng);
  for (auto _ : state) {
    forward_kinematics(chain, q, kin);
    benchmark::DoNotOptimize(kin.X_BT);
  }
}

void BM_JacobianUr5e(benchmark::State& state) {
  const Chain chain(ur5e());
  ChainData kin(chain);
  std::mt19937 rng(5);
  const Eigen::VectorXd q = random_q(chain, rng);
  for (auto _ : state) {
    jacobian(chain, q, kin);
    benchmark::DoNotOptimize(kin.J.data());
  }
}

BENCHMARK(BM_AnalyticUr5e)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NumericUr5eFullPose)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NumericSo101TopDown)->Iterations(1)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ForwardKinematicsUr5e);
BENCHMARK(BM_JacobianUr5e);

}  // namespace
}  // namespace twinpick::control

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  using twinpick::control::summaries;
  if (summaries().empty()) return 0;
  std::printf("\n%-36s %9s %10s %10s %12s %12s\n", "IK over 10,000 random reachable poses",
              "success", "median us", "p95 us", "worst pos m", "worst rot rad");
  for (const auto& s : summaries()) {
    std::printf("%-36s %8.2f%% %10.2f %10.2f %12.2e %12.2e\n", s.name.c_str(), s.success_pct,
                s.median_us, s.p95_us, s.worst_position, s.worst_rotation);
  }
  return 0;
}
