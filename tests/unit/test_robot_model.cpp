// Internal consistency of the controllers' robot model (controller_clients/lib/robot_model.cpp):
// the thesis's printed end-effector position, the structure of H and C, exact derivatives
// against finite differences, the coordinate maps, and zero total momentum computed
// independently as a sum over bodies and wheels.
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <random>

#include <gtest/gtest.h>

#include "ffsr/robot_model.hpp"
#include "alloc_counter.hpp"
#include "test_robots.hpp"

namespace ffsr {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

using test_robots::asymmetric_robot;
using test_robots::thesis_robot;


Eigen::VectorXd random_vector(std::mt19937& rng, int n, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::VectorXd v(n);
  for (int i = 0; i < n; ++i) v[i] = u(rng);
  return v;
}

double rel_max(const Eigen::MatrixXd& err, const Eigen::MatrixXd& ref) {
  return err.cwiseAbs().maxCoeff() / std::max(ref.cwiseAbs().maxCoeff(), 1e-300);
}

Eigen::Vector3d vee(const Eigen::Matrix3d& W) {
  return 0.5 * Eigen::Vector3d(W(2, 1) - W(1, 2), W(0, 2) - W(2, 0), W(1, 0) - W(0, 1));
}

/// Every body and wheel of the robot at one instant, in the inertial frame (origin at the
/// CM that `wheels_in_cm` defines), built from the geometry only: positions, orientations,
/// and the spec's masses and inertias (not the model's bookkeeping).
struct Pose {
  std::vector<Eigen::Vector3d> r;    // base, links, wheels
  std::vector<Eigen::Matrix3d> Q;    // body frame -> inertial
  std::vector<double> m;
  std::vector<Eigen::Matrix3d> I;    // body frame
};

Pose pose_at(const RobotSpec& spec, const RobotModel& model, RobotWorkspace& ws, bool wheels_in_cm,
             const Eigen::VectorXd& q, const Eigen::Vector3d& phi_W) {
  const int n = model.n_joints;
  forward_kinematics(model, ws, q.head(n));
  const Eigen::Matrix3d A0 = attitude_matrix(model.options.euler_sequence, q.tail<3>());
  Pose p;
  double wheel_mass = 0;
  for (const auto& w : spec.wheels) wheel_mass += w.mass_kg;
  double M = spec.base.mass_kg + (wheels_in_cm ? wheel_mass : 0);
  Eigen::Vector3d c = Eigen::Vector3d::Zero();  // the base CM has p = 0
  for (int i = 1; i <= n; ++i) {
    M += spec.links[i - 1].mass_kg;
    c += spec.links[i - 1].mass_kg * ws.com_position[i];
  }
  c /= M;
  auto diag = [](const Vec3& v) { return Eigen::Vector3d(v[0], v[1], v[2]).asDiagonal().toDenseMatrix(); };
  p.r.push_back(A0 * (ws.com_position[0] - c));
  p.Q.push_back(A0);
  p.m.push_back(spec.base.mass_kg);
  p.I.push_back(diag(spec.base.inertia_kgm2));
  for (int i = 1; i <= n; ++i) {
    p.r.push_back(A0 * (ws.com_position[i] - c));
    p.Q.push_back(A0 * ws.link_rotation[i]);
    p.m.push_back(spec.links[i - 1].mass_kg);
    p.I.push_back(diag(spec.links[i - 1].inertia_kgm2));
  }
  for (int k = 0; k < 3; ++k) {
    const WheelSpec& w = spec.wheels[k];
    const Eigen::Vector3d u = Eigen::Vector3d(w.axis[0], w.axis[1], w.axis[2]).normalized();
    // wheel frame = base frame rotated about the spin axis; its inertia in that frame
    const Eigen::Matrix3d uu = u * u.transpose();
    p.r.push_back(p.r[0]);
    p.Q.push_back(A0 * Eigen::AngleAxisd(phi_W[k], u).toRotationMatrix());
    p.m.push_back(w.mass_kg);
    p.I.push_back(w.transverse_inertia_kgm2 * (Eigen::Matrix3d::Identity() - uu) + w.spin_inertia_kgm2 * uu);
  }
  return p;
}

struct BodySums {
  Eigen::Vector3d angular_momentum, linear_momentum;
  double kinetic_energy = 0, max_body_momentum = 0;
};

/// Momentum and kinetic energy as sums over bodies, with every velocity a finite difference
/// of the poses along q(t) = q + t q', Phi_W(t) = Phi_W + t Phi_W' (central differences with
/// one Richardson step, error O(h^4): the wheels spin hundreds of times faster than the rest).
BodySums body_sums(const RobotSpec& spec, const RobotModel& model, RobotWorkspace& ws, bool wheels_in_cm,
                   const Eigen::VectorXd& q, const Eigen::VectorXd& q_dot, const Eigen::Vector3d& phi_W,
                   const Eigen::Vector3d& phi_W_dot) {
  const double h = 2e-3 / std::max(q_dot.cwiseAbs().maxCoeff(), phi_W_dot.cwiseAbs().maxCoeff());
  const Pose p0 = pose_at(spec, model, ws, wheels_in_cm, q, phi_W);
  auto at = [&](double t) { return pose_at(spec, model, ws, wheels_in_cm, q + t * q_dot, phi_W + t * phi_W_dot); };
  const Pose p1 = at(h), m1 = at(-h), p2 = at(h / 2), m2 = at(-h / 2);
  BodySums s;
  s.angular_momentum.setZero();
  s.linear_momentum.setZero();
  for (std::size_t b = 0; b < p0.r.size(); ++b) {
    const Eigen::Vector3d v = (4 * (p2.r[b] - m2.r[b]) / h - (p1.r[b] - m1.r[b]) / (2 * h)) / 3;
    const Eigen::Matrix3d Q_dot = (4 * (p2.Q[b] - m2.Q[b]) / h - (p1.Q[b] - m1.Q[b]) / (2 * h)) / 3;
    const Eigen::Vector3d w = vee(Q_dot * p0.Q[b].transpose());
    const Eigen::Matrix3d I = p0.Q[b] * p0.I[b] * p0.Q[b].transpose();
    const Eigen::Vector3d L = p0.m[b] * p0.r[b].cross(v) + I * w;
    s.angular_momentum += L;
    s.linear_momentum += p0.m[b] * v;
    s.kinetic_energy += 0.5 * p0.m[b] * v.squaredNorm() + 0.5 * w.dot(I * w);
    s.max_body_momentum = std::max(s.max_body_momentum, L.norm());
  }
  return s;
}

Eigen::MatrixXd numeric_H(const RobotModel& m, RobotWorkspace& ws, const Eigen::VectorXd& phi) {
  return inertia_matrix(m, ws, phi);
}

// ---------------------------------------------------------------------------------------

TEST(RobotModel, EndEffectorAtTaskSpaceStartMatchesThesis) {
  // Seed L5858-5860: P_e(0) = [-1.8297, -0.9854, 0.1601] m at Phi_M = [5, 5, -10] deg, Phi_S = 0.
  const RobotModel model = make_robot_model(thesis_robot());  // thesis-literal: m_g = 128 kg
  RobotWorkspace ws(model);
  const Eigen::Vector3d phi_M(5 * kDeg, 5 * kDeg, -10 * kDeg);
  const Eigen::Vector3d P_e = end_effector_position(model, ws, phi_M, Eigen::Vector3d::Zero());
  EXPECT_NEAR(P_e.x(), -1.8297, 1e-4);
  EXPECT_NEAR(P_e.y(), -0.9854, 1e-4);
  EXPECT_NEAR(P_e.z(), 0.1601, 1e-4);
  EXPECT_DOUBLE_EQ(model.cm_mass_kg, 128.0);
}

TEST(RobotModel, WheelMassInCentreOfMassMovesEndEffectorByCentimetres) {
  ModelOptions opt;
  opt.wheel_mass_in_cm = true;
  const RobotModel literal = make_robot_model(thesis_robot());
  const RobotModel physical = make_robot_model(thesis_robot(), opt);
  RobotWorkspace ws1(literal), ws2(physical);
  const Eigen::Vector3d phi_M(5 * kDeg, 5 * kDeg, -10 * kDeg);
  const double d = (end_effector_position(literal, ws1, phi_M, Eigen::Vector3d::Zero()) -
                    end_effector_position(physical, ws2, phi_M, Eigen::Vector3d::Zero())).norm();
  EXPECT_DOUBLE_EQ(physical.cm_mass_kg, 143.0);
  EXPECT_GT(d, 0.02);
  EXPECT_LT(d, 0.04);
  std::printf("P_e(0) shift from counting the wheel masses in the CM: %.4f m\n", d);
}

// Spec 04 §8 (an independent numpy prototype of the same thesis-literal model, not thesis
// values): ||A||_2 ~ 106, ||A^-1||_2 ~ 0.49, A_aa ~ -94, A_cc ~ -92 at the set-point start, and
// ||A^-1||_2 ~ 1.55 at [5, 5, -10, 0, 0, 0] deg.
TEST(RobotModel, ControlFormMatrixMatchesSpecPrototype) {
  const RobotModel model = make_robot_model(thesis_robot());
  RobotWorkspace ws(model);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(6);
  Eigen::VectorXd q(6);
  q << 50, 65, -105, -10, 5, 5;
  joint_space_dynamics(model, ws, q * kDeg, zero);
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(ws.A);
  EXPECT_NEAR(svd.singularValues()[0], 106, 1);
  EXPECT_NEAR(1 / svd.singularValues()[5], 0.49, 0.01);
  EXPECT_NEAR(ws.A(3, 3), -94, 1);
  EXPECT_NEAR(ws.A(5, 5), -92, 1);
  q << 5, 5, -10, 0, 0, 0;
  joint_space_dynamics(model, ws, q * kDeg, zero);
  svd.compute(ws.A);
  EXPECT_NEAR(1 / svd.singularValues()[5], 1.55, 0.01);
}

TEST(RobotModel, InertiaMatrixIsSymmetricPositiveDefinite) {
  std::mt19937 rng(1);
  for (const RobotSpec& spec : {thesis_robot(), asymmetric_robot()}) {
    const RobotModel model = make_robot_model(spec);
    RobotWorkspace ws(model);
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::MatrixXd H = inertia_matrix(model, ws, random_vector(rng, model.n_joints, kPi));
      EXPECT_LT(rel_max(H - H.transpose(), H), 1e-14);
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(H);
      EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
    }
  }
}

