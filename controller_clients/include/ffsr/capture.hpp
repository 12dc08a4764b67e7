// The Chapter 5 controllers (spec 05 §3-§4): the hybrid motion/force law on the joints, the
// base attitude law on the wheels, and the post-capture sliding-mode law on both. Each is a
// pure class (no I/O) that sees only the published state; the generic client runs each as
// its own process. The scenario's `target` gives the target's mass, inertia, grapple point,
// surface normal and contact stiffness, which the thesis assumes known (Assumption 5).
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Dense>

#include "ffsr/capture_model.hpp"
#include "ffsr/controller.hpp"
#include "ffsr/robot_model.hpp"
#include "ffsr/sliding_mode.hpp"

namespace ffsr {

/// A smooth pulse of peak `peak` over [0, T], zero outside, with value, rate and acceleration
/// continuous (the thesis's "smooth sinusoidal function", Fig 5.8):
///   x(t) = peak/2 (1 - cos(2 pi t / T)),  and its integral from 0.
struct Pulse {
  double value = 0, rate = 0, accel = 0, integral = 0;
  static Pulse at(double t, double peak, double duration);
};

/// Base attitude control with the reaction wheels (spec 05 §3.3): the feedback-linearising PD
/// (5.48) with the joint-1 reaction T~_B (published by the plant's joint-1 force/torque
/// sensing, `arm_on_base_torque_Nm`) as a known disturbance, and the wheel map (5.13)
/// tau_w = -tau~_B - w_B x h_w. Small-deviation form: Phi_S' = w_B (the thesis's (5.12)).
/// Wheels channel.
class CaptureBaseAttitude : public Controller {
 public:
  CaptureBaseAttitude(const Scenario& scenario, const ControllerSpec& spec);
  std::vector<std::string> channels() const override { return {"wheels"}; }
  void compute(const ControllerInput& in, ControllerOutput& out) override;
  /// The law itself, for a state; also used by tests.
  Eigen::VectorXd wheel_torques(const PlantSnapshot& s, Eigen::Vector3d* attitude_error = nullptr,
                                int* torques_clipped = nullptr) const;

 private:
  EulerSequence sequence_;
  Eigen::Vector3d kp_, kd_, goal_;
  Eigen::Matrix3d J_hat_;           // nominal base + wheels inertia (thesis J~)
  double b_factor_ = 1;             // nominal B / true B (gyroscopic term)
  Eigen::MatrixXd axes_, axes_pinv_;
  std::vector<double> spin_inertia_, limits_;
};

/// The hybrid motion/force law (spec 05 §3.2): the target-frame decomposition (5.33)-(5.41)
/// into a motion subspace (ta_t held, tv_ev -> 0) and a force subspace (tF_ef -> tF_efd),
/// the new inputs (5.43)-(5.44) and (5.46), and the torque law (5.32) tau_J = A_Ev alpha_v +
/// A_Ew beta_w + B_EE + J_FJ F_e. A_EE = A_J J_E^-1 is not literally invertible (J_E is 6 x
/// (n+3) and rank-deficient); the law is posed as: the joint torques that give the tip the
/// linear acceleration alpha_v and link n the angular acceleration beta_w on the task rows,
/// with the floating base responding through the nominal floating-base dynamics, the base
/// driven by the wheel torques the plant applied last step (what the saturated wheels
/// deliver, spec 05 §12) and the contact wrench known (measured, (5.32)'s J_FJ F_e).
/// Joints channel. With `loop` "motion" or "force" the law is split between two processes, the
/// design card's arm and force controllers: the torque law is linear in the task acceleration,
/// so "force" gives the torques of the force loop's part of alpha_v ((5.44), on the
/// `joint_force` channel) and "motion" those of the rest (on `joints`); the plant applies their
/// sum, which is the whole law to rounding (each clamps its own torques to the joint limits,
/// the plant the sum).
class CaptureHybrid : public Controller {
 public:
  enum class Loop { Both, Motion, Force };
  CaptureHybrid(const Scenario& scenario, const ControllerSpec& spec);
  std::vector<std::string> channels() const override {
    return {loop_ == Loop::Force ? kJointForceChannel : "joints"};
  }
  void compute(const ControllerInput& in, ControllerOutput& out) override;

