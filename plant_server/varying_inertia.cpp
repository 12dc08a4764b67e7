// The thesis-form spacecraft: one rigid body with J(t) (see varying_inertia.hpp).
#include "varying_inertia.hpp"

#include <cmath>
#include <stdexcept>

#include "environment.hpp"
#include "ffsr/deploying.hpp"

namespace ffsr {

namespace {

Eigen::Vector3d v3(const Vec3& v) { return {v[0], v[1], v[2]}; }

/// The attitude ᵃA from [a, b, c] about x, y, z in the scenario's sequence (as the multibody).
Eigen::Matrix3d attitude(const Vec3& abc, const std::string& sequence) {
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(abc[0], Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Ry = Eigen::AngleAxisd(abc[1], Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(abc[2], Eigen::Vector3d::UnitZ()).toRotationMatrix();
  if (sequence == "XYZ") return Rx * Ry * Rz;
  if (sequence == "ZYX") return Rz * Ry * Rx;
  throw std::invalid_argument("euler_sequence: expected \"XYZ\" or \"ZYX\", got \"" + sequence + "\"");
}

Eigen::Matrix3d central(const Vec3& principal) { return v3(principal).asDiagonal(); }

/// The parallel-axis term of a mass m at r from the reference point.
Eigen::Matrix3d steiner(double m, const Eigen::Vector3d& r) {
  return m * (r.squaredNorm() * Eigen::Matrix3d::Identity() - r * r.transpose());
}

constexpr int kQ = 0, kW = 4, kO = 7;  // offsets in the state: q, omega, Omega (then wheel angles)

}  // namespace

VaryingInertiaBody::VaryingInertiaBody(const Scenario& s) : scenario_(&s) {
  const RobotSpec& r = s.robot;
  if (!r.links.empty() || s.target) throw std::invalid_argument("plant.form varying_inertia: expected no arm and no target");
  for (const WheelSpec& w : r.wheels) {
    const Eigen::Vector3d a = v3(w.axis);
    if (!(a.norm() > 0)) throw std::invalid_argument("robot.wheels: axis must be non-zero");
    wheel_axis_.push_back(a.normalized());
    wheel_spin_inertia_.push_back(w.spin_inertia_kgm2);
  }
  if (s.plant.fixed_step_s > 0) step_s_ = s.plant.fixed_step_s;
  const std::size_t m = r.wheels.size();
  wheel_torque_.assign(m, 0.0);
  y_ = State::Zero(kO + 2 * static_cast<Eigen::Index>(m));
  const Eigen::Matrix3d R_GB = attitude(s.initial.base_attitude_rad, s.initial.euler_sequence);  // R_GO(0) = I
  const Eigen::Quaterniond q(R_GB);
  y_.segment<4>(kQ) << q.w(), q.x(), q.y(), q.z();
  Eigen::Vector3d w = v3(s.initial.base_angular_velocity_rad_s);
  if (s.initial.attitude_reference == "orbit") w += R_GB.transpose() * environment::orbit_rate_inertial(s.environment);
  y_.segment<3>(kW) = w;
  for (std::size_t k = 0; k < m; ++k) y_[kO + static_cast<Eigen::Index>(k)] = s.initial.wheel_speeds_rad_s.at(k);
}

std::vector<double> VaryingInertiaBody::wheel_speeds() const {
  std::vector<double> out(wheel_axis_.size());
  for (std::size_t k = 0; k < out.size(); ++k) out[k] = y_[kO + static_cast<Eigen::Index>(k)];
  return out;
}

void VaryingInertiaBody::set_inputs(const std::vector<double>& wheel_torque_Nm, const std::array<double, 3>& dipole_A_m2) {
  wheel_torque_ = wheel_torque_Nm;
  dipole_ = Eigen::Vector3d(dipole_A_m2[0], dipole_A_m2[1], dipole_A_m2[2]);
}

void VaryingInertiaBody::composite(const std::vector<double>& angles, Eigen::Matrix3d& J, Eigen::Vector3d& cm) const {
  const RobotSpec& r = scenario_->robot;
  // Every body: mass, CM from the base CM, central inertia (body axes).
  double M = r.base.mass_kg;
  Eigen::Vector3d first = Eigen::Vector3d::Zero();
  std::vector<std::pair<double, Eigen::Vector3d>> points;
  Eigen::Matrix3d sum_central = central(r.base.inertia_kgm2);
  points.emplace_back(r.base.mass_kg, Eigen::Vector3d::Zero());
  for (std::size_t k = 0; k < r.appendages.size(); ++k) {
    const AppendageSpec& a = r.appendages[k];
    const Eigen::Matrix3d R = Eigen::AngleAxisd(angles[k], v3(a.hinge_axis).normalized()).toRotationMatrix();
    const Eigen::Vector3d c = v3(a.hinge_from_base_com_m) + R * v3(a.com_from_hinge_m);
    sum_central += R * central(a.inertia_kgm2) * R.transpose();
    points.emplace_back(a.mass_kg, c);
    M += a.mass_kg;
    first += a.mass_kg * c;
  }
  for (std::size_t k = 0; k < r.wheels.size(); ++k) {
    const WheelSpec& w = r.wheels[k];
    const Eigen::Vector3d& u = wheel_axis_[k];
    sum_central += w.transverse_inertia_kgm2 * (Eigen::Matrix3d::Identity() - u * u.transpose()) +
                   w.spin_inertia_kgm2 * u * u.transpose();
    M += w.mass_kg;  // at the base CM
  }
  cm = first / M;
  J = sum_central;
  for (const auto& [m, c] : points) J += steiner(m, c - cm);
  double wheel_mass = 0;
  for (const WheelSpec& w : r.wheels) wheel_mass += w.mass_kg;
  J += steiner(wheel_mass, -cm);
}

VaryingInertiaBody::Inertia VaryingInertiaBody::inertia(double t) const {
  const auto& apps = scenario_->robot.appendages;
  std::vector<double> angles(apps.size()), rates(apps.size());
  for (std::size_t k = 0; k < apps.size(); ++k) {
    const environment::HingeSample h = environment::hinge_profile(apps[k].profile, t);
    angles[k] = h.angle;
    rates[k] = h.rate;
  }
  Inertia out;
  composite(angles, out.J, out.cm_from_base);
  // J' = sum_k (dJ/d delta_k) delta_k', the partials by central differences.
  out.J_dot.setZero();
  constexpr double kEps = 1e-6;
  for (std::size_t k = 0; k < apps.size(); ++k) {
    if (rates[k] == 0) continue;
    std::vector<double> up = angles, down = angles;
    up[k] += kEps;
    down[k] -= kEps;
    Eigen::Matrix3d Ju, Jd;
    Eigen::Vector3d c;
    composite(up, Ju, c);
    composite(down, Jd, c);
    out.J_dot += (Ju - Jd) / (2 * kEps) * rates[k];
  }
  return out;
}

VaryingInertiaBody::Torques VaryingInertiaBody::disturbance(double t, const Eigen::Matrix3d& R_GB,
                                                            const std::vector<double>& angles) const {
  const Scenario& s = *scenario_;
  Torques out;
  if (!s.environment.orbit) return out;
  // The same environment as the multibody's: every body's pose, in inertial axes.
  const RobotSpec& r = s.robot;
  Eigen::Matrix3d J;
  Eigen::Vector3d cm;
  composite(angles, J, cm);
  std::vector<environment::BodyPose> poses;
  auto add = [&](double mass, const Eigen::Vector3d& c_b, const Eigen::Matrix3d& R_b, const Eigen::Matrix3d& I_b,
                 const std::vector<FaceSpec>* faces) {
    environment::BodyPose p;
    p.mass = mass;
    p.cm_from_system_cm = R_GB * (c_b - cm);
    p.R_GB = R_GB * R_b;
    p.central_inertia = p.R_GB * I_b * p.R_GB.transpose();
    p.faces = faces;
    poses.push_back(p);
  };
  add(r.base.mass_kg, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(), central(r.base.inertia_kgm2), &r.base.faces);
  for (std::size_t k = 0; k < r.appendages.size(); ++k) {
    const AppendageSpec& a = r.appendages[k];
    const Eigen::Matrix3d R = Eigen::AngleAxisd(angles[k], v3(a.hinge_axis).normalized()).toRotationMatrix();
    add(a.mass_kg, v3(a.hinge_from_base_com_m) + R * v3(a.com_from_hinge_m), R, central(a.inertia_kgm2), &a.faces);
  }
  for (std::size_t k = 0; k < r.wheels.size(); ++k) {
    const Eigen::Vector3d& u = wheel_axis_[k];
    const WheelSpec& w = r.wheels[k];
    add(w.mass_kg, Eigen::Vector3d::Zero(), Eigen::Matrix3d::Identity(),
        w.transverse_inertia_kgm2 * (Eigen::Matrix3d::Identity() - u * u.transpose()) + w.spin_inertia_kgm2 * u * u.transpose(),
        nullptr);
  }
  const environment::Loads l = environment::loads(s.environment, t, poses);
  const Eigen::Vector3d B = R_GB.transpose() * environment::magnetic_field_inertial(s.environment, t);
  out.gravity_gradient = R_GB.transpose() * l.gravity_gradient;
  out.aerodynamic = R_GB.transpose() * l.aerodynamic;
  out.magnetic = dipole_.cross(B);
  return out;
}

VaryingInertiaBody::State VaryingInertiaBody::derivative(double t, const State& y) const {
  const Eigen::Quaterniond q(y[kQ], y[kQ + 1], y[kQ + 2], y[kQ + 3]);
  const Eigen::Matrix3d R_GB = q.normalized().toRotationMatrix();
  const Eigen::Vector3d w = y.segment<3>(kW);
  const std::size_t m = wheel_axis_.size();
  Eigen::Vector3d h = Eigen::Vector3d::Zero(), A_tau = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < m; ++k) {
    h += wheel_spin_inertia_[k] * y[kO + static_cast<Eigen::Index>(k)] * wheel_axis_[k];
    A_tau += wheel_torque_[k] * wheel_axis_[k];
  }
  const Inertia I = inertia(t);
  const auto& apps = scenario_->robot.appendages;
  std::vector<double> angles(apps.size());
  for (std::size_t k = 0; k < apps.size(); ++k) angles[k] = environment::hinge_profile(apps[k].profile, t).angle;
  const Eigen::Vector3d D = disturbance(t, R_GB, angles).total();
  // (3.8) with U = -A_w tau_wa - w x h.
  const Eigen::Vector3d rhs = -A_tau - w.cross(h) - I.J_dot * w - w.cross(I.J * w) + D;
  State dy = State::Zero(y.size());
  // q' = q (0, w) / 2 for the body-axes rate.
  const Eigen::Quaterniond qd = q * Eigen::Quaterniond(0, w.x(), w.y(), w.z());
  dy.segment<4>(kQ) << 0.5 * qd.w(), 0.5 * qd.x(), 0.5 * qd.y(), 0.5 * qd.z();
  dy.segment<3>(kW) = I.J.ldlt().solve(rhs);
  for (std::size_t k = 0; k < m; ++k) {
    const auto i = static_cast<Eigen::Index>(k);
    dy[kO + i] = wheel_torque_[k] / wheel_spin_inertia_[k];
    dy[kO + static_cast<Eigen::Index>(m) + i] = y[kO + i];
  }
  return dy;
}

void VaryingInertiaBody::advance_to(double t_s) {
  while (t_ < t_s) {
    const double h = std::min(step_s_, t_s - t_);
    const double t_next = h < step_s_ ? t_s : t_ + h;
    const State k1 = derivative(t_, y_);
    const State k2 = derivative(t_ + h / 2, y_ + h / 2 * k1);
    const State k3 = derivative(t_ + h / 2, y_ + h / 2 * k2);
    const State k4 = derivative(t_ + h, y_ + h * k3);
    y_ += h / 6 * (k1 + 2 * k2 + 2 * k3 + k4);
    y_.segment<4>(kQ).normalize();
    t_ = t_s - t_next < 1e-12 ? t_s : t_next;
  }
}

PlantSnapshot VaryingInertiaBody::snapshot() const {
  const Scenario& s = *scenario_;
  PlantSnapshot p;
  const Eigen::Quaterniond q(y_[kQ], y_[kQ + 1], y_[kQ + 2], y_[kQ + 3]);
  const Eigen::Matrix3d R_GB = q.toRotationMatrix();
  const Eigen::Vector3d w = y_.segment<3>(kW);
  const Inertia I = inertia(t_);
  p.base_quaternion = {q.w(), q.x(), q.y(), q.z()};
  const Eigen::Vector3d base = -R_GB * I.cm_from_base;  // the system CM stays at the origin
  p.base_position_m = {base[0], base[1], base[2]};
  const Eigen::Vector3d w_G = R_GB * w;
  p.base_angular_velocity_rad_s = {w_G[0], w_G[1], w_G[2]};
  const Eigen::Vector3d v = w_G.cross(base);  // the CM's drift along the hinge is left out (thesis form)
  p.base_linear_velocity_m_s = {v[0], v[1], v[2]};
  const std::size_t m = wheel_axis_.size();
  Eigen::Vector3d h = Eigen::Vector3d::Zero();
  double wheel_energy = 0;
  for (std::size_t k = 0; k < m; ++k) {
    const double Om = y_[kO + static_cast<Eigen::Index>(k)];
    p.wheel_speeds_rad_s.push_back(Om);
    p.wheel_angles_rad.push_back(y_[kO + static_cast<Eigen::Index>(m + k)]);
    h += wheel_spin_inertia_[k] * Om * wheel_axis_[k];
    wheel_energy += 0.5 * wheel_spin_inertia_[k] * Om * Om;
  }
  const Eigen::Vector3d H = R_GB * (I.J * w + h);
  p.angular_momentum_Nms = {H[0], H[1], H[2]};
  p.kinetic_energy_J = 0.5 * w.dot(I.J * w) + w.dot(h) + wheel_energy;
  p.max_body_angular_momentum_Nms = H.norm();

  p.has_spacecraft = true;
  const Eigen::Matrix3d R_OB = environment::orbit_to_inertial(s.environment, t_).transpose() * R_GB;
  Eigen::Quaterniond q_OB(R_OB);
  if (q_OB.w() < 0) q_OB.coeffs() *= -1;
  p.orbit_quaternion = {q_OB.w(), q_OB.x(), q_OB.y(), q_OB.z()};
  const Eigen::Vector3d e = deploying::euler_321_from_rotation(R_OB.transpose());
  p.orbit_euler_321_rad = {e[0], e[1], e[2]};
  const Eigen::Vector3d w_ob = w - R_GB.transpose() * environment::orbit_rate_inertial(s.environment);
  p.orbit_angular_velocity_rad_s = {w_ob[0], w_ob[1], w_ob[2]};
  std::vector<double> angles;
  for (const AppendageSpec& a : s.robot.appendages) {
    const environment::HingeSample hs = environment::hinge_profile(a.profile, t_);
    p.hinge_angles_rad.push_back(hs.angle);
    p.hinge_rates_rad_s.push_back(hs.rate);
    angles.push_back(hs.angle);
  }
  p.inertia_kgm2 = {I.J(0, 0), I.J(1, 1), I.J(2, 2), I.J(0, 1), I.J(0, 2), I.J(1, 2)};
  p.cm_from_base_m = {I.cm_from_base[0], I.cm_from_base[1], I.cm_from_base[2]};
  const Eigen::Vector3d B = R_GB.transpose() * environment::magnetic_field_inertial(s.environment, t_);
  p.magnetic_field_T = {B[0], B[1], B[2]};
  const Torques D = disturbance(t_, R_GB, angles);
  p.gravity_gradient_torque_Nm = {D.gravity_gradient[0], D.gravity_gradient[1], D.gravity_gradient[2]};
  p.aerodynamic_torque_Nm = {D.aerodynamic[0], D.aerodynamic[1], D.aerodynamic[2]};
  p.magnetic_torque_Nm = {D.magnetic[0], D.magnetic[1], D.magnetic[2]};
  return p;
}

}  // namespace ffsr