// H depends on Phi_M only: the kinetic energy summed over bodies at random attitudes and wheel
// angles equals 1/2 Phi'^T H Phi' (B.20-B.24), and the angular momentum is zero.
TEST(RobotModel, BodySumsMatchReducedModelAtAnyAttitudeAndWheelAngle) {
  std::mt19937 rng(2);
  for (const RobotSpec& spec : {thesis_robot(), asymmetric_robot()}) {
    for (bool in_cm : {false, true}) {
      for (EulerSequence seq : {EulerSequence::XYZ, EulerSequence::ZYX}) {
        ModelOptions opt;
        opt.wheel_mass_in_cm = in_cm;
        opt.euler_sequence = seq;
        const RobotModel model = make_robot_model(spec, opt);
        RobotWorkspace ws(model);
        const int n = model.n_joints;
        for (int trial = 0; trial < 10; ++trial) {
          Eigen::VectorXd q = random_vector(rng, n + 3, kPi);
          q[n + 1] *= 0.45;  // pitch away from the Euler singularity
          const Eigen::VectorXd q_dot = random_vector(rng, n + 3, 1.0);
          const Eigen::Vector3d phi_W = random_vector(rng, 3, kPi);
          const Eigen::Vector3d phi_W_dot = wheel_rates(model, ws, q, q_dot);
          const BodySums s = body_sums(spec, model, ws, in_cm, q, q_dot, phi_W, phi_W_dot);
          EXPECT_LT(s.angular_momentum.norm() / s.max_body_momentum, 1e-8);
          if (in_cm) {
            EXPECT_LT(s.linear_momentum.norm(), 1e-8);
          }
          Eigen::VectorXd Phi_dot(n + 3);
          Phi_dot << q_dot.head(n), phi_W_dot;
          const double T = 0.5 * Phi_dot.dot(inertia_matrix(model, ws, q.head(n)) * Phi_dot);
          EXPECT_NEAR(T, s.kinetic_energy, 1e-8 * s.kinetic_energy);
        }
      }
    }
  }
}

