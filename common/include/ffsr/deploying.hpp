// The science core of Chapter 3 (the deploying clamshell satellite, seed L1609-3715, App. A
// seed L8503-8800; spec ../shared/spec/03_deploying_spacecraft.md): pure classes and functions,
// no I/O, no middleware, no scenario. The plant server and the controllers both link it; the
// attitude laws are in controller_clients' ffsr/deploying_control.hpp.
//
//  - the model: the two halves, the deploy-angle profile, J(t), J'(t), J''(t), the CM shift;
//  - the environment: circular LEO and its orbit (LVLH) frame, gravity gradient, aerodynamics of
//    the halves' faces, the tilted-dipole geomagnetic field;
//  - the actuators: the 4-wheel pyramid A_w and A_w+, the DC motor of Table 3.2 under its PI
//    current loop with the +-12 V limit, the magnetorquers and the cross-product unloading law;
//  - the controllers: conventional SMC, TASMC as CIMSMC / TVIMSMC, SQC2S.
//
// Conventions (spec §1-§3). Quaternion q = [eps; eta] (vector part first) of the body frame Σ_B
// relative to the orbit frame Σ_O; R_bo maps orbit-frame coordinates to body coordinates. Every
// vector is in Σ_B unless its name says otherwise. SI units throughout, angles in radians.
// Decisions on the points the thesis leaves open are in docs/results-chapter3.md ("Decisions"),
// each with its seed lines; the comments below cite them where they are implemented.
#pragma once

#include <limits>

#include <Eigen/Dense>

namespace ffsr::deploying {

using Vector4 = Eigen::Matrix<double, 4, 1>;
using Matrix34 = Eigen::Matrix<double, 3, 4>;
using Matrix43 = Eigen::Matrix<double, 4, 3>;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180;

// ---------------------------------------------------------------------------------------
// Attitude kinematics (§3.2.1-3.2.2)
// ---------------------------------------------------------------------------------------

/// (3.4), seed L1861: R_bo(q) = (eta^2 - eps'eps) I + 2 eps eps' - 2 eta S(eps) (passive DCM).
Eigen::Matrix3d rotation_body_from_orbit(const Vector4& q);
/// Xi(q) = eta I + S(eps) of (3.2), seed L1832-1838.
Eigen::Matrix3d xi_matrix(const Vector4& q);
/// (3.2), seed L1812: eps' = Xi(q) omega_ob / 2, eta' = -eps' omega_ob / 2.
Vector4 quaternion_rate(const Vector4& q, const Eigen::Vector3d& omega_ob);
/// The aerospace 3-2-1 sequence (spec §2 [INTERP]): R_bo = R_x(phi) R_y(theta) R_z(psi).
Vector4 quaternion_from_euler_321(const Eigen::Vector3d& roll_pitch_yaw);
/// [phi, theta, psi] from R_bo (spec §2): atan2(R23, R33), -asin(R13), atan2(R12, R11).
Eigen::Vector3d euler_321_from_rotation(const Eigen::Matrix3d& R_bo);

// ---------------------------------------------------------------------------------------
// The deploying satellite: two halves and J(t) (§3.2.4, App. A.2)
// ---------------------------------------------------------------------------------------

/// The deploy angle delta_s(t): 0 -> final angle over [start, start + duration], C2-smooth,
/// delta = final [tau - sin(2 pi tau) / (2 pi)] with tau = (t - start)/duration (spec §4.1
/// [INTERP]; the thesis's "linear, then curve fitted", seed L2114-2128). Constant outside.
struct DeployProfile {
  double start_s = 0;
  double duration_s = 4000;           // seed L3479
  double final_angle_rad = kPi;       // delta_max (spec §4.1 default: the flat configuration)
  struct Sample {
    double angle = 0, rate = 0, acceleration = 0;  // rad, rad/s, rad/s^2
  };
  Sample at(double t) const;
  /// Deployment progress tau in [0, 1].
  double progress(double t) const;
};

/// Which side of the reference half B1 the trailing half opens to (spec §4, §11.5, §13.7).
/// (A.1) as printed puts B2 on the +Z (nadir) side, which makes Jxz >= 0; (3.42) and Table 3.1
/// need Jxz <= 0, which the mirrored (zenith) opening gives.
enum class OpeningSide { Nadir, Zenith };

/// The clamshell of Fig. A.1: two equal cuboids, length a (X), height b (Z), width l (Y).
/// Defaults: the spec's §4.5 calibration (reproduces Table 3.1 to < 0.1 %).
struct DeployingSatelliteParams {
  double length_m = 6.0;   // a
  double height_m = 1.0;   // b
  double width_m = 3.0;    // l (aerodynamics only; spec §4.5 [INTERP])
  double reference_half_mass_kg = 1828.2;  // m1
  double trailing_half_mass_kg = 1828.2;   // m2
  /// Principal moments of each half about its own CM, in its own frame (1I1, 2I2), kg m^2.
  Eigen::Vector3d reference_half_inertia_kgm2{9051.5, 10423.1, 7610.4};
  Eigen::Vector3d trailing_half_inertia_kgm2{9051.5, 10423.1, 7610.4};
  OpeningSide opening = OpeningSide::Zenith;
  DeployProfile deploy;
};

/// J and its derivatives at one instant, with the geometry that produced them.
struct InertiaSample {
  double angle = 0, angle_rate = 0;      // delta_s, delta_s'
  Eigen::Matrix3d J, J_dot, J_ddot;      // kg m^2, kg m^2/s, kg m^2/s^2
  /// CM of the whole spacecraft from the CM of B1 (A.2), body axes, m.
  Eigen::Vector3d cm_from_reference_half;
};

/// The satellite as one rigid body whose inertia follows the deploy angle (the thesis's form,
/// seed L1651-1655, L1898-1900). Constant after construction.
class DeployingSatellite {
 public:
  explicit DeployingSatellite(const DeployingSatelliteParams& params = {});
  const DeployingSatelliteParams& params() const { return p_; }
  double total_mass() const { return p_.reference_half_mass_kg + p_.trailing_half_mass_kg; }

