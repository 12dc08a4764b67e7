// The controllers' model of the free-floating space robot (thesis Ch4 §4.2, Appendix B).
//
// Pinocchio-style split: a constant `RobotModel` built once from the scenario's `RobotSpec`,
// and a `RobotWorkspace` per caller that holds every intermediate. Algorithms are free
// functions f(model, ws, ...) that write into the workspace and return references to it;
// after the workspace is constructed they do not allocate.
//
// Coordinates (thesis §4.2.3):
//   Phi_M  joint angles (n),           Phi_W  wheel angles relative to the base (3),
//   Phi_S  base attitude [roll a, pitch b, yaw c] (Euler angles, `EulerSequence`),
//   Phi = [Phi_M; Phi_W]  Lagrangian coordinates,  q = [Phi_M; Phi_S]  control coordinates,
//   X = [Phi_S; P_e]      task-space coordinates (n = 3 only).
// The inertial origin is the system CM (linear momentum is zero, r_g = 0), and the total
// angular momentum is zero (4.2). Body-frame quantities are in the base frame Sigma_B and
// measured from the base CM unless a name says otherwise. SI units, radians.
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "ffsr/plant_state.hpp"
#include "ffsr/scenario.hpp"

namespace ffsr {

/// Euler sequence of the attitude vector Phi_S = [a, b, c] (roll, pitch, yaw); the thesis never
/// states it (spec UNSURE-1). Both are intrinsic rotations of the base frame:
///   XYZ: A0 = Rx(a) Ry(b) Rz(c)   (X-Y'-Z'', the thesis's virtual chain a -> b -> c, B.14)
///   ZYX: A0 = Rz(c) Ry(b) Rx(a)   (the aerospace yaw-pitch-roll convention)
enum class EulerSequence { XYZ, ZYX };

/// "XYZ" or "ZYX"; throws std::invalid_argument otherwise.
EulerSequence euler_sequence_from_string(const std::string& name);

/// How the spec is turned into a model.
struct ModelOptions {
  /// false (thesis-literal, B.10 vs B.18/B.20): the system CM, and hence every position
  /// measured from it, uses m_g = base + links only; the wheel masses still enter the
  /// kinetic energy and the angular momentum, moving with the base CM (v_wk = v_0).
  /// true: the wheel masses are point masses at the base CM everywhere (CM included), which
  /// is the physics of the Simbody plant. The two give P_e(0) about 2.8 cm apart.
  bool wheel_mass_in_cm = false;
  EulerSequence euler_sequence = EulerSequence::XYZ;
  /// Parameter error of a nominal model: every mass (base, links, wheels) is multiplied by
  /// mass_scale and every inertia by inertia_scale. Scaling both by s scales H, A and B by s.
  double mass_scale = 1.0;
  double inertia_scale = 1.0;
  /// Per body (0 the base, i link i), on top of mass_scale / inertia_scale: a model whose
  /// bodies are each off by their own factor (the Monte Carlo of configs/sweeps/). Empty:
  /// every factor 1. The wheels take mass_scale / inertia_scale alone.
  std::vector<double> body_mass_scale, body_inertia_scale;
};

/// Constant description of the robot: body 0 is the base, bodies 1..n are the links.
/// Masses and inertias already include the `ModelOptions` scaling.
struct RobotModel {
  struct Body {
    double mass_kg = 0;             // kinetic mass; the base's includes the wheel masses (B.18)
    double cm_weight = 0;           // its weight in the system CM r_c (B.10): m_i / m_g
    Eigen::Matrix3d inertia_kgm2;   // about its CM, in its own frame
    Eigen::Vector3d joint_axis;     // unit, own frame (links only; = parent frame at zero angle)
    Eigen::Vector3d a_m;            // joint i -> CM (links; zero for the base)
    Eigen::Vector3d b_m;            // CM -> next joint, or -> end-effector for link n; base: 0b_0
  };
  struct Wheel {
    Eigen::Vector3d axis;           // unit spin axis in the base frame, at the base CM
    double mass_kg = 0;
    double spin_inertia_kgm2 = 0;
    double transverse_inertia_kgm2 = 0;
  };

  int n_joints = 0;
  int n_wheels = 0;                 // always 3 (the model is square: n+3 inputs, n+3 outputs)
  ModelOptions options;
  std::vector<Body> bodies;         // size n+1
  std::vector<Wheel> wheels;        // size 3
  double cm_mass_kg = 0;            // m_g of (B.10) (see ModelOptions::wheel_mass_in_cm)
  Eigen::Matrix3d wheel_inertia_base_kgm2;  // sum of the wheel inertias in the base frame
  Eigen::Matrix3d H_wW;             // wheel coupling in base-frame momentum: column k = I_s,k u_k
  Eigen::Matrix3d H_wW_inv;