TEST(RobotModel, MomentumRelationGivesZeroAngularMomentum) {
  // (4.3) from arbitrary joint and wheel rates, then the body sums.
  std::mt19937 rng(3);
  const RobotSpec spec = asymmetric_robot();
  const RobotModel model = make_robot_model(spec);
  RobotWorkspace ws(model);
  const int n = model.n_joints;
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::VectorXd q = random_vector(rng, n + 3, 2.0);
    q[n + 1] *= 0.5;
    const Eigen::VectorXd phi_M_dot = random_vector(rng, n, 1.0);
    const Eigen::Vector3d phi_W_dot = random_vector(rng, 3, 20.0);
    Eigen::VectorXd q_dot(n + 3);
    q_dot << phi_M_dot, attitude_rate_from_momentum(model, ws, q.head(n), q.tail<3>(), phi_M_dot, phi_W_dot);
    const BodySums s = body_sums(spec, model, ws, false, q, q_dot, Eigen::Vector3d::Zero(), phi_W_dot);
    EXPECT_LT(s.angular_momentum.norm() / s.max_body_momentum, 1e-8);
    EXPECT_LT((wheel_rates(model, ws, q, q_dot) - phi_W_dot).norm(), 1e-12 * phi_W_dot.norm());
  }
}

TEST(RobotModel, InertiaDerivativesMatchFiniteDifferences) {
  std::mt19937 rng(4);
  const RobotModel model = make_robot_model(asymmetric_robot());
  RobotWorkspace ws(model);
  const int n = model.n_joints;
  const double h = 1e-5;
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd phi = random_vector(rng, n, kPi);
    coriolis_matrix(model, ws, phi, random_vector(rng, n + 3, 1.0));
    const std::vector<Eigen::MatrixXd> dH = ws.dH_dphi;
    for (int k = 0; k < n; ++k) {
      const Eigen::VectorXd e = Eigen::VectorXd::Unit(n, k);
      const Eigen::MatrixXd fd = (numeric_H(model, ws, phi + h * e) - numeric_H(model, ws, phi - h * e)) / (2 * h);
      EXPECT_LT(rel_max(fd - dH[k], dH[k]), 1e-8) << "joint " << k;
    }
  }
}