  /// (A.1) in its singularity-free rotation form: CM of B2 from CM of B1 in B1 axes, m.
  Eigen::Vector3d trailing_half_offset(double angle) const;
  /// R_bb' of (A.4), seed L8676-8683: B2's axes in body axes.
  Eigen::Matrix3d trailing_half_rotation(double angle) const;
  /// (A.4)-(A.5) with the full-tensor parallel-axis theorem (spec §4 [UNSURE]): J(delta).
  Eigen::Matrix3d inertia_at_angle(double angle) const;
  /// J, dJ/d delta and d2J/d delta2 at one angle.
  void inertia_angle_derivatives(double angle, Eigen::Matrix3d& J, Eigen::Matrix3d& dJ, Eigen::Matrix3d& d2J) const;
  /// J(t), J'(t) = J_delta delta', J''(t) = J_delta,delta delta'^2 + J_delta delta''.
  InertiaSample inertia(double t) const;

 private:
  DeployingSatelliteParams p_;
  double reduced_mass_;  // m1 m2 / (m1 + m2): the whole parallel-axis term is mu (|r|^2 I - r r')
};

/// The spectral norm of a symmetric 3x3 (largest |eigenvalue|): the spec's ||J|| (§6 [INTERP]).
double symmetric_norm(const Eigen::Matrix3d& S);

/// Table 3.1, seed L3010-3014: the constant component bounds J_hat used by CIMSMC.
Eigen::Matrix3d table_3_1_inertia_bound();

/// max over the deployment of ||J'|| and ||J''|| (spectral norms): J_d and J_dd of (3.35).
struct InertiaRateBounds {
  double J_d = 0, J_dd = 0;
};
InertiaRateBounds deployment_inertia_rate_bounds(const DeployingSatellite& satellite, int samples = 4001);

// ---------------------------------------------------------------------------------------
// Environment (§3.2.5, §3.3.3, App. A.3; spec §5)
// ---------------------------------------------------------------------------------------

/// Circular LEO of Table 3.3 (seed L3523-3540). The table's omega_o = 0.0011 rad/s is used for
/// the kinematics, tau_g, v0 and the field phase as printed (spec §7: it is 1.3 % off the
/// Kepler rate of a 470 km orbit).
struct OrbitParams {
  double altitude_m = 470e3;
  double earth_radius_m = 6378.137e3;
  double inclination_rad = 83 * kDeg;
  double orbit_rate_rad_s = 0.0011;                  // omega_o
  double time_since_ascending_node_at_start_s = 0;   // t_o(0) (spec §8 [INTERP])
  double radius_m() const { return earth_radius_m + altitude_m; }
  /// o_omega_io = [0, -omega_o, 0] (3.1), seed L1768-1771.
  Eigen::Vector3d orbit_rate_in_orbit_frame() const { return {0, -orbit_rate_rad_s, 0}; }
  /// v0 = omega_o R (App. A.3, seed L8795-8801), m/s.
  double orbital_speed_m_s() const { return orbit_rate_rad_s * radius_m(); }
};

struct EnvironmentParams {
  OrbitParams orbit;
  double atmospheric_density_kg_m3 = 1.14e-12;  // rho_a (spec §5.3 [INTERP])
  double earth_dipole_T_m3 = 7.9e15;            // mu_bar of (3.15), seed L2488-2492
};

/// (3.11), seed L2218: tau_g = 3 omega_o^2 u x (J u), u = R_bo [0 0 1]' the nadir in body axes.
Eigen::Vector3d gravity_gradient_torque(const OrbitParams& orbit, const Eigen::Matrix3d& R_bo, const Eigen::Matrix3d& J);

/// One flat face the flow can meet: centre from the spacecraft CM, outward unit normal (both
/// body axes) and area.
struct AeroFace {
  Eigen::Vector3d centre_m, normal;
  double area_m2 = 0;
};
/// The three windward faces of App. A.3 (seed L8720-8750) at a deploy angle: B1's +X face, B2's
/// +X face and B2's inner face (the one against B1 when stowed), from the rigid geometry (so
/// the extract's "a sin(delta/2)" of rho2 reads (a/2) sin delta, spec §5.3).
struct AeroFaces {
  AeroFace face[3];
};
AeroFaces windward_faces(const DeployingSatellite& satellite, double angle);
/// (3.9)-(3.10), (A.6)-(A.7): tau_a = sum_k rho_k x F_k with F_k = -rho_a v^2 A_k max(0, n_k.v_hat)
/// v_hat and v = R_bo [v0 0 0]'. The max(0, .) is the clamp past 90 deg (spec §11.6), and makes
/// the per-face form equal to C_pa x F_a.
Eigen::Vector3d aerodynamic_torque(const EnvironmentParams& env, const DeployingSatellite& satellite, double angle,
                                   const Eigen::Matrix3d& R_bo);

/// (3.15), seed L2488: o_B = (mu_bar/R^3) [-sin i cos(w t_o), cos i, -2 sin i sin(w t_o)]', T,
/// in the orbit frame, t_o = t + t_o(0). Signs as printed (spec §11.7).
Eigen::Vector3d geomagnetic_field_orbit(const EnvironmentParams& env, double t);
/// b_B = R_bo o_B.
Eigen::Vector3d geomagnetic_field_body(const EnvironmentParams& env, double t, const Eigen::Matrix3d& R_bo);

// ---------------------------------------------------------------------------------------
// Actuators (§3.3; spec §5.4-5.6)
// ---------------------------------------------------------------------------------------

/// The pyramid of Fig. 3.4 (seed L2254-2298): every wheel at alpha (azimuth, as A_w uses it;
/// spec §13.5) and beta from Z_B.
struct WheelPyramidParams {
  double alpha_rad = 45 * kDeg;
  double beta_rad = 54.74 * kDeg;
};
/// A_w of seed L2290-2298: column i is wheel i's spin axis in body axes; tau_B = A_w tau_w.
Matrix34 wheel_distribution_matrix(const WheelPyramidParams& pyramid);
/// (3.12), seed L2343: A_w+ = A_w' (A_w A_w')^-1 (minimum-norm distribution).
Matrix43 wheel_pseudo_inverse(const Matrix34& A_w);
/// The largest u such that every body torque with |tau_B,i| <= u for all i maps through A_w+ to
/// wheel torques within +-wheel_torque_limit: the box the wheels can always deliver.
double deliverable_body_torque_box(const Matrix43& A_w_pinv, double wheel_torque_limit);

/// The armature-controlled DC motor of (3.13) and Table 3.2 (seed L3498-3520), and its current
/// loop (Fig. 3.5, seed L2395-2430). The ACR gains are not given: a single PI
/// C(s) = k_p (t1 s + 1)/(t1 s) on the torque error, t1 = L/R (pole-zero cancellation) and
/// k_p set for the loop bandwidth (spec §5.5 [INTERP]).
struct DcMotorParams {
  double resistance_ohm = 1.3;
  double inductance_H = 0.1e-3;
  double torque_constant_Nm_A = 0.031;      // k_mt
  double velocity_constant_V_s = 0.031;     // k_me, V/(rad/s)
  double inertia_kgm2 = 3.67e-3;            // J_m (the literal wheel inertia, spec §11.1)
  double damping_Nms = 0;                   // B_m (seed L2380-2386)
  double voltage_limit_V = 12;              // V_max (seed L3483)
  double current_loop_bandwidth_hz = 1000;  // crossover of the current loop
  /// Conditional integration of the ACR integrator while the voltage is saturated and the
  /// torque error pushes further into the limit (spec §5.5 "add anti-windup").
  bool acr_anti_windup = true;