  int dof() const { return n_joints + n_wheels; }
};

/// Builds the model; throws std::invalid_argument for a spec it cannot represent (no links,
/// not exactly 3 wheels, dependent wheel axes, zero axes, non-positive masses).
RobotModel make_robot_model(const RobotSpec& spec, const ModelOptions& options = {});

/// Per-caller scratch and results. Every field is sized at construction; the algorithm that
/// fills a field is named in its comment. Matrices are in control/Lagrangian order
/// (joints first), see the header comment.
struct RobotWorkspace {
  explicit RobotWorkspace(const RobotModel& model);
  ~RobotWorkspace();
  RobotWorkspace(RobotWorkspace&&) noexcept;
  RobotWorkspace& operator=(RobotWorkspace&&) noexcept;

  // forward_kinematics (base frame, from the base CM; index = body, 0 = base)
  std::vector<Eigen::Matrix3d> link_rotation;   // C_i: body i frame -> base frame
  std::vector<Eigen::Vector3d> joint_position;  // joint i (i = 1..n); [0] = base CM = 0
  std::vector<Eigen::Vector3d> joint_axis;      // joint i axis in the base frame; [0] = 0
  std::vector<Eigen::Vector3d> com_position;    // Bp_i
  std::vector<Eigen::Vector3d> rho;             // rho_i = Bp_i - Br_c, from the system CM
  Eigen::Vector3d system_com;                   // Br_c
  Eigen::Vector3d end_effector_base;            // Bp_e

  // end_effector_position
  Eigen::Matrix3d A0;                           // base attitude matrix aA_0 (base -> inertial)
  Eigen::Vector3d P_e;                          // inertial, from the system CM
  Eigen::MatrixXd J_M;                          // 3 x n, dP_e/dPhi_M (4.1)
  Eigen::Matrix3d J_S;                          // dP_e/dPhi_S (4.1)

  // locked_inertia / momentum_blocks (base-frame momentum  I_lock w_B + H_wM Phi_M' + H_wW Phi_W')
  Eigen::Matrix3d I_lock;
  Eigen::MatrixXd H_wM;                         // 3 x n
  Eigen::Matrix3d H_wW;
  Eigen::Matrix3d E;                            // w_B = E(Phi_S) Phi_S'
  Eigen::MatrixXd H_ms;                         // 3 x n, (4.3)
  Eigen::Matrix3d H_ws;                         // (4.3)

  // inertia_matrix / coriolis_matrix ((n+3) x (n+3), Phi order)
  Eigen::MatrixXd H;                            // (4.5), (B.24)
  Eigen::MatrixXd C;                            // (4.5), (B.26)
  Eigen::MatrixXd H_dot;                        // dH/dt along Phi'
  std::vector<Eigen::MatrixXd> dH_dphi;         // dH/dphi_k, k = 1..n (exact)

  // coordinate_map / joint_space_dynamics ((n+3) x (n+3))
  Eigen::MatrixXd N;                            // Phi' = N q' (4.6)
  Eigen::MatrixXd N_inv;                        // q' = N^-1 Phi' = [[I, 0], [H_ms, H_ws]]
  Eigen::MatrixXd N_dot;
  Eigen::MatrixXd A;                            // A = H N (4.7)
  Eigen::MatrixXd B;                            // B = H N' + C N (4.7)
  Eigen::VectorXd Phi_dot;                      // N q'
  Eigen::VectorXd Phi_ddot;                     // forward_dynamics
  Eigen::VectorXd q_ddot;                       // forward_dynamics

  // task_space_map / task_space_dynamics (6 x 6, n = 3 only)
  Eigen::MatrixXd N_tilde;                      // X' = N~ q' (4.68)
  Eigen::MatrixXd N_tilde_inv;
  Eigen::MatrixXd N_tilde_dot;                  // (4.69)
  Eigen::MatrixXd A_tilde;                      // A N~^-1 (4.72)
  Eigen::MatrixXd B_tilde;                      // B N~^-1 - A N~^-1 N~' N~^-1 (4.72)