TEST(RobotModel, HdotMinusTwoCIsSkewSymmetric) {
  std::mt19937 rng(5);
  for (const RobotSpec& spec : {thesis_robot(), asymmetric_robot()}) {
    const RobotModel model = make_robot_model(spec);
    RobotWorkspace ws(model);
    const int n = model.n_joints;
    const double h = 1e-5;
    for (int trial = 0; trial < 10; ++trial) {
      const Eigen::VectorXd phi = random_vector(rng, n, kPi);
      const Eigen::VectorXd Phi_dot = random_vector(rng, n + 3, 2.0);
      const Eigen::MatrixXd C = coriolis_matrix(model, ws, phi, Phi_dot);
      const Eigen::MatrixXd H_dot_fd = (numeric_H(model, ws, phi + h * Phi_dot.head(n)) -
                                        numeric_H(model, ws, phi - h * Phi_dot.head(n))) / (2 * h);
      const Eigen::MatrixXd S = H_dot_fd - 2 * C;
      EXPECT_LT(rel_max(S + S.transpose(), H_dot_fd), 1e-8);
      coriolis_matrix(model, ws, phi, Phi_dot);
      const Eigen::MatrixXd S_exact = ws.H_dot - 2 * ws.C;
      EXPECT_LT(rel_max(S_exact + S_exact.transpose(), ws.H_dot), 1e-13);
    }
  }
}

// C Phi' = H' Phi' - d/dPhi (1/2 Phi'^T H Phi') (B.26), with the gradient by finite differences.
TEST(RobotModel, CoriolisTermsMatchLagrangesEquations) {
  std::mt19937 rng(6);
  const RobotModel model = make_robot_model(asymmetric_robot());
  RobotWorkspace ws(model);
  const int n = model.n_joints;
  const double h = 1e-5;
  for (int trial = 0; trial < 5; ++trial) {
    const Eigen::VectorXd phi = random_vector(rng, n, kPi);
    const Eigen::VectorXd v = random_vector(rng, n + 3, 2.0);
    const Eigen::VectorXd Cv = coriolis_matrix(model, ws, phi, v) * v;
    const Eigen::VectorXd Hdv = ws.H_dot * v;
    Eigen::VectorXd grad = Eigen::VectorXd::Zero(n + 3);
    for (int k = 0; k < n; ++k) {
      const Eigen::VectorXd e = Eigen::VectorXd::Unit(n, k);
      grad[k] = 0.5 * (v.dot(numeric_H(model, ws, phi + h * e) * v) - v.dot(numeric_H(model, ws, phi - h * e) * v)) /
                (2 * h);
    }
    EXPECT_LT(rel_max(Cv - (Hdv - grad), Hdv), 1e-8);
  }
}

