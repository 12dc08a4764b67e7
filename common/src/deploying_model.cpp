// The Chapter 3 satellite, its environment and its actuators (see deploying.hpp).
#include <algorithm>
#include <cmath>

#include "ffsr/deploying.hpp"
#include "ffsr/small_math.hpp"

namespace ffsr::deploying {

// ---------------------------------------------------------------------------------------
// Kinematics
// ---------------------------------------------------------------------------------------

// (3.4), seed L1861.
Eigen::Matrix3d rotation_body_from_orbit(const Vector4& q) {
  const Eigen::Vector3d eps = q.head<3>();
  const double eta = q[3];
  return (eta * eta - eps.squaredNorm()) * Eigen::Matrix3d::Identity() + 2 * eps * eps.transpose() - 2 * eta * skew(eps);
}

Eigen::Matrix3d xi_matrix(const Vector4& q) { return q[3] * Eigen::Matrix3d::Identity() + skew(q.head<3>()); }

// (3.2), seed L1812.
Vector4 quaternion_rate(const Vector4& q, const Eigen::Vector3d& omega_ob) {
  Vector4 q_dot;
  q_dot.head<3>() = 0.5 * xi_matrix(q) * omega_ob;
  q_dot[3] = -0.5 * q.head<3>().dot(omega_ob);
  return q_dot;
}

// Spec §2: half angles of the 3-2-1 sequence.
Vector4 quaternion_from_euler_321(const Eigen::Vector3d& rpy) {
  const double cf = std::cos(rpy[0] / 2), sf = std::sin(rpy[0] / 2);
  const double ct = std::cos(rpy[1] / 2), st = std::sin(rpy[1] / 2);
  const double cp = std::cos(rpy[2] / 2), sp = std::sin(rpy[2] / 2);
  return Vector4(sf * ct * cp - cf * st * sp, cf * st * cp + sf * ct * sp, cf * ct * sp - sf * st * cp,
                 cf * ct * cp + sf * st * sp);
}

Eigen::Vector3d euler_321_from_rotation(const Eigen::Matrix3d& R) {
  return Eigen::Vector3d(std::atan2(R(1, 2), R(2, 2)), -std::asin(std::clamp(R(0, 2), -1.0, 1.0)),
                         std::atan2(R(0, 1), R(0, 0)));
}

// ---------------------------------------------------------------------------------------
// The deploying satellite
// ---------------------------------------------------------------------------------------

double DeployProfile::progress(double t) const {
  if (duration_s <= 0) return t >= start_s ? 1.0 : 0.0;
  return std::clamp((t - start_s) / duration_s, 0.0, 1.0);
}

// Spec §4.1: delta = dmax [tau - sin(2 pi tau)/(2 pi)]; delta' and delta'' vanish at both ends.
DeployProfile::Sample DeployProfile::at(double t) const {
  Sample s;
  const double tau = progress(t);
  s.angle = final_angle_rad * (tau - std::sin(2 * kPi * tau) / (2 * kPi));
  if (t > start_s && t < start_s + duration_s) {
    s.rate = final_angle_rad / duration_s * (1 - std::cos(2 * kPi * tau));
    s.acceleration = final_angle_rad / (duration_s * duration_s) * 2 * kPi * std::sin(2 * kPi * tau);
  }
  return s;
}

namespace {

// The geometry of (A.1) and (A.4) as printed (B2 opens to the nadir side, +Z), with the angle
// derivatives. The zenith opening is its mirror image in the X-Y plane: M X M, M = diag(1,1,-1).
struct PrintedGeometry {
  Eigen::Vector3d r, dr, d2r;  // 1x_b2, 1z_b2 of (A.1) (rotation form) and its angle derivatives
  Eigen::Matrix3d R, dR, d2R;  // R_bb' of (A.4)
};

PrintedGeometry printed_geometry(double a, double b, double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  PrintedGeometry g;
  // (A.1) rewritten: a rotation by delta of B2 about B1's hinge edge (-a/2, 0, +b/2), spec §4.
  g.r << -a / 2 + a / 2 * c - b / 2 * s, 0, b / 2 + a / 2 * s + b / 2 * c;
  g.dr << -a / 2 * s - b / 2 * c, 0, a / 2 * c - b / 2 * s;
  g.d2r << -a / 2 * c + b / 2 * s, 0, -a / 2 * s - b / 2 * c;
  g.R << c, 0, -s, 0, 1, 0, s, 0, c;
  g.dR << -s, 0, -c, 0, 0, 0, c, 0, -s;
  g.d2R << -c, 0, s, 0, 0, 0, -s, 0, -c;
  return g;
}

const Eigen::Matrix3d kMirror = Eigen::Vector3d(1, 1, -1).asDiagonal();

Eigen::Matrix3d to_side(OpeningSide side, const Eigen::Matrix3d& X) {
  return side == OpeningSide::Zenith ? Eigen::Matrix3d(kMirror * X * kMirror) : X;
}
Eigen::Vector3d to_side(OpeningSide side, const Eigen::Vector3d& x) {
  return side == OpeningSide::Zenith ? Eigen::Vector3d(kMirror * x) : x;
}

}  // namespace

double symmetric_norm(const Eigen::Matrix3d& S) {
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig;
  eig.computeDirect(S, Eigen::EigenvaluesOnly);
  return eig.eigenvalues().cwiseAbs().maxCoeff();
}

DeployingSatellite::DeployingSatellite(const DeployingSatelliteParams& params)
    : p_(params), reduced_mass_(params.reference_half_mass_kg * params.trailing_half_mass_kg / total_mass()) {}

Eigen::Vector3d DeployingSatellite::trailing_half_offset(double angle) const {
  return to_side(p_.opening, printed_geometry(p_.length_m, p_.height_m, angle).r);
}

Eigen::Matrix3d DeployingSatellite::trailing_half_rotation(double angle) const {
  return to_side(p_.opening, printed_geometry(p_.length_m, p_.height_m, angle).R);
}

// (A.4)-(A.5), seed L8634-8685, with the tensor parallel-axis theorem: about the common CM the
// two halves' offsets are -m2/(m1+m2) r and m1/(m1+m2) r, whose terms sum to mu (|r|^2 I - r r').
void DeployingSatellite::inertia_angle_derivatives(double angle, Eigen::Matrix3d& J, Eigen::Matrix3d& dJ,
                                                   Eigen::Matrix3d& d2J) const {
  const PrintedGeometry g = printed_geometry(p_.length_m, p_.height_m, angle);
  const Eigen::Matrix3d I1 = p_.reference_half_inertia_kgm2.asDiagonal();
  const Eigen::Matrix3d I2 = p_.trailing_half_inertia_kgm2.asDiagonal();
  const Eigen::Matrix3d E = Eigen::Matrix3d::Identity();
  const double mu = reduced_mass_;
  const Eigen::Matrix3d P = mu * (g.r.squaredNorm() * E - g.r * g.r.transpose());
  const Eigen::Matrix3d dP = mu * (2 * g.r.dot(g.dr) * E - g.dr * g.r.transpose() - g.r * g.dr.transpose());
  const Eigen::Matrix3d d2P = mu * (2 * (g.dr.squaredNorm() + g.r.dot(g.d2r)) * E - g.d2r * g.r.transpose() -
                                    2 * g.dr * g.dr.transpose() - g.r * g.d2r.transpose());
  const Eigen::Matrix3d Q = g.R * I2 * g.R.transpose();
  const Eigen::Matrix3d dQ = g.dR * I2 * g.R.transpose() + g.R * I2 * g.dR.transpose();
  const Eigen::Matrix3d d2Q =
      g.d2R * I2 * g.R.transpose() + 2 * g.dR * I2 * g.dR.transpose() + g.R * I2 * g.d2R.transpose();
  J = to_side(p_.opening, Eigen::Matrix3d(I1 + Q + P));
  dJ = to_side(p_.opening, Eigen::Matrix3d(dQ + dP));
  d2J = to_side(p_.opening, Eigen::Matrix3d(d2Q + d2P));
}

Eigen::Matrix3d DeployingSatellite::inertia_at_angle(double angle) const {
  Eigen::Matrix3d J, dJ, d2J;
  inertia_angle_derivatives(angle, J, dJ, d2J);
  return J;
}

InertiaSample DeployingSatellite::inertia(double t) const {
  const DeployProfile::Sample d = p_.deploy.at(t);
  InertiaSample out;
  out.angle = d.angle;
  out.angle_rate = d.rate;
  Eigen::Matrix3d dJ, d2J;
  inertia_angle_derivatives(d.angle, out.J, dJ, d2J);
  out.J_dot = dJ * d.rate;
  out.J_ddot = d2J * d.rate * d.rate + dJ * d.acceleration;
  // (A.2), seed L8600-8609 (1/2 of 1r_b2 for m1 = m2).
  out.cm_from_reference_half = p_.trailing_half_mass_kg / total_mass() * trailing_half_offset(d.angle);
  return out;
}

// Table 3.1, seed L3010-3014.
Eigen::Matrix3d table_3_1_inertia_bound() {
  Eigen::Matrix3d J;
  J << 2.8168e4, 0, -1.2477e4, 0, 5.4665e4, 0, -1.2477e4, 0, 4.8620e4;
  return J;
}

InertiaRateBounds deployment_inertia_rate_bounds(const DeployingSatellite& satellite, int samples) {
  const DeployProfile& d = satellite.params().deploy;
  InertiaRateBounds b;
  for (int k = 0; k < samples; ++k) {
    const InertiaSample J = satellite.inertia(d.start_s + d.duration_s * k / (samples - 1.0));
    b.J_d = std::max(b.J_d, symmetric_norm(J.J_dot));
    b.J_dd = std::max(b.J_dd, symmetric_norm(J.J_ddot));
  }
  return b;
}

// ---------------------------------------------------------------------------------------
// Environment
// ---------------------------------------------------------------------------------------

// (3.11), seed L2218.
Eigen::Vector3d gravity_gradient_torque(const OrbitParams& orbit, const Eigen::Matrix3d& R_bo, const Eigen::Matrix3d& J) {
  const Eigen::Vector3d nadir = R_bo.col(2);
  return 3 * orbit.orbit_rate_rad_s * orbit.orbit_rate_rad_s * nadir.cross(J * nadir);
}

// App. A.3, seed L8720-8750: P1, P2, P3 from the halves' CMs (so rho1 = [a/2 - x_b2/2, 0, -z_b2/2],
// rho2 = [x_b2/2 + (a/2) c, 0, z_b2/2 + (a/2) s], rho3 = [x_b2/2 + (b/2) s, 0, z_b2/2 - (b/2) c] in
// the printed geometry), mirrored for the zenith opening.
AeroFaces windward_faces(const DeployingSatellite& satellite, double angle) {
  const DeployingSatelliteParams& p = satellite.params();
  const PrintedGeometry g = printed_geometry(p.length_m, p.height_m, angle);
  const Eigen::Vector3d cm = p.trailing_half_mass_kg / satellite.total_mass() * g.r;  // (A.2)
  const Eigen::Vector3d b1 = -cm, b2 = g.r - cm;
  const double a = p.length_m, b = p.height_m, l = p.width_m;
  AeroFaces f;
  f.face[0] = {b1 + Eigen::Vector3d(a / 2, 0, 0), Eigen::Vector3d::UnitX(), b * l};
  f.face[1] = {b2 + g.R * Eigen::Vector3d(a / 2, 0, 0), g.R * Eigen::Vector3d::UnitX(), b * l};
  f.face[2] = {b2 + g.R * Eigen::Vector3d(0, 0, -b / 2), g.R * Eigen::Vector3d(0, 0, -1), a * l};
  for (AeroFace& face : f.face) {
    face.centre_m = to_side(p.opening, face.centre_m);
    face.normal = to_side(p.opening, face.normal);
  }
  return f;
}

// (3.9)-(3.10), (A.6)-(A.7), seed L2158-2197, L8776-8800.
Eigen::Vector3d aerodynamic_torque(const EnvironmentParams& env, const DeployingSatellite& satellite, double angle,
                                   const Eigen::Matrix3d& R_bo) {
  const double v0 = env.orbit.orbital_speed_m_s();
  const Eigen::Vector3d v_hat = R_bo.col(0);  // R_bo [v0 0 0]' / v0
  const double pressure = env.atmospheric_density_kg_m3 * v0 * v0;
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();
  for (const AeroFace& face : windward_faces(satellite, angle).face) {
    const double wetted = face.area_m2 * std::max(0.0, face.normal.dot(v_hat));
    torque += face.centre_m.cross(-pressure * wetted * v_hat);
  }
  return torque;
}

// (3.15), seed L2488.
Eigen::Vector3d geomagnetic_field_orbit(const EnvironmentParams& env, double t) {
  const OrbitParams& o = env.orbit;
  const double R = o.radius_m();
  const double phase = o.orbit_rate_rad_s * (t + o.time_since_ascending_node_at_start_s);
  const double si = std::sin(o.inclination_rad);
  return env.earth_dipole_T_m3 / (R * R * R) *
         Eigen::Vector3d(-si * std::cos(phase), std::cos(o.inclination_rad), -2 * si * std::sin(phase));
}

Eigen::Vector3d geomagnetic_field_body(const EnvironmentParams& env, double t, const Eigen::Matrix3d& R_bo) {
  return R_bo * geomagnetic_field_orbit(env, t);
}

// ---------------------------------------------------------------------------------------
// Actuators
// ---------------------------------------------------------------------------------------

// Seed L2290-2298.
Matrix34 wheel_distribution_matrix(const WheelPyramidParams& w) {
  const double ca = std::cos(w.alpha_rad), sa = std::sin(w.alpha_rad);
  const double cb = std::cos(w.beta_rad), sb = std::sin(w.beta_rad);
  Matrix34 A;
  A << ca * sb, -ca * sb, -ca * sb, ca * sb,  //
      sa * sb, sa * sb, -sa * sb, -sa * sb,    //
      cb, cb, cb, cb;
  return A;
}

// (3.12), seed L2343.
Matrix43 wheel_pseudo_inverse(const Matrix34& A_w) {
  return A_w.transpose() * (A_w * A_w.transpose()).inverse();
}

double deliverable_body_torque_box(const Matrix43& A_w_pinv, double wheel_torque_limit) {
  return wheel_torque_limit / A_w_pinv.cwiseAbs().rowwise().sum().maxCoeff();
}

Eigen::Vector3d wheel_momentum_body(const Matrix34& A_w, double spin_inertia, const Vector4& wheel_speed) {
  return A_w * (spin_inertia * wheel_speed);
}

double DcMotorParams::acr_gain_V_per_Nm() const {
  return 2 * kPi * current_loop_bandwidth_hz * resistance_ohm * acr_time_constant_s() / torque_constant_Nm_A;
}

DcMotorOutput DcMotorDrive::output(const DcMotorState& x, double torque_command, double) const {
  const double error = torque_command - p_.torque_constant_Nm_A * x.current_A;
  const double v_cmd = p_.acr_gain_V_per_Nm() * (error + x.integrator_Nms / p_.acr_time_constant_s());
  DcMotorOutput y;
  y.voltage_V = std::clamp(v_cmd, -p_.voltage_limit_V, p_.voltage_limit_V);
  y.saturated = std::abs(v_cmd) > p_.voltage_limit_V;
  y.current_A = x.current_A;
  y.torque_Nm = p_.torque_constant_Nm_A * x.current_A;
  return y;
}

// (3.13), seed L2372, and the loop of Fig. 3.5.
DcMotorState DcMotorDrive::derivative(const DcMotorState& x, double torque_command, double wheel_speed) const {
  const DcMotorOutput y = output(x, torque_command, wheel_speed);
  const double error = torque_command - y.torque_Nm;
  DcMotorState dx;
  dx.current_A =
      (y.voltage_V - p_.resistance_ohm * x.current_A - p_.velocity_constant_V_s * wheel_speed) / p_.inductance_H;
  const bool winding_up = y.saturated && sgn(error) == sgn(y.voltage_V);
  dx.integrator_Nms = (p_.acr_anti_windup && winding_up) ? 0.0 : error;
  return dx;
}

// Backward Euler of the ODE above, in substeps of at most `kMaxSubstep` (about six loop time
// constants, so a held command is tracked to ~1e-9 within one 10 ms plant step). Unsaturated the
// ODE is linear in (I, z): z1 = z0 + h e1, V1 = k_p (e1 + z1/t1), I1 (1 + h R/L) = I0 + (h/L)(V1 -
// k_me Omega). If |V1| > V_max the substep is redone with V = +-V_max (and z frozen while the
// error pushes into the limit).
DcMotorOutput DcMotorDrive::step(DcMotorState& x, double tau_c, double omega, double dt) const {
  constexpr double kMaxSubstep = 1e-3;
  const double R = p_.resistance_ohm, L = p_.inductance_H, kt = p_.torque_constant_Nm_A;
  const double ke = p_.velocity_constant_V_s, t1 = p_.acr_time_constant_s(), kp = p_.acr_gain_V_per_Nm();
  const int substeps = std::max(1, static_cast<int>(std::ceil(dt / kMaxSubstep)));
  const double h = dt / substeps, a = 1 + h / t1;
  DcMotorOutput y;
  for (int n = 0; n < substeps; ++n) {
    double I1 = (x.current_A + h / L * (kp * (a * tau_c + x.integrator_Nms / t1) - ke * omega)) /
                (1 + h * R / L + h / L * kp * a * kt);
    double z1 = x.integrator_Nms + h * (tau_c - kt * I1);
    double V1 = kp * (tau_c - kt * I1 + z1 / t1);
    y.saturated = std::abs(V1) > p_.voltage_limit_V;
    if (y.saturated) {
      V1 = sgn(V1) * p_.voltage_limit_V;
      I1 = (x.current_A + h / L * (V1 - ke * omega)) / (1 + h * R / L);
      const double e1 = tau_c - kt * I1;
      z1 = (p_.acr_anti_windup && sgn(e1) == sgn(V1)) ? x.integrator_Nms : x.integrator_Nms + h * e1;
    }
    x.current_A = I1;
    x.integrator_Nms = z1;
    y.voltage_V = V1;
  }
  y.current_A = x.current_A;
  y.torque_Nm = kt * x.current_A;
  return y;
}

double DcMotorDrive::max_torque(double wheel_speed) const {
  return p_.torque_constant_Nm_A * (p_.voltage_limit_V - p_.velocity_constant_V_s * wheel_speed) / p_.resistance_ohm;
}

double DcMotorDrive::min_torque(double wheel_speed) const {
  return p_.torque_constant_Nm_A * (-p_.voltage_limit_V - p_.velocity_constant_V_s * wheel_speed) / p_.resistance_ohm;
}

MagneticUnloading::MagneticUnloading(const MagneticUnloadingParams& params, const ReactionWheelParams& wheels)
    : p_(params), A_w_(wheel_distribution_matrix(wheels.pyramid)), J_w_(wheels.spin_inertia_kgm2) {}

// dH of (3.14), seed L2460-2470.
Eigen::Vector3d MagneticUnloading::excess_momentum(const Vector4& wheel_speed) const {
  return A_w_ * (J_w_ * wheel_speed - p_.nominal_momentum_Nms);
}

// (3.16), seed L2503; with it tau_u = M x B is (3.17), the part of -K_M dH perpendicular to B.
Eigen::Vector3d MagneticUnloading::dipole(const Vector4& wheel_speed, const Eigen::Vector3d& B) const {
  const double B2 = B.squaredNorm();
  if (B2 <= 0) return Eigen::Vector3d::Zero();
  Eigen::Vector3d M = -p_.gain / B2 * B.cross(excess_momentum(wheel_speed));
  const double largest = M.cwiseAbs().maxCoeff();
  if (largest > p_.dipole_limit_A_m2) M *= p_.dipole_limit_A_m2 / largest;
  return M;
}

}  // namespace ffsr::deploying