  double acr_time_constant_s() const { return inductance_H / resistance_ohm; }  // t1
  /// k_p in V per N m of torque error: crossover k_p k_mt / (R t1) = 2 pi f_c.
  double acr_gain_V_per_Nm() const;
  double stall_torque_Nm() const { return torque_constant_Nm_A * voltage_limit_V / resistance_ohm; }
  double no_load_speed_rad_s() const { return voltage_limit_V / velocity_constant_V_s; }
};

/// The electrical states of one drive: armature current and the ACR integrator (of the torque
/// error, N m s).
struct DcMotorState {
  double current_A = 0;
  double integrator_Nms = 0;
};
struct DcMotorOutput {
  double torque_Nm = 0;       // tau_wa = k_mt I_m, on the wheel about its spin axis
  double voltage_V = 0;       // V_m after the saturation
  double current_A = 0;
  bool saturated = false;     // |V_cmd| > V_max
  double power_W() const { return voltage_V * current_A; }
};

/// One wheel drive: the ACR, the +-V_max saturation and the armature (3.13). Its input is the
/// torque command and the wheel speed (relative to the body); the speed's back-EMF is what makes
/// the speed limit emerge. The wheel's spin dynamics J_w Omega' = tau_wa - B_m Omega belong to the
/// plant (J_w is the wheel's, spec §11.1).
class DcMotorDrive {
 public:
  explicit DcMotorDrive(const DcMotorParams& params = {}) : p_(params) {}
  const DcMotorParams& params() const { return p_; }
  /// Outputs at a state (algebraic).
  DcMotorOutput output(const DcMotorState& x, double torque_command, double wheel_speed) const;
  /// The ODE: L I' = V - R I - k_me Omega; z' = tau_c - k_mt I (0 while winding up).
  DcMotorState derivative(const DcMotorState& x, double torque_command, double wheel_speed) const;
  /// Advances x by dt at constant inputs with backward Euler in substeps of <= 1 ms (L-stable:
  /// the loop's 0.16 ms time constant needs no finer step; a held command is tracked to ~1e-9
  /// within 10 ms). Returns the outputs at the end of the step, which the plant holds over it.
  DcMotorOutput step(DcMotorState& x, double torque_command, double wheel_speed, double dt) const;
  /// The quasi-static torque envelope at a speed: k_mt (+-V_max - k_me Omega)/R.
  double max_torque(double wheel_speed) const;
  double min_torque(double wheel_speed) const;