TEST(RobotModel, EndEffectorJacobiansMatchFiniteDifferences) {
  std::mt19937 rng(7);
  for (EulerSequence seq : {EulerSequence::XYZ, EulerSequence::ZYX}) {
    ModelOptions opt;
    opt.euler_sequence = seq;
    const RobotModel model = make_robot_model(asymmetric_robot(), opt);
    RobotWorkspace ws(model);
    const int n = model.n_joints;
    const double h = 1e-6;
    for (int trial = 0; trial < 5; ++trial) {
      const Eigen::VectorXd phi_M = random_vector(rng, n, kPi);
      const Eigen::Vector3d phi_S = random_vector(rng, 3, 1.0);
      end_effector_position(model, ws, phi_M, phi_S);
      const Eigen::MatrixXd J_M = ws.J_M;
      const Eigen::Matrix3d J_S = ws.J_S;
      Eigen::MatrixXd fd_M(3, n);
      Eigen::Matrix3d fd_S;
      for (int j = 0; j < n; ++j) {
        const Eigen::VectorXd e = h * Eigen::VectorXd::Unit(n, j);
        const Eigen::Vector3d plus = end_effector_position(model, ws, phi_M + e, phi_S);
        fd_M.col(j) = (plus - end_effector_position(model, ws, phi_M - e, phi_S)) / (2 * h);
      }
      for (int j = 0; j < 3; ++j) {
        const Eigen::Vector3d e = h * Eigen::Vector3d::Unit(j);
        const Eigen::Vector3d plus = end_effector_position(model, ws, phi_M, phi_S + e);
        fd_S.col(j) = (plus - end_effector_position(model, ws, phi_M, phi_S - e)) / (2 * h);
      }
      EXPECT_LT(rel_max(fd_M - J_M, J_M), 1e-8);
      EXPECT_LT(rel_max(fd_S - J_S, J_S), 1e-8);
    }
  }
}

TEST(RobotModel, CoordinateMapInverseAndDerivative) {
  std::mt19937 rng(8);
  for (EulerSequence seq : {EulerSequence::XYZ, EulerSequence::ZYX}) {
    ModelOptions opt;
    opt.euler_sequence = seq;
    const RobotModel model = make_robot_model(asymmetric_robot(), opt);
    RobotWorkspace ws(model);
    const int n = model.n_joints, dof = n + 3;
    const double h = 1e-6;
    for (int trial = 0; trial < 5; ++trial) {
      Eigen::VectorXd q = random_vector(rng, dof, kPi);
      q[n + 1] *= 0.45;
      const Eigen::VectorXd q_dot = random_vector(rng, dof, 1.0);
      coordinate_map(model, ws, q, q_dot);
      const Eigen::MatrixXd N = ws.N, N_inv = ws.N_inv, N_dot = ws.N_dot;
      EXPECT_LT((N * N_inv - Eigen::MatrixXd::Identity(dof, dof)).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_LT((N_inv * N - Eigen::MatrixXd::Identity(dof, dof)).cwiseAbs().maxCoeff(), 1e-12);
      // bottom rows of N are the wheel rates
      EXPECT_LT(((N * q_dot).tail<3>() - wheel_rates(model, ws, q, q_dot)).norm(), 1e-12 * (N * q_dot).norm());
      coordinate_map(model, ws, q + h * q_dot, q_dot);
      const Eigen::MatrixXd Np = ws.N;
      coordinate_map(model, ws, q - h * q_dot, q_dot);
      const Eigen::MatrixXd fd = (Np - ws.N) / (2 * h);
      EXPECT_LT(rel_max(fd - N_dot, N_dot), 1e-8);
    }
  }
}

TEST(RobotModel, TaskSpaceMapInverseDerivativeAndDynamics) {
  std::mt19937 rng(9);
  const RobotModel model = make_robot_model(thesis_robot());
  RobotWorkspace ws(model);
  const double h = 1e-6;
  for (int trial = 0; trial < 10; ++trial) {
    Eigen::VectorXd q = random_vector(rng, 6, 0.5);
    q.head(3) += Eigen::Vector3d(5 * kDeg, 60 * kDeg, -100 * kDeg);  // away from J_M singularities
    const Eigen::VectorXd q_dot = random_vector(rng, 6, 1.0);
    task_space_dynamics(model, ws, q, q_dot);
    const Eigen::MatrixXd Nt = ws.N_tilde, Nt_inv = ws.N_tilde_inv, Nt_dot = ws.N_tilde_dot;
    const Eigen::MatrixXd A = ws.A, B = ws.B, At = ws.A_tilde, Bt = ws.B_tilde;
    EXPECT_LT((Nt * Nt_inv - Eigen::MatrixXd::Identity(6, 6)).cwiseAbs().maxCoeff(), 1e-10);
    // X' = [Phi_S'; P_e'] from a finite difference of the configuration
    Eigen::VectorXd X_p(6), X_m(6);
    X_p << (q + h * q_dot).tail<3>(), end_effector_position(model, ws, (q + h * q_dot).head(3), (q + h * q_dot).tail<3>());
    X_m << (q - h * q_dot).tail<3>(), end_effector_position(model, ws, (q - h * q_dot).head(3), (q - h * q_dot).tail<3>());
    EXPECT_LT(((X_p - X_m) / (2 * h) - Nt * q_dot).norm(), 1e-8 * q_dot.norm());
    task_space_map(model, ws, q + h * q_dot, q_dot);
    const Eigen::MatrixXd Nt_p = ws.N_tilde;
    task_space_map(model, ws, q - h * q_dot, q_dot);
    EXPECT_LT(rel_max((Nt_p - ws.N_tilde) / (2 * h) - Nt_dot, Nt_dot), 1e-8);
    // A~ X'' + B~ X' = A q'' + B q' for any q'' (4.69)-(4.72)
    const Eigen::VectorXd q_ddot = random_vector(rng, 6, 1.0);
    const Eigen::VectorXd X_dot = Nt * q_dot, X_ddot = Nt_dot * q_dot + Nt * q_ddot;
    const Eigen::VectorXd tau = A * q_ddot + B * q_dot;
    EXPECT_LT((At * X_ddot + Bt * X_dot - tau).norm(), 1e-10 * tau.norm());
  }
}

// Integrating the model's own q'' = f(q, q', tau = 0) conserves the kinetic energy and keeps the
// body-sum angular momentum zero: checks N, N', C and the (4.3) differentiation together.
TEST(RobotModel, ForwardDynamicsConservesEnergyAndMomentum) {
  const RobotSpec spec = asymmetric_robot();
  ModelOptions opt;
  opt.wheel_mass_in_cm = true;
  const RobotModel model = make_robot_model(spec, opt);
  RobotWorkspace ws(model);
  const int n = model.n_joints, dof = n + 3;
  std::mt19937 rng(10);
  Eigen::VectorXd q = random_vector(rng, dof, 1.0), v = random_vector(rng, dof, 0.5);
  const Eigen::VectorXd tau = Eigen::VectorXd::Zero(dof);
  auto energy = [&](const Eigen::VectorXd& qq, const Eigen::VectorXd& vv) {
    coordinate_map(model, ws, qq, vv);
    const Eigen::VectorXd Phi_dot = ws.Phi_dot;
    return 0.5 * Phi_dot.dot(inertia_matrix(model, ws, qq.head(n)) * Phi_dot);
  };
  const double T0 = energy(q, v);
  const double dt = 1e-3;
  for (int step = 0; step < 1000; ++step) {
    const Eigen::VectorXd a1 = forward_dynamics(model, ws, q, v, tau);
    const Eigen::VectorXd a2 = forward_dynamics(model, ws, q + 0.5 * dt * v, v + 0.5 * dt * a1, tau);
    const Eigen::VectorXd a3 = forward_dynamics(model, ws, q + 0.5 * dt * (v + 0.5 * dt * a1), v + 0.5 * dt * a2, tau);
    const Eigen::VectorXd a4 = forward_dynamics(model, ws, q + dt * (v + 0.5 * dt * a2), v + dt * a3, tau);
    q += dt * v + dt * dt / 6 * (a1 + a2 + a3);
    v += dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4);
  }
  EXPECT_NEAR(energy(q, v), T0, 1e-9 * T0);
  const BodySums s = body_sums(spec, model, ws, true, q, v, Eigen::Vector3d::Zero(), wheel_rates(model, ws, q, v));
  EXPECT_LT(s.angular_momentum.norm() / s.max_body_momentum, 1e-8);
}

