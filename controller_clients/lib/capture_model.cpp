#include "ffsr/capture_model.hpp"

#include <cmath>
#include <stdexcept>

namespace ffsr::capture {
namespace {

Eigen::Vector3d vec(const Vec3& v) { return Eigen::Vector3d(v[0], v[1], v[2]); }

Eigen::Matrix3d axis_rotation(const Eigen::Vector3d& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis).toRotationMatrix();
}

}  // namespace

Eigen::Vector3d to_eigen(const std::array<double, 3>& a) { return Eigen::Vector3d(a[0], a[1], a[2]); }

Eigen::Matrix3d rotation_from_quaternion(const std::array<double, 4>& q) {
  return Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized().toRotationMatrix();
}

Eigen::Vector3d rotation_vector(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

Eigen::Matrix3d FloatingBaseModel::base_with_wheels_inertia() const {
  Eigen::Matrix3d J = base_inertia_kgm2;
  for (const Wheel& w : wheels) J += w.transverse_inertia_kgm2 * (Eigen::Matrix3d::Identity() - w.axis * w.axis.transpose());
  return J;
}

FloatingBaseModel make_floating_base_model(const RobotSpec& robot) {
  if (robot.links.empty()) throw std::invalid_argument("robot: at least one link is required");
  FloatingBaseModel m;
  m.base_mass_kg = robot.base.mass_kg;
  for (const WheelSpec& w : robot.wheels) m.base_mass_kg += w.mass_kg;
  m.base_inertia_kgm2 = vec(robot.base.inertia_kgm2).asDiagonal();
  m.joint1_from_com_m = vec(robot.base.joint1_from_com_m);
  for (const LinkSpec& l : robot.links) {
    FloatingBaseModel::Link link;
    link.mass_kg = l.mass_kg;
    link.inertia_kgm2 = vec(l.inertia_kgm2).asDiagonal();
    link.axis = vec(l.joint_axis).normalized();
    link.a_m = vec(l.com_from_joint_m);
    link.b_m = vec(l.distal_from_com_m);
    m.links.push_back(link);
  }
  for (const WheelSpec& w : robot.wheels) {
    FloatingBaseModel::Wheel wheel;
    wheel.axis = vec(w.axis).normalized();
    wheel.spin_inertia_kgm2 = w.spin_inertia_kgm2;
    wheel.transverse_inertia_kgm2 = w.transverse_inertia_kgm2;
    m.wheels.push_back(wheel);
  }
  return m;
}

FloatingBaseData::FloatingBaseData(const FloatingBaseModel& model) {
  const int n = model.n(), m = model.m(), nu = model.nu(), nb = 1 + n + m;
  u = Eigen::VectorXd::Zero(nu);
  R.assign(n, Eigen::Matrix3d::Identity());
  joint.assign(n, Eigen::Vector3d::Zero());
  axis.assign(n, Eigen::Vector3d::Zero());
  com.assign(n, Eigen::Vector3d::Zero());
  J_tip = Eigen::MatrixXd::Zero(3, nu);
  J_ee_angular = Eigen::MatrixXd::Zero(3, nu);
  M = Eigen::MatrixXd::Zero(nu, nu);
  c = Eigen::VectorXd::Zero(nu);
  Jw.assign(nb, Eigen::MatrixXd::Zero(3, nu));
  Jv.assign(nb, Eigen::MatrixXd::Zero(3, nu));
  w.assign(nb, Eigen::Vector3d::Zero());
  a_bias.assign(nb, Eigen::Vector3d::Zero());
  alpha_bias.assign(nb, Eigen::Vector3d::Zero());
  I_world.assign(nb, Eigen::Matrix3d::Zero());
  mass.assign(nb, 0.0);
}

void evaluate(const FloatingBaseModel& model, FloatingBaseData& d, const PlantSnapshot& s) {
  const int n = model.n(), m = model.m(), nu = model.nu();
  if (static_cast<int>(s.joint_angles_rad.size()) != n || static_cast<int>(s.wheel_speeds_rad_s.size()) != m)
    throw std::invalid_argument("capture model: the state does not match the robot");
  d.R0 = rotation_from_quaternion(s.base_quaternion);
  d.base_com = to_eigen(s.base_position_m);
  const Eigen::Vector3d w0 = to_eigen(s.base_angular_velocity_rad_s);
  d.u.segment<3>(0) = w0;
  d.u.segment<3>(3) = to_eigen(s.base_linear_velocity_m_s);
  for (int i = 0; i < n; ++i) d.u(6 + i) = s.joint_rates_rad_s[i];
  for (int k = 0; k < m; ++k) d.u(6 + n + k) = s.wheel_speeds_rad_s[k];

  // Body 0: the base (with the wheels' masses at its CM).
  for (auto& J : d.Jw) J.setZero();
  for (auto& J : d.Jv) J.setZero();
  d.Jw[0].block<3, 3>(0, 0).setIdentity();
  d.Jv[0].block<3, 3>(0, 3).setIdentity();
  d.w[0] = w0;
  d.a_bias[0].setZero();
  d.alpha_bias[0].setZero();
  d.mass[0] = model.base_mass_kg;
  d.I_world[0] = d.R0 * model.base_inertia_kgm2 * d.R0.transpose();

  // The chain: origin o (joint i), its velocity and bias acceleration (u' = 0).
  Eigen::Matrix3d R_parent = d.R0;
  Eigen::Vector3d o_parent = d.base_com, vo_parent = d.u.segment<3>(3), ao_parent = Eigen::Vector3d::Zero();
  Eigen::Vector3d w_parent = w0, alpha_parent = Eigen::Vector3d::Zero();
  Eigen::Vector3d offset = model.joint1_from_com_m;  // parent frame: parent origin -> this joint
  Eigen::MatrixXd Jo = Eigen::MatrixXd::Zero(3, nu);  // Jacobian of the current origin
  Eigen::MatrixXd Jw_parent = d.Jw[0];
  Jo.block<3, 3>(0, 3).setIdentity();
  for (int i = 0; i < n; ++i) {
    const FloatingBaseModel::Link& L = model.links[i];
    const Eigen::Vector3d r = R_parent * offset;  // parent origin -> joint i
    const Eigen::Vector3d o = o_parent + r;
    const Eigen::Vector3d vo = vo_parent + w_parent.cross(r);
    const Eigen::Vector3d ao = ao_parent + alpha_parent.cross(r) + w_parent.cross(w_parent.cross(r));
    Jo -= skew(r) * Jw_parent;  // v_o = v_parent + w_parent x r
    const Eigen::Vector3d z = R_parent * L.axis;
    const double rate = d.u(6 + i);
    d.R[i] = R_parent * axis_rotation(L.axis, s.joint_angles_rad[i]);
    d.joint[i] = o;
    d.axis[i] = z;
    const int b = 1 + i;
    d.Jw[b] = Jw_parent;
    d.Jw[b].col(6 + i) += z;
    d.w[b] = w_parent + z * rate;
    d.alpha_bias[b] = alpha_parent + w_parent.cross(z * rate);
    const Eigen::Vector3d rho = d.R[i] * L.a_m;
    d.com[i] = o + rho;
    d.Jv[b] = Jo - skew(rho) * d.Jw[b];
    d.a_bias[b] = ao + d.alpha_bias[b].cross(rho) + d.w[b].cross(d.w[b].cross(rho));
    d.mass[b] = L.mass_kg;
    d.I_world[b] = d.R[i] * L.inertia_kgm2 * d.R[i].transpose();
    if (i + 1 == n) {
      const Eigen::Vector3d to_tip = d.R[i] * (L.a_m + L.b_m);
      d.tip = o + to_tip;
      d.tip_velocity = vo + d.w[b].cross(to_tip);
      d.J_tip = Jo - skew(to_tip) * d.Jw[b];
      d.tip_bias_acceleration = ao + d.alpha_bias[b].cross(to_tip) + d.w[b].cross(d.w[b].cross(to_tip));
      d.J_ee_angular = d.Jw[b];
      d.ee_bias_angular_acceleration = d.alpha_bias[b];
      d.ee_angular_velocity = d.w[b];
    }
    R_parent = d.R[i];
    o_parent = o;
    vo_parent = vo;
    ao_parent = ao;
    w_parent = d.w[b];
    alpha_parent = d.alpha_bias[b];
    Jw_parent = d.Jw[b];
    offset = L.a_m + L.b_m;
  }
  // Wheels: at the base CM, spinning relative to the base.
  for (int k = 0; k < m; ++k) {
    const FloatingBaseModel::Wheel& W = model.wheels[k];
    const int b = 1 + n + k;
    const Eigen::Vector3d a = d.R0 * W.axis;
    d.Jw[b] = d.Jw[0];
    d.Jw[b].col(6 + n + k) += a;
    d.Jv[b].setZero();  // its mass is in the base's
    d.w[b] = w0 + a * d.u(6 + n + k);
    d.alpha_bias[b] = w0.cross(a * d.u(6 + n + k));
    d.a_bias[b].setZero();
    d.mass[b] = 0;
    const Eigen::Matrix3d I_body = W.transverse_inertia_kgm2 * (Eigen::Matrix3d::Identity() - W.axis * W.axis.transpose()) +
                                   W.spin_inertia_kgm2 * W.axis * W.axis.transpose();
    d.I_world[b] = d.R0 * I_body * d.R0.transpose();
  }

  // M = sum m Jv'Jv + Jw' I Jw;  c = sum m Jv' a_bias + Jw' (I alpha_bias + w x I w).
  d.M.setZero();
  d.c.setZero();
  for (std::size_t b = 0; b < d.Jw.size(); ++b) {
    d.M.noalias() += d.mass[b] * d.Jv[b].transpose() * d.Jv[b] + d.Jw[b].transpose() * d.I_world[b] * d.Jw[b];
    d.c.noalias() += d.mass[b] * d.Jv[b].transpose() * d.a_bias[b] +
                     d.Jw[b].transpose() * (d.I_world[b] * d.alpha_bias[b] + d.w[b].cross(d.I_world[b] * d.w[b]));
  }
}

Eigen::VectorXd tip_generalized_force(const FloatingBaseData& d, const Eigen::Vector3d& force, const Eigen::Vector3d& torque) {
  return d.J_tip.transpose() * force + d.J_ee_angular.transpose() * torque;
}

Eigen::VectorXd forward_dynamics(const FloatingBaseData& d, const Eigen::VectorXd& Q) { return d.M.ldlt().solve(Q - d.c); }

}  // namespace ffsr::capture
