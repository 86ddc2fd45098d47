#include "control/ur_ik.h"

#include <algorithm>
#include <cmath>
#include <random>
#include <string>

namespace twinpick::control {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kHalfPi = kPi / 2;
constexpr double kTwoPi = 2 * kPi;
// slack on the cosines of the closed form: poses this close to the workspace boundary count
// as reachable (their residual is then ~1e-9 of the arm's size at most)
constexpr double kCosineSlack = 1e-9;

// standard DH link transform Rz(theta) Tz(d) Tx(a) Rx(alpha)
Eigen::Isometry3d dh_link(double theta, double d, double a, double alpha) {
  const double ct = std::cos(theta), st = std::sin(theta);
  const double ca = std::cos(alpha), sa = std::sin(alpha);
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() << ct, -st * ca, st * sa,  //
      st, ct * ca, -ct * sa,            //
      0, sa, ca;
  X.translation() << a * ct, a * st, d;
  return X;
}

// twists alpha_i (rad) of the UR DH table
constexpr double kAlpha[6] = {kHalfPi, 0, 0, kHalfPi, -kHalfPi, 0};

Eigen::Isometry3d dh_fk(const UrDh& dh, const Vector6d& theta) {
  const double d[6] = {dh.d1, 0, 0, dh.d4, dh.d5, dh.d6};
  const double a[6] = {0, dh.a2, dh.a3, 0, 0, 0};
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int i = 0; i < 6; ++i) X = X * dh_link(theta[i], d[i], a[i], kAlpha[i]);
  return X;
}

double pose_error(const Eigen::Isometry3d& A, const Eigen::Isometry3d& B) {
  return std::max((A.translation() - B.translation()).norm(),
                  (A.linear() - B.linear()).cwiseAbs().maxCoeff());
}

// acos of a cosine within the slack; false if |c| is beyond it
bool safe_acos(double c, double& angle) {
  if (std::abs(c) > 1.0 + kCosineSlack) return false;
  angle = std::acos(std::min(1.0, std::max(-1.0, c)));
  return true;
}

}  // namespace