TEST(RobotModel, UniformParameterScalingScalesDynamicsNotKinematics) {
  ModelOptions opt;
  opt.mass_scale = opt.inertia_scale = 1 / 1.1;
  const RobotModel nominal = make_robot_model(thesis_robot());
  const RobotModel scaled = make_robot_model(thesis_robot(), opt);
  RobotWorkspace w1(nominal), w2(scaled);
  std::mt19937 rng(11);
  const Eigen::VectorXd q = random_vector(rng, 6, 1.0), q_dot = random_vector(rng, 6, 1.0);
  joint_space_dynamics(nominal, w1, q, q_dot);
  joint_space_dynamics(scaled, w2, q, q_dot);
  EXPECT_LT(rel_max(w1.N - w2.N, w1.N), 1e-13);
  EXPECT_LT(rel_max(w1.A - 1.1 * w2.A, w1.A), 1e-13);
  EXPECT_LT(rel_max(w1.B - 1.1 * w2.B, w1.B), 1e-13);
}

TEST(RobotModel, PerBodyScalesChangeOnlyTheirBody) {
  const RobotSpec spec = thesis_robot();
  ModelOptions ones, base_heavy;
  ones.body_mass_scale = ones.body_inertia_scale = std::vector<double>(spec.links.size() + 1, 1.0);
  base_heavy.body_mass_scale = {1.1, 1, 1, 1};
  base_heavy.body_inertia_scale = {1, 1, 0.9, 1};
  const RobotModel nominal = make_robot_model(spec), same = make_robot_model(spec, ones), off = make_robot_model(spec, base_heavy);
  for (size_t b = 0; b < nominal.bodies.size(); ++b) {
    EXPECT_EQ(same.bodies[b].mass_kg, nominal.bodies[b].mass_kg);
    EXPECT_EQ(same.bodies[b].inertia_kgm2, nominal.bodies[b].inertia_kgm2);
  }
  // The base's own mass is 1.1 times; the wheels (counted in the base's kinetic mass) are not.
  EXPECT_NEAR(off.bodies[0].mass_kg - nominal.bodies[0].mass_kg, 0.1 * spec.base.mass_kg, 1e-12);
  EXPECT_EQ(off.bodies[1].mass_kg, nominal.bodies[1].mass_kg);
  EXPECT_EQ(off.bodies[1].inertia_kgm2, nominal.bodies[1].inertia_kgm2);
  EXPECT_LT((off.bodies[2].inertia_kgm2 - 0.9 * nominal.bodies[2].inertia_kgm2).norm(), 1e-15);
  ModelOptions wrong;
  wrong.body_mass_scale = {1, 1};
  EXPECT_THROW(make_robot_model(spec, wrong), std::invalid_argument);
}