 private:
  DcMotorParams p_;
};

/// The wheels as the controllers and the plant see them.
struct ReactionWheelParams {
  WheelPyramidParams pyramid;
  /// J_w about the spin axis. Effective 0.1 kg m^2 (spec §11.1 default: 30 N m s at 300 rad/s
  /// < 387 rad/s); DcMotorParams{}.inertia_kgm2 is the literal Table 3.2 reading.
  double spin_inertia_kgm2 = 0.1;
};

/// Body-frame wheel momentum h = A_w J_w Omega (= integral of tau_B, spec §3 item 4).
Eigen::Vector3d wheel_momentum_body(const Matrix34& A_w, double spin_inertia, const Vector4& wheel_speed);

/// Torque of a magnetorquer dipole m (A m^2) in the field B (T): m x B (3.14).
inline Eigen::Vector3d magnetorquer_torque(const Eigen::Vector3d& dipole, const Eigen::Vector3d& B) {
  return dipole.cross(B);
}

/// The cross-product unloading law (3.14)-(3.17), seed L2460-2528.
struct MagneticUnloadingParams {
  double gain = 0.001;  // K_M (seed L3542-3548)
  /// |M_i| <= limit per coil (A m^2); the whole dipole is scaled so its direction (and so
  /// tau_u perpendicular to B) is kept. None by default: R1's 400 A m^2 is the thesis's outcome,
  /// not a limit it states (seed L3546-3549).
  double dipole_limit_A_m2 = std::numeric_limits<double>::infinity();
  Vector4 nominal_momentum_Nms = Vector4::Zero();  // H_N (spec §5.6 [INTERP])
};
class MagneticUnloading {
 public:
  explicit MagneticUnloading(const MagneticUnloadingParams& params, const ReactionWheelParams& wheels);
  /// The same law over any 4 wheel axes: A_w's columns are the spin axes in body axes.
  MagneticUnloading(const MagneticUnloadingParams& params, const Matrix34& A_w, double spin_inertia)
      : p_(params), A_w_(A_w), J_w_(spin_inertia) {}
  /// (3.16): M = -(K_M/|B|^2) B x dH, dH = A_w (H - H_N), H = J_w Omega. Zero if B = 0.
  Eigen::Vector3d dipole(const Vector4& wheel_speed, const Eigen::Vector3d& B_body) const;
  /// dH in body axes.
  Eigen::Vector3d excess_momentum(const Vector4& wheel_speed) const;

 private:
  MagneticUnloadingParams p_;
  Matrix34 A_w_;
  double J_w_;
};


}  // namespace ffsr::deploying