UrIk::UrIk(const Chain& chain) {
  const std::string where = chain.source() + ": chain " + chain.root_link() + " -> " +
                            chain.tip_link() + ": not a UR-class arm for the closed-form IK: ";
  if (chain.dof() != 6) {
    throw UrdfError(where + std::to_string(chain.dof()) + " movable joints (6 needed)");
  }
  for (const auto& j : chain.joints()) {
    if (!j.revolute()) throw UrdfError(where + "joint '" + j.name + "' is not revolute");
  }
  ChainData kin(chain);
  forward_kinematics(chain, Vector6d::Zero(), kin);
  const auto fail = [&](int joint, const std::string& what) {
    throw UrdfError(where + "joint '" + chain.joints()[joint].name + "': " + what);
  };
  constexpr double kTol = 1e-9;

  // DH frame 0: z along axis 1, y against axis 2 (at theta = 0), origin on axis 1 level with B
  const Eigen::Vector3d z0 = kin.z_B[0];
  const Eigen::Vector3d y0 = -kin.z_B[1];
  if (std::abs(z0.dot(y0)) > kTol) fail(1, "axis not perpendicular to the first joint's axis");
  const Eigen::Vector3d x0 = y0.cross(z0);
  const Eigen::Vector3d o0 = kin.p_BL[0] - z0 * z0.dot(kin.p_BL[0]);
  Eigen::Matrix3d R_B0;
  R_B0 << x0, y0, z0;
  const auto in0 = [&](const Eigen::Vector3d& p_B) -> Eigen::Vector3d {
    return R_B0.transpose() * (p_B - o0);
  };
  const auto sign_along = [&](int joint, const Eigen::Vector3d& expected) {
    const double s = kin.z_B[joint].dot(expected);
    if (std::abs(std::abs(s) - 1.0) > kTol) fail(joint, "axis not parallel to the DH axis");
    sign_[joint] = s > 0 ? 1.0 : -1.0;
  };
  sign_[0] = 1.0;
  sign_[1] = 1.0;
  sign_along(2, -y0);
  sign_along(3, -y0);
  sign_along(4, -z0);
  sign_along(5, -y0);

  // lengths from the axis lines at theta = 0 (DH frame 0 coordinates)
  const Eigen::Vector3d p2 = in0(kin.p_BL[1]), p3 = in0(kin.p_BL[2]), p4 = in0(kin.p_BL[3]);
  const Eigen::Vector3d p5 = in0(kin.p_BL[4]), p6 = in0(kin.p_BL[5]);
  if (std::abs(p2.x()) > kTol) fail(1, "axis does not meet the first joint's axis");
  dh_.d1 = p2.z();
  if (std::abs(p3.z() - dh_.d1) > kTol) fail(2, "axis not in the shoulder's plane");
  dh_.a2 = p3.x();
  if (std::abs(p4.z() - dh_.d1) > kTol) fail(3, "axis not in the shoulder's plane");
  dh_.a3 = p4.x() - dh_.a2;
  if (std::abs(p5.x() - dh_.a2 - dh_.a3) > kTol) fail(4, "axis does not meet wrist 1's axis");
  dh_.d4 = -p5.y();
  if (std::abs(p6.x() - dh_.a2 - dh_.a3) > kTol) fail(5, "axis does not meet wrist 2's axis");
  dh_.d5 = dh_.d1 - p6.z();
  dh_.d6 = -in0(kin.X_BT.translation()).y() - dh_.d4;
  if (std::abs(dh_.d6) < 1e-3) dh_.d6 = 0.1;  // tip at the wrist centre: any flange distance
  if (std::abs(dh_.a2) < 1e-6 || std::abs(dh_.a3) < 1e-6) fail(2, "zero upper or forearm length");

  X_B0_.linear() = R_B0;
  X_B0_.translation() = o0;
  X_6T_ = (X_B0_ * dh_fk(dh_, Vector6d::Zero())).inverse() * kin.X_BT;
  X_0B_ = X_B0_.inverse();
  X_T6_ = X_6T_.inverse();
  lower_ = chain.lower();
  upper_ = chain.upper();

  // the DH map must be the chain's FK everywhere, not only at q = 0
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> angle(-kPi, kPi);
  for (int n = 0; n < 32; ++n) {
    Vector6d q;
    for (int i = 0; i < 6; ++i) q[i] = angle(rng);
    forward_kinematics(chain, q, kin);
    const double error = pose_error(fk(q), kin.X_BT);
    if (error > kTol) {
      throw UrdfError(where + "its FK differs from the identified DH map by " +
                      std::to_string(error) + " (joint offsets at q = 0 are not supported)");
    }
  }
}

Eigen::Isometry3d UrIk::fk(const Eigen::Ref<const Vector6d>& q) const {
  return X_B0_ * dh_fk(dh_, sign_.cwiseProduct(q)) * X_6T_;
}