TEST(Attitude, QuaternionAndRotationRoundTripsForBothSequences) {
  std::mt19937 rng(12);
  for (EulerSequence seq : {EulerSequence::XYZ, EulerSequence::ZYX}) {
    for (int trial = 0; trial < 100; ++trial) {
      Eigen::Vector3d phi = random_vector(rng, 3, kPi * 0.999);
      phi[1] *= 0.49;
      const Eigen::Matrix3d A0 = attitude_matrix(seq, phi);
      const Eigen::Matrix3d Rx = Eigen::AngleAxisd(phi[0], Eigen::Vector3d::UnitX()).toRotationMatrix();
      const Eigen::Matrix3d Ry = Eigen::AngleAxisd(phi[1], Eigen::Vector3d::UnitY()).toRotationMatrix();
      const Eigen::Matrix3d Rz = Eigen::AngleAxisd(phi[2], Eigen::Vector3d::UnitZ()).toRotationMatrix();
      const Eigen::Matrix3d expected = seq == EulerSequence::XYZ ? Eigen::Matrix3d(Rx * Ry * Rz)
                                                                 : Eigen::Matrix3d(Rz * Ry * Rx);
      EXPECT_LT((A0 - expected).cwiseAbs().maxCoeff(), 1e-14);
      const std::array<double, 4> quat = quaternion_from_attitude(seq, phi);
      EXPECT_GE(quat[0], 0.0);
      EXPECT_LT((attitude_from_quaternion(seq, quat) - phi).norm(), 1e-12);
      const std::array<double, 4> scaled = {-2 * quat[0], -2 * quat[1], -2 * quat[2], -2 * quat[3]};
      EXPECT_LT((attitude_from_quaternion(seq, scaled) - phi).norm(), 1e-12);
      EXPECT_LT((attitude_from_rotation(seq, A0) - phi).norm(), 1e-12);
    }
  }
}

TEST(Attitude, RateMatricesMatchFiniteDifferencesOfTheAttitude) {
  std::mt19937 rng(13);
  const double h = 1e-6;
  for (EulerSequence seq : {EulerSequence::XYZ, EulerSequence::ZYX}) {
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Vector3d phi = random_vector(rng, 3, 1.2), phi_dot = random_vector(rng, 3, 1.0),
                            phi_ddot = random_vector(rng, 3, 1.0);
      const Eigen::Matrix3d A0 = attitude_matrix(seq, phi);
      const Eigen::Matrix3d A0_dot = (attitude_matrix(seq, phi + h * phi_dot) - attitude_matrix(seq, phi - h * phi_dot)) / (2 * h);
      const Eigen::Vector3d w = vee(A0_dot * A0.transpose()), w_B = vee(A0.transpose() * A0_dot);
      EXPECT_LT((angular_velocity_from_attitude_rate(seq, phi, phi_dot) - w).norm(), 1e-9);
      EXPECT_LT((body_rate_matrix(seq, phi) * phi_dot - w_B).norm(), 1e-9);
      EXPECT_LT((attitude_rate_from_angular_velocity(seq, phi, w) - phi_dot).norm(), 1e-8);
      // w' along phi(t) = phi + t phi' + t^2/2 phi''
      auto omega_at = [&](double t) {
        return angular_velocity_from_attitude_rate(seq, phi + t * phi_dot + 0.5 * t * t * phi_ddot, phi_dot + t * phi_ddot);
      };
      const Eigen::Vector3d w_dot = (omega_at(h) - omega_at(-h)) / (2 * h);
      EXPECT_LT((angular_acceleration_from_attitude(seq, phi, phi_dot, phi_ddot) - w_dot).norm(), 1e-8);
      EXPECT_LT((attitude_acceleration_from_angular_acceleration(seq, phi, phi_dot, w_dot) - phi_ddot).norm(), 1e-7);
    }
  }
}

