// The two baseline laws of the lockstep runtime: a base-attitude PD on the reaction
// wheels and a joint-space PD on the arm. The thesis's coordination controllers plug in
// beside them through the same interface.
#include <Eigen/Dense>
#include <cmath>

#include "ffsr/controller.hpp"

namespace ffsr {
namespace {

Eigen::Quaterniond quaternion_from_euler(const std::vector<double>& rpy, const std::string& sequence) {
  const Eigen::AngleAxisd rx(rpy[0], Eigen::Vector3d::UnitX()), ry(rpy[1], Eigen::Vector3d::UnitY()),
      rz(rpy[2], Eigen::Vector3d::UnitZ());
  return sequence == "ZYX" ? Eigen::Quaterniond(rz * ry * rx) : Eigen::Quaterniond(rx * ry * rz);
}

/// Holds the base attitude at a goal with the wheels: base torque u = -Kp e - Kd w (base
/// frame, e the rotation vector of the attitude error), realised by motor torques whose
/// reaction on the base is u.
class AttitudePd : public Controller {
 public:
  AttitudePd(const Scenario& scenario, const ControllerSpec& spec) {
    ParamReader p(scenario, spec);
    p.only({"kp", "kd", "goal_rad"});
    kp_ = Eigen::Map<const Eigen::Vector3d>(p.vector("kp", 3).data());
    kd_ = Eigen::Map<const Eigen::Vector3d>(p.vector("kd", 3).data());
    goal_ = quaternion_from_euler(p.vector("goal_rad", 3, {0, 0, 0}), scenario.initial.euler_sequence);
    const auto& wheels = scenario.robot.wheels;
    Eigen::Matrix3Xd axes(3, wheels.size());
    for (size_t i = 0; i < wheels.size(); ++i) axes.col(i) = Eigen::Vector3d(wheels[i].axis.data());
    // Base torque = -axes * tau_wheels, so tau_wheels = -pinv(axes) * u.
    allocation_ = -axes.completeOrthogonalDecomposition().pseudoInverse();
    if (axes.fullPivLu().rank() < 3) p.fail("kp", "wheel axes spanning 3-D (robot.wheels)", "a rank-deficient set");
  }
  std::vector<std::string> channels() const override { return {"wheels"}; }
  void compute(const ControllerInput& in, ControllerOutput& out) override {
    const auto& s = *in.plant;
    const Eigen::Quaterniond q(s.base_quaternion[0], s.base_quaternion[1], s.base_quaternion[2], s.base_quaternion[3]);
    Eigen::Quaterniond err = goal_.conjugate() * q;  // goal frame -> base frame
    if (err.w() < 0) err.coeffs() *= -1;             // shortest way round
    const Eigen::AngleAxisd aa(err);
    const Eigen::Vector3d e = aa.angle() * aa.axis();
    const Eigen::Vector3d w_body = q.conjugate() * Eigen::Vector3d(s.base_angular_velocity_rad_s.data());
    const Eigen::Vector3d u = -(kp_.cwiseProduct(e) + kd_.cwiseProduct(w_body));
    const Eigen::VectorXd tau = allocation_ * u;
    out.set("wheels", std::vector<double>(tau.data(), tau.data() + tau.size()));
    out.diagnostics = {{"attitude_error {rad}", aa.angle()}};
  }

 private:
  Eigen::Vector3d kp_, kd_;
  Eigen::Quaterniond goal_;
  Eigen::MatrixXd allocation_;
};

/// Joint-space PD: tau = Kp (q_goal - q) - Kd q_dot.
class JointPd : public Controller {
 public:
  JointPd(const Scenario& scenario, const ControllerSpec& spec) {
    ParamReader p(scenario, spec);
    p.only({"kp", "kd", "goal_rad"});
    const size_t n = scenario.robot.links.size();
    kp_ = p.vector("kp", n);
    kd_ = p.vector("kd", n);
    goal_ = p.vector("goal_rad", n);
  }
  std::vector<std::string> channels() const override { return {"joints"}; }
  void compute(const ControllerInput& in, ControllerOutput& out) override {
    const auto& s = *in.plant;
    std::vector<double> tau(goal_.size());
    double max_error = 0;
    for (size_t i = 0; i < tau.size(); ++i) {
      const double e = goal_[i] - s.joint_angles_rad[i];
      tau[i] = kp_[i] * e - kd_[i] * s.joint_rates_rad_s[i];
      max_error = std::max(max_error, std::abs(e));
    }
    out.set("joints", std::move(tau));
    out.diagnostics = {{"max_joint_error {rad}", max_error}};
  }

 private:
  std::vector<double> kp_, kd_, goal_;
};

}  // namespace

std::unique_ptr<Controller> make_attitude_pd(const Scenario& s, const ControllerSpec& c) { return std::make_unique<AttitudePd>(s, c); }
std::unique_ptr<Controller> make_joint_pd(const Scenario& s, const ControllerSpec& c) { return std::make_unique<JointPd>(s, c); }

}  // namespace ffsr