  struct Scratch;                               // dual-number passes, decompositions
  std::unique_ptr<Scratch> scratch;
};

using VectorRef = Eigen::Ref<const Eigen::VectorXd>;

// ---------------------------------------------------------------------------------------
// Kinematics
// ---------------------------------------------------------------------------------------

/// Link rotations, joint and CM positions in the base frame from the base CM, the system CM
/// Br_c = sum(m_i Bp_i)/m_g (B.8-B.10) and rho_i = Bp_i - Br_c, and the end-effector Bp_e.
void forward_kinematics(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M);

/// P_e = A0(Phi_S) (Bp_e - Br_c), the end-effector position from the system CM (B.9 with
/// r_g = 0), and the exact Jacobians of (4.1): J_M = dP_e/dPhi_M = A0 (dBp_e - dBr_c)/dPhi_M,
/// J_S = dP_e/dPhi_S, column j = (Omega_S e_j) x P_e. Also runs forward_kinematics.
const Eigen::Vector3d& end_effector_position(const RobotModel& model, RobotWorkspace& ws,
                                             const VectorRef& phi_M, const Eigen::Vector3d& phi_S);

/// Inertial position and velocity of the base CM and the inertial base angular velocity for
/// the state (q, q'), with the system CM at rest at the origin. Used to set a consistent plant
/// state (r_0 = A0 rho_0, v_0 = A0 (w_B x rho_0 + d rho_0/dt)).
struct BaseMotion {
  Eigen::Vector3d position_m, linear_velocity_m_s, angular_velocity_rad_s;
};
BaseMotion base_motion(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q,
                       const VectorRef& q_dot);

// ---------------------------------------------------------------------------------------
// Momentum (4.2)-(4.3)
// ---------------------------------------------------------------------------------------

/// Locked (composite) inertia of the whole system about its CM in the base frame:
/// I_lock = sum_i (BI_i - m_i [rho_i x]^2) + sum_k (BI_wk - m_wk [rho_0 x]^2) (spec §1.6).
const Eigen::Matrix3d& locked_inertia(const RobotModel& model, RobotWorkspace& ws,
                                      const VectorRef& phi_M);

/// The blocks of the base-frame angular momentum BH_0 = I_lock w_B + H_wM Phi_M' + H_wW Phi_W'
/// (the body-frame form of (4.2): H_S = A0 I_lock E, H_M = A0 H_wM, H_W = A0 H_wW), E(Phi_S)
/// with w_B = E Phi_S', and the coefficients of (4.3) Phi_S' = H_ms Phi_M' + H_ws Phi_W':
/// H_ms = -E^-1 I_lock^-1 H_wM, H_ws = -E^-1 I_lock^-1 H_wW.
void momentum_blocks(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M,
                     const Eigen::Vector3d& phi_S);

/// (4.3): the attitude rate that keeps the total angular momentum zero.
Eigen::Vector3d attitude_rate_from_momentum(const RobotModel& model, RobotWorkspace& ws,
                                            const VectorRef& phi_M, const Eigen::Vector3d& phi_S,
                                            const VectorRef& phi_M_dot,
                                            const Eigen::Vector3d& phi_W_dot);

// ---------------------------------------------------------------------------------------
// Dynamics  H(Phi_M) Phi'' + C Phi' = tau,  tau = [joint torques; wheel motor torques]
// ---------------------------------------------------------------------------------------

/// H of (4.5)/(B.24) by exact zero-momentum Routh reduction (spec §1.7 steps 1-2): the metric
/// over (w_B, Phi_M', Phi_W') with w_B eliminated through BH_0 = 0,
/// H = blockdiag(M_MM, M_WW) - [H_wM H_wW]^T I_lock^-1 [H_wM H_wW]. Identical to the thesis's
/// B.22-B.23 with (4.3) substituted; it depends on Phi_M only.
const Eigen::MatrixXd& inertia_matrix(const RobotModel& model, RobotWorkspace& ws,
                                      const VectorRef& phi_M);

/// C of (4.5)/(B.26) from the Christoffel symbols of H:
/// C_ij = 1/2 sum_k (dH_ij/dPhi_k + dH_ik/dPhi_j - dH_jk/dPhi_i) Phi'_k. The derivatives of H
/// are exact (forward-mode dual numbers, one pass per joint), so H' - 2C is skew-symmetric to
/// round-off. Also fills H, H_dot and dH_dphi.
const Eigen::MatrixXd& coriolis_matrix(const RobotModel& model, RobotWorkspace& ws,
                                       const VectorRef& phi_M, const VectorRef& Phi_dot);

/// N(q) of (4.6), Phi' = N q', with N = [[I, 0], [-H_wW^-1 H_wM, -H_wW^-1 I_lock E]] (the
/// thesis's -H_ws^-1 H_ms and H_ws^-1), its inverse [[I, 0], [H_ms, H_ws]], N' along q'
/// (exact, dual numbers), and Phi' = N q'. Also fills the momentum blocks.
void coordinate_map(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q,
                    const VectorRef& q_dot);

/// Wheel rates relative to the base from the control rates: the bottom rows of (4.6).
Eigen::Vector3d wheel_rates(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q,
                            const VectorRef& q_dot);

/// A(q) q'' + B(q, q') q' = tau (4.7): A = H N, B = H N' + C N, with C at Phi' = N q'.
/// Fills everything of inertia_matrix, coriolis_matrix and coordinate_map too.
void joint_space_dynamics(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q,
                          const VectorRef& q_dot);

/// The model's own forward dynamics: Phi'' = H^-1 (tau - C Phi') and, differentiating
/// Phi' = N q' (i.e. (4.3)), q'' = N^-1 (Phi'' - N' q'). Returns ws.q_ddot; ws.Phi_ddot too.
const Eigen::VectorXd& forward_dynamics(const RobotModel& model, RobotWorkspace& ws,
                                        const VectorRef& q, const VectorRef& q_dot,
                                        const VectorRef& tau);

// ---------------------------------------------------------------------------------------
// Task space (§4.5), X = [Phi_S; P_e], n = 3 only (throws std::logic_error otherwise)
// ---------------------------------------------------------------------------------------

/// N~ = [[0, I3], [J_M, J_S]] (4.68), N~^-1 = [[-J_M^-1 J_S, J_M^-1], [I3, 0]], and N~' along q'
/// (4.69), exact. Also fills P_e, J_M, J_S.
void task_space_map(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q,
                    const VectorRef& q_dot);

/// A~ X'' + B~ X' = tau (4.71)-(4.72): A~ = A N~^-1, B~ = B N~^-1 - A N~^-1 N~' N~^-1.
/// Fills everything of joint_space_dynamics and task_space_map too.
void task_space_dynamics(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q,
                         const VectorRef& q_dot);

// ---------------------------------------------------------------------------------------
// Attitude parameterisation (spec §1.4) and conversion of plant data
// ---------------------------------------------------------------------------------------

/// A0(Phi_S), base -> inertial.
Eigen::Matrix3d attitude_matrix(EulerSequence seq, const Eigen::Vector3d& phi_S);
/// E(Phi_S): body rates w_B = E Phi_S'. XYZ: E = [Rz^T Ry^T x, Rz^T y, z].
Eigen::Matrix3d body_rate_matrix(EulerSequence seq, const Eigen::Vector3d& phi_S);
/// Omega_S(Phi_S) = A0 E: inertial rates w = Omega_S Phi_S' (B.14's aA_a u_a, aA_b u_b, aA_c u_c).
Eigen::Matrix3d inertial_rate_matrix(EulerSequence seq, const Eigen::Vector3d& phi_S);

/// [roll, pitch, yaw] of a rotation matrix (pitch in [-pi/2, pi/2], others in (-pi, pi]).
Eigen::Vector3d attitude_from_rotation(EulerSequence seq, const Eigen::Matrix3d& A0);
/// Quaternion w, x, y, z (base -> inertial, need not be unit) to [roll, pitch, yaw].
Eigen::Vector3d attitude_from_quaternion(EulerSequence seq, const std::array<double, 4>& q_wxyz);
/// The inverse; returns the unit quaternion with w >= 0.
std::array<double, 4> quaternion_from_attitude(EulerSequence seq, const Eigen::Vector3d& phi_S);

/// Phi_S' from the base angular velocity in the inertial frame: Omega_S^-1 w.
Eigen::Vector3d attitude_rate_from_angular_velocity(EulerSequence seq, const Eigen::Vector3d& phi_S,
                                                    const Eigen::Vector3d& omega_inertial);
/// w = Omega_S Phi_S' (inertial frame).
Eigen::Vector3d angular_velocity_from_attitude_rate(EulerSequence seq, const Eigen::Vector3d& phi_S,
                                                    const Eigen::Vector3d& phi_S_dot);
/// Phi_S'' from the inertial angular acceleration: Omega_S^-1 (w' - Omega_S' Phi_S').
Eigen::Vector3d attitude_acceleration_from_angular_acceleration(
    EulerSequence seq, const Eigen::Vector3d& phi_S, const Eigen::Vector3d& phi_S_dot,
    const Eigen::Vector3d& omega_dot_inertial);
/// w' = Omega_S Phi_S'' + Omega_S' Phi_S' (inertial frame).
Eigen::Vector3d angular_acceleration_from_attitude(EulerSequence seq, const Eigen::Vector3d& phi_S,
                                                   const Eigen::Vector3d& phi_S_dot,
                                                   const Eigen::Vector3d& phi_S_ddot);

/// Control coordinates from published plant fields: q = [joint angles; attitude of the
/// quaternion], q' = [joint rates; Phi_S' of the inertial base angular velocity]. The wheel
/// state is not needed (it follows from (4.6)). q and q_dot are resized to n+3 (no allocation
/// if they already have that size).
void control_state_from_plant(const RobotModel& model, const std::array<double, 4>& base_quaternion_wxyz,
                              const std::array<double, 3>& base_angular_velocity_inertial,
                              const std::vector<double>& joint_angles_rad,
                              const std::vector<double>& joint_rates_rad_s, Eigen::VectorXd& q,
                              Eigen::VectorXd& q_dot);
void control_state_from_plant(const RobotModel& model, const PlantSnapshot& snapshot,
                              Eigen::VectorXd& q, Eigen::VectorXd& q_dot);

}  // namespace ffsr