TEST(Attitude, ControlStateFromPlantFieldsRoundTrips) {
  const RobotModel model = make_robot_model(thesis_robot());
  std::mt19937 rng(14);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd q = random_vector(rng, 6, 1.0), q_dot = random_vector(rng, 6, 1.0);
    PlantSnapshot snap;
    snap.base_quaternion = quaternion_from_attitude(model.options.euler_sequence, q.tail<3>());
    const Eigen::Vector3d w = angular_velocity_from_attitude_rate(model.options.euler_sequence, q.tail<3>(), q_dot.tail<3>());
    snap.base_angular_velocity_rad_s = {w[0], w[1], w[2]};
    snap.joint_angles_rad = {q[0], q[1], q[2]};
    snap.joint_rates_rad_s = {q_dot[0], q_dot[1], q_dot[2]};
    Eigen::VectorXd q2, q_dot2;
    control_state_from_plant(model, snap, q2, q_dot2);
    EXPECT_LT((q2 - q).norm(), 1e-12);
    EXPECT_LT((q_dot2 - q_dot).norm(), 1e-12);
  }
}

TEST(RobotModel, PerStepFunctionsDoNotAllocate) {
  const RobotModel model = make_robot_model(asymmetric_robot());
  RobotWorkspace ws(model);
  const int n = model.n_joints;
  std::mt19937 rng(15);
  const Eigen::VectorXd q = random_vector(rng, n + 3, 1.0), q_dot = random_vector(rng, n + 3, 1.0),
                        tau = random_vector(rng, n + 3, 1.0);
  Eigen::VectorXd q_out(n + 3), q_dot_out(n + 3);
  const std::vector<double> angles(n, 0.1), rates(n, 0.2);
  auto count = [](auto&& f) {
    g_allocations = 0;
    g_counting = true;
    f();
    g_counting = false;
    return g_allocations.load();
  };
  EXPECT_EQ(count([&] { end_effector_position(model, ws, q.head(n), q.tail<3>()); }), 0);
  EXPECT_EQ(count([&] { forward_dynamics(model, ws, q, q_dot, tau); }), 0);
  EXPECT_EQ(count([&] { wheel_rates(model, ws, q, q_dot); }), 0);
  const Eigen::Vector3d phi_W_dot(1, 2, 3);
  EXPECT_EQ(count([&] { attitude_rate_from_momentum(model, ws, q.head(n), q.tail<3>(), q_dot.head(n), phi_W_dot); }), 0);
  EXPECT_EQ(count([&] { base_motion(model, ws, q, q_dot); }), 0);
  EXPECT_EQ(count([&] { control_state_from_plant(model, {1, 0, 0, 0}, {0.1, 0.2, 0.3}, angles, rates, q_out, q_dot_out); }), 0);

  const RobotModel thesis = make_robot_model(thesis_robot());
  RobotWorkspace tws(thesis);
  const Eigen::VectorXd q6 = q.head(6), q6_dot = q_dot.head(6);
  EXPECT_EQ(count([&] { task_space_dynamics(thesis, tws, q6, q6_dot); }), 0);
}

TEST(RobotModel, RejectsSpecsItCannotRepresent) {
  RobotSpec spec = thesis_robot();
  spec.wheels.pop_back();
  EXPECT_THROW(make_robot_model(spec), std::invalid_argument);
  spec = thesis_robot();
  spec.wheels[2].axis = {1, 1, 0};
  spec.wheels[1].axis = {0, 1, 0};
  spec.wheels[0].axis = {1, 0, 0};
  EXPECT_THROW(make_robot_model(spec), std::invalid_argument);
  spec = thesis_robot();
  spec.links[1].joint_axis = {0, 0, 0};
  EXPECT_THROW(make_robot_model(spec), std::invalid_argument);
  EXPECT_THROW(euler_sequence_from_string("XZY"), std::invalid_argument);
  const RobotModel four = make_robot_model(asymmetric_robot());
  RobotWorkspace ws(four);
  EXPECT_THROW(task_space_map(four, ws, Eigen::VectorXd::Zero(7), Eigen::VectorXd::Zero(7)), std::logic_error);
}

}  // namespace
}  // namespace ffsr