 private:
  capture::FloatingBaseModel model_;
  capture::FloatingBaseData data_;
  Loop loop_ = Loop::Both;
  double a_factor_ = 1, b_factor_ = 1;
  bool printed_ = true;             // (5.41) as printed, or its exact form (spec 05 §12)
  double stiffness_ = 0;            // k_delta, the compliance C = 1/k_delta of (5.34)
  double pitch_ = 0;                // screw pitch when the thread is compensated, else 0
  double target_mass_ = 0;
  Eigen::Matrix3d target_inertia_;  // target frame
  Eigen::Vector3d a_t_, u_n_;       // grapple point, surface normal (target frame)
  Eigen::MatrixXd S_v_;             // 3 x m_v motion axes in the target frame
  double kp_v_, ki_v_, kd_f_, kp_f_, kp_w_, ki_w_;
  double force_peak_, force_duration_, spin_peak_, spin_duration_;
  std::vector<int> rows_;           // task rows of [a_tip; alpha_ee]
  std::vector<double> limits_;
  bool started_ = false;
  double t0_ = 0;
  Eigen::Matrix3d R_rel0_;          // EE orientation in the target frame at the start
};

/// Post-capture control (spec 05 §4): the Chapter 4 smoothed sliding-mode law (5.51) on the
/// updated model (the target merged into link n, (5.49)) in joint space q = [Phi_M; Phi_S],
/// tau = A_hat' tau*, with the ASMC gain k = f** + h* + alpha of (4.19)-(4.20), tracking the
/// desired motion planned at the switch from the measured state: joint rates decaying on a
/// cosine to zero, base rates on a linear ramp that ends at the desired attitude. The
/// boundary layer is step-consistent (implicit) and the torque allocation honours the wheel
/// limit (spec 05 §12). Joints and wheels.
class PostCaptureSmc : public Controller {
 public:
  PostCaptureSmc(const Scenario& scenario, const ControllerSpec& spec);
  std::vector<std::string> channels() const override { return {"joints", "wheels"}; }
  void compute(const ControllerInput& in, ControllerOutput& out) override;

  /// The planned post-capture trajectory at time t (after the plan): q_d, q_d', q_d''.
  struct Desired {
    Eigen::VectorXd q, q_dot, q_ddot;
  };
  Desired desired(double t) const;

 private:
  void plan(double t, const Eigen::VectorXd& q, const Eigen::VectorXd& q_dot);

  const Scenario& scenario_;
  double dt_;
  EulerSequence sequence_;
  double a_factor_ = 1, b_factor_ = 1;
  Eigen::VectorXd lambda_, alpha_, epsilon_;
  double pi_bar_, b2_, c2_, tau_max_;
  bool implicit_layer_ = true, aware_allocation_ = true;
  double joint_decay_s_, ramp_fallback_s_, ramp_max_s_;
  Eigen::Vector3d attitude_goal_;
  std::vector<double> joint_limits_, wheel_limits_;
  // The merged model, built at the first call from the relative pose of target and link n.
  std::unique_ptr<RobotModel> model_;
  std::unique_ptr<RobotWorkspace> ws_;
  std::unique_ptr<smc::AsmcWorkspace> aws_;
  smc::AsmcGains gains_;
  bool planned_ = false;
  double t0_ = 0;
  Eigen::VectorXd q0_, q0_dot_;
  Eigen::Vector3d ramp_len_;        // per base axis: length of its ramp (linear) or cubic (fallback), s
  std::vector<bool> ramp_is_linear_;
};

/// The updated model of (5.49) for a state after the rigid connection: the Chapter 4 model
/// with the target merged into link n at its measured pose (wheel masses at the base CM).
RobotModel make_post_capture_model(const Scenario& scenario, const PlantSnapshot& state);

std::unique_ptr<Controller> make_capture_base_attitude(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_capture_hybrid(const Scenario&, const ControllerSpec&);
std::unique_ptr<Controller> make_post_capture_smc(const Scenario&, const ControllerSpec&);

}  // namespace ffsr