int UrIk::solve_all(const Eigen::Isometry3d& X_BT, const Eigen::Ref<const Vector6d>& q_seed,
                    UrIkSolutions& out, bool within_limits) const {
  out.count = 0;
  const Eigen::Isometry3d T06 = X_0B_ * X_BT * X_T6_;
  const Eigen::Matrix3d& R = T06.linear();
  const Eigen::Vector3d p = T06.translation();
  const UrDh& dh = dh_;
  const Vector6d seed_theta = sign_.cwiseProduct(q_seed);

  // shoulder pan: the wrist centre (origin of DH frame 5) lies d4 off the arm's plane
  const Eigen::Vector3d p05 = p - dh.d6 * R.col(2);
  const double r = std::hypot(p05.x(), p05.y());
  double psi = 0;
  if (r < 1e-12 || !safe_acos(dh.d4 / r, psi)) return 0;
  const double phi = std::atan2(p05.y(), p05.x());
  int real = 0;
  for (int i1 = 0; i1 < 2; ++i1) {
    const double t1 = phi + (i1 == 0 ? psi : -psi) + kHalfPi;
    const double c1 = std::cos(t1), s1 = std::sin(t1);
    // wrist 2 from the flange's offset along the shoulder axis
    double t5_abs = 0;
    if (!safe_acos((p.x() * s1 - p.y() * c1 - dh.d4) / dh.d6, t5_abs)) continue;
    for (int i5 = 0; i5 < 2; ++i5) {
      if (i5 == 1 && t5_abs == 0.0) break;  // one wrist solution at the singularity
      const double t5 = i5 == 0 ? t5_abs : -t5_abs;
      const double s5 = std::sin(t5);
      // wrist 3 from the shoulder axis seen in the flange frame (free at s5 = 0: keep the seed)
      double t6 = seed_theta[5];
      if (std::abs(s5) > 1e-10) {
        t6 = std::atan2((-R(0, 1) * s1 + R(1, 1) * c1) / s5, (R(0, 0) * s1 - R(1, 0) * c1) / s5);
      }
      // the planar 3R part (joints 2, 3, 4) in DH frame 1
      const Eigen::Isometry3d T14 = dh_link(t1, dh.d1, 0, kHalfPi).inverse() * T06 *
                                    dh_link(t6, dh.d6, 0, 0).inverse() *
                                    dh_link(t5, dh.d5, 0, -kHalfPi).inverse();
      const double px = T14.translation().x(), py = T14.translation().y();
      double t3_abs = 0;
      if (!safe_acos((px * px + py * py - dh.a2 * dh.a2 - dh.a3 * dh.a3) / (2 * dh.a2 * dh.a3),
                     t3_abs)) {
        continue;
      }
      const double t234 = std::atan2(T14.linear()(1, 0), T14.linear()(0, 0));
      for (int i3 = 0; i3 < 2; ++i3) {
        if (i3 == 1 && t3_abs == 0.0) break;
        const double t3 = i3 == 0 ? t3_abs : -t3_abs;
        const double t2 =
            std::atan2(py, px) - std::atan2(dh.a3 * std::sin(t3), dh.a2 + dh.a3 * std::cos(t3));
        const double t4 = t234 - t2 - t3;
        ++real;
        // joint values, each moved by 2 pi k nearest the seed, then into the limits
        Vector6d q;
        q << t1, t2, t3, t4, t5, t6;
        q = sign_.cwiseProduct(q);
        bool valid = true;
        for (int j = 0; j < 6; ++j) {
          double v = q[j] + kTwoPi * std::round((q_seed[j] - q[j]) / kTwoPi);
          if (v < lower_[j]) v += kTwoPi * std::ceil((lower_[j] - v) / kTwoPi);
          if (v > upper_[j]) v -= kTwoPi * std::ceil((v - upper_[j]) / kTwoPi);
          if (v < lower_[j] || v > upper_[j]) {
            valid = false;
            if (!within_limits) v = q[j] + kTwoPi * std::round((q_seed[j] - q[j]) / kTwoPi);
          }
          q[j] = v;
        }
        if (!valid && within_limits) continue;
        // insert sorted by distance to the seed
        const double distance = (q - q_seed).squaredNorm();
        int at = out.count;
        while (at > 0 && (out.q[at - 1] - q_seed).squaredNorm() > distance) {
          out.q[at] = out.q[at - 1];
          --at;
        }
        out.q[at] = q;
        ++out.count;
      }
    }
  }
  return real;
}

IkResult UrIk::solve(const Eigen::Isometry3d& X_BT, const Eigen::Ref<const Vector6d>& q_seed,
                     Eigen::VectorXd& q) const {
  UrIkSolutions solutions;
  const int real = solve_all(X_BT, q_seed, solutions, true);
  IkResult result;
  result.iterations = real;
  q = solutions.count > 0 ? Vector6d(solutions.q[0]) : Vector6d(q_seed);
  const Eigen::Isometry3d X = fk(q);
  result.position_error = (X.translation() - X_BT.translation()).norm();
  result.rotation_error = Eigen::AngleAxisd(X.linear().transpose() * X_BT.linear()).angle();
  if (real == 0) {
    result.status = IkStatus::kUnreachable;
  } else if (solutions.count == 0) {
    result.status = IkStatus::kJointLimits;
  } else {
    result.status = IkStatus::kOk;
  }
  return result;
}

}  // namespace twinpick::control
