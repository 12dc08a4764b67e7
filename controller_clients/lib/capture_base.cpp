// Base attitude control with reaction wheels during capture (spec 05 §3.3, seed L7305-7334).
#include <cmath>

#include "ffsr/capture.hpp"

namespace ffsr {
namespace {
constexpr double kPi = 3.14159265358979323846;
double wrap(double a) { return std::remainder(a, 2 * kPi); }
}  // namespace

Pulse Pulse::at(double t, double peak, double duration) {
  Pulse p;
  if (!(duration > 0) || t <= 0) return p;
  const double w = 2 * kPi / duration;
  if (t >= duration) {
    p.integral = 0.5 * peak * duration;
    return p;
  }
  p.value = 0.5 * peak * (1 - std::cos(w * t));
  p.rate = 0.5 * peak * w * std::sin(w * t);
  p.accel = 0.5 * peak * w * w * std::cos(w * t);
  p.integral = 0.5 * peak * (t - std::sin(w * t) / w);
  return p;
}

CaptureBaseAttitude::CaptureBaseAttitude(const Scenario& scenario, const ControllerSpec& spec) {
  ParamReader p(scenario, spec);
  p.only({"kp", "kd", "goal_rad", "model_A_factor", "model_B_factor"});
  sequence_ = euler_sequence_from_string(scenario.initial.euler_sequence);
  kp_ = Eigen::Map<const Eigen::Vector3d>(p.vector("kp", 3).data());  // K_BP
  kd_ = Eigen::Map<const Eigen::Vector3d>(p.vector("kd", 3).data());  // K_BD
  goal_ = Eigen::Map<const Eigen::Vector3d>(p.vector("goal_rad", 3, {0, 0, 0}).data());
  const double a = p.scalar("model_A_factor", 1.0);
  b_factor_ = p.scalar("model_B_factor", 1.0);
  if (!(a > 0) || !(b_factor_ > 0)) p.fail("model_A_factor", "positive model factors", "a non-positive one");
  const capture::FloatingBaseModel model = capture::make_floating_base_model(scenario.robot);
  J_hat_ = a * model.base_with_wheels_inertia();
  const auto& wheels = scenario.robot.wheels;
  axes_.resize(3, static_cast<Eigen::Index>(wheels.size()));
  for (std::size_t k = 0; k < wheels.size(); ++k) {
    axes_.col(static_cast<Eigen::Index>(k)) = Eigen::Vector3d(wheels[k].axis.data()).normalized();
    spin_inertia_.push_back(a * wheels[k].spin_inertia_kgm2);
    limits_.push_back(wheels[k].torque_limit_Nm);
  }
  if (axes_.fullPivLu().rank() < 3) p.fail("kp", "wheel axes spanning 3-D (robot.wheels)", "a rank-deficient set");
  axes_pinv_ = axes_.completeOrthogonalDecomposition().pseudoInverse();
}

Eigen::VectorXd CaptureBaseAttitude::wheel_torques(const PlantSnapshot& s, Eigen::Vector3d* attitude_error, int* torques_clipped) const {
  const Eigen::Matrix3d R0 = capture::rotation_from_quaternion(s.base_quaternion);
  const Eigen::Vector3d w_B = R0.transpose() * capture::to_eigen(s.base_angular_velocity_rad_s);  // base frame
  Eigen::Vector3d e = attitude_from_quaternion(sequence_, s.base_quaternion) - goal_;
  for (int i = 0; i < 3; ++i) e(i) = wrap(e(i));
  // The joint-1 reaction on the base, base frame: the disturbance T~_B of (5.11), measured.
  const Eigen::Vector3d T_B = R0.transpose() * capture::to_eigen(s.arm_on_base_torque_Nm);
  // Wheel momentum h_w = integral of tau_w (5.13): the wheels' absolute spin momentum.
  Eigen::Vector3d h_w = Eigen::Vector3d::Zero();
  for (int k = 0; k < axes_.cols(); ++k)
    h_w += spin_inertia_[k] * (s.wheel_speeds_rad_s[k] + axes_.col(k).dot(w_B)) * axes_.col(k);
  // (5.47)-(5.48): Upsilon_B = Phi_S' x J~ Phi_S' - T~_B (D~_B unknown: 0), set point Phi_Sd.
  const Eigen::Vector3d upsilon = b_factor_ * w_B.cross(J_hat_ * w_B) - T_B;
  const Eigen::Vector3d tau_B = upsilon + J_hat_ * (-kd_.cwiseProduct(w_B) - kp_.cwiseProduct(e));
  // (5.13) tau~_B = -tau_w - w_B x h_w  =>  tau_w = -tau~_B - w_B x h_w.
  const Eigen::Vector3d tau_w = -tau_B - w_B.cross(h_w);
  Eigen::VectorXd tau = axes_pinv_ * tau_w;
  const int clipped = clip_to_limits(tau.data(), limits_);
  if (attitude_error) *attitude_error = e;
  if (torques_clipped) *torques_clipped = clipped;
  return tau;
}

void CaptureBaseAttitude::compute(const ControllerInput& in, ControllerOutput& out) {
  Eigen::Vector3d e;
  int clipped = 0;
  const Eigen::VectorXd tau = wheel_torques(*in.plant, &e, &clipped);
  out.set("wheels", std::vector<double>(tau.data(), tau.data() + tau.size()));
  out.diagnostics = {{"attitude_error_roll {rad}", e(0)}, {"attitude_error_pitch {rad}", e(1)},
                     {"attitude_error_yaw {rad}", e(2)}, {"torques_clipped {1}", static_cast<double>(clipped)}};
}

std::unique_ptr<Controller> make_capture_base_attitude(const Scenario& s, const ControllerSpec& c) {
  return std::make_unique<CaptureBaseAttitude>(s, c);
}

}  // namespace ffsr
