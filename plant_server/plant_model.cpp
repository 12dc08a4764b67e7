// The Simbody plant: the free-floating space robot of the thesis (Table 4.1, spec 04 §1.3;
// Tables 5.1/5.4): a free base (body 0), reaction wheels pinned at the base CM, and a serial
// arm of pin joints; and, for Chapter 5, an optional free-floating target that the
// end-effector tip touches (spec 05 §2.4) and that the rigid connection merges into the last
// link (spec 05 §7). No gravity. Without a disturbance the only external action is none:
// linear and angular momentum are conserved; the contact forces are internal.
//
// Never `using namespace SimTK;`: SimTK's catch-all comparison operators break Eigen
// templates elsewhere in the project, so every Simbody name is spelled SimTK::.

// Simbody first, with NDEBUG undefined: Debian's libsimbody 3.7 is built without NDEBUG,
// and some Simbody classes change layout with it (StateImpl.h's CacheEntryInfo has debug
// members under #ifndef NDEBUG; the library exports recordPrerequisiteVersions()). Compiling this file with -DNDEBUG (CMake Release) makes
// the library and the inline code compiled here disagree on that layout: a segfault in
// realizeTopology(). So the Simbody headers must always be seen as the library saw them.
#ifdef NDEBUG
#define FFSR_PLANT_RESTORE_NDEBUG
#undef NDEBUG
#endif
#include <Simbody.h>
#ifdef FFSR_PLANT_RESTORE_NDEBUG
#define NDEBUG
#undef FFSR_PLANT_RESTORE_NDEBUG
#endif

#include "plant_model.hpp"

#include "environment.hpp"
#include "varying_inertia.hpp"
#include "ffsr/deploying.hpp"
#include "ffsr/protocol.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>

namespace ffsr {

namespace {

/// Fraction of the base mass lent to a massless wheel (see World::build).
constexpr double kBorrowedWheelMass = 1e-9;
constexpr double kTwoPi = 6.283185307179586476925;

SimTK::Vec3 to_vec3(const Vec3& v) { return SimTK::Vec3(v[0], v[1], v[2]); }

std::array<double, 3> to_array(const SimTK::Vec3& v) { return {v[0], v[1], v[2]}; }

std::array<double, 4> to_quaternion(const SimTK::Rotation& R) {
  const SimTK::Quaternion q = R.convertRotationToQuaternion();  // w >= 0
  return {q[0], q[1], q[2], q[3]};
}

/// A rotation whose Z axis is `axis` (given in the frame the rotation is expressed in).
/// A Pin mobilizer always turns about the Z axis of its F and M frames, so this is how a
/// joint or wheel axis is pointed. For an axis already along +Z this is the identity.
SimTK::Rotation z_onto(const Vec3& axis, const std::string& what) {
  const SimTK::Vec3 a = to_vec3(axis);
  if (!(a.norm() > 0)) throw std::invalid_argument(what + ": axis must be non-zero");
  return SimTK::Rotation(SimTK::UnitVec3(a), SimTK::ZAxis);
}

/// Attitude ᵃA from [roll, pitch, yaw] = [a, b, c] about body x, y, z (spec 04 §1.4).
SimTK::Rotation base_attitude(const Vec3& abc, const std::string& sequence) {
  const SimTK::Rotation Rx(abc[0], SimTK::XAxis), Ry(abc[1], SimTK::YAxis), Rz(abc[2], SimTK::ZAxis);
  if (sequence == "XYZ") return Rx * Ry * Rz;  // intrinsic X-Y'-Z'' (the spec's default)
  if (sequence == "ZYX") return Rz * Ry * Rx;  // intrinsic Z-Y'-X''
  throw std::invalid_argument("euler_sequence: expected \"XYZ\" or \"ZYX\", got \"" + sequence + "\"");
}

SimTK::Integrator* make_integrator(const SimTK::System& system, IntegratorKind kind) {
  switch (kind) {
    case IntegratorKind::RungeKuttaMerson: return new SimTK::RungeKuttaMersonIntegrator(system);
    case IntegratorKind::RungeKuttaFeldberg: return new SimTK::RungeKuttaFeldbergIntegrator(system);
    case IntegratorKind::RungeKutta3: return new SimTK::RungeKutta3Integrator(system);
    case IntegratorKind::Verlet: return new SimTK::VerletIntegrator(system);
    case IntegratorKind::SemiExplicitEuler2: return new SimTK::SemiExplicitEuler2Integrator(system);
    case IntegratorKind::ExplicitEuler: return new SimTK::ExplicitEulerIntegrator(system);
  }
  throw std::invalid_argument("unknown integrator kind");
}

void check_size(const std::vector<double>& v, std::size_t n, const char* what) {
  if (v.size() != n)
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(n) + " values, got " +
                                std::to_string(v.size()));
}

/// The contact between the end-effector tip and the target at one instant (spec 05 §2.4).
struct ContactEval {
  SimTK::Vec3 force_on_target{0};    // thesis aF_e, applied at the tip's location
  SimTK::Vec3 torque_on_target{0};   // friction couple on the target (the EE feels the opposite)
  SimTK::Vec3 tip{0};                // where the force acts, ground
  double normal_force = 0;           // f_n, negative = pushing
  double penetration = 0;            // tip depth below the surface (negative: a gap)
  double insertion = 0;              // screw h
  double rotation = 0;               // screw dtheta
  double rotation_rate = 0;          // screw dtheta'
  double potential_energy = 0;
};

/// The thesis's contact laws as a Simbody force element: the unilateral spring (5.19)-(5.23)
/// and the threaded screw (5.52)-(5.56). The force acts on the target at the point coincident
/// with the tip, and its reaction on the tip, so the pair is collinear and the momentum
/// stays exactly conserved (the thesis applies it at ta_t; they differ by the tip's offset
/// from that point, of the order of the tracking error). The screw's relative rotation
/// dtheta is a continuous state variable (a Z of the force subsystem), integrated with q, u.
class ContactForceImpl : public SimTK::Force::Custom::Implementation {
 public:
  ContactForceImpl(const SimTK::GeneralForceSubsystem& forces, const SimTK::MobilizedBody& link,
                   const SimTK::Vec3& tip_station, const SimTK::MobilizedBody& target, const TargetSpec& spec)
      : forces_(forces), link_(link), tip_(tip_station), target_(target), spec_(spec.contact),
        a_t_(to_vec3(spec.grapple_point_m)), u_n_(to_vec3(spec.surface_normal)) {}

  bool is_screw() const { return spec_.model == ContactSpec::Model::Screw; }

  void realizeTopology(SimTK::State& state) const override {
    if (is_screw()) z_ = state.allocateZ(forces_.getMySubsystemIndex(), SimTK::Vector(1, 0.0));
  }
  void realizeVelocity(const SimTK::State& state) const override {
    if (is_screw()) state.updZDot(forces_.getMySubsystemIndex())[z_] = rotation_rate(state);
  }

  /// (5.52) integrated: dtheta' = u_n . (tR_a w_e - tw_t), the screw's rate about its axis
  /// relative to the nut.
  double rotation_rate(const SimTK::State& s) const {
    const SimTK::Vec3 n_G = target_.getBodyRotation(s) * u_n_;
    return SimTK::dot(n_G, link_.getBodyAngularVelocity(s) - target_.getBodyAngularVelocity(s));
  }

  /// Needs Stage::Position (spring) or Stage::Velocity (screw).
  ContactEval eval(const SimTK::State& s) const {
    ContactEval e;
    const SimTK::Rotation& R = target_.getBodyRotation(s);
    const SimTK::Vec3 n_G = R * u_n_;
    const SimTK::Vec3 r_tf = target_.getBodyOriginLocation(s) + R * a_t_;
    e.tip = link_.findStationLocationInGround(s, tip_);
    // (5.20)-(5.22): delta = u_n . tR_a (r_e - r_tf); positive outside the surface.
    const double delta = SimTK::dot(n_G, e.tip - r_tf);
    e.penetration = -delta;
    const double k = spec_.stiffness_N_m;
    if (is_screw()) {
      // (5.53) h = dtheta p / 2 pi. (5.54)-(5.55) as printed give delta = h - (tx_t - tx_e),
      // which never vanishes for a screw that follows its thread; the consistent form (spec
      // 05 §2.4.2) is f_n = k [(tx_t - tx_e) + h] = -k (s - h), s = -delta the tip depth:
      // the spring is compressed by how far the tip is ahead of the thread. Threads engaged:
      // bilateral.
      e.rotation = s.getZ(forces_.getMySubsystemIndex())[z_];
      e.rotation_rate = rotation_rate(s);
      e.insertion = e.rotation * spec_.pitch_m / kTwoPi;
      // The thread holds only while the screw is in the hole: its tip on or below the
      // surface (or already advanced into the thread), within the hole's radius of its axis.
      const SimTK::Vec3 offset = e.tip - r_tf;
      const double lateral = (offset - SimTK::dot(offset, n_G) * n_G).norm();
      if (lateral > 0.5 * spec_.screw_diameter_m || (delta > 0 && e.insertion <= 0)) return e;
      e.normal_force = k * (delta + e.insertion);
      e.potential_energy = 0.5 * k * (delta + e.insertion) * (delta + e.insertion);
      // (5.56) T_e = c d F_e: magnitude k_t |f_n| about the screw axis, opposing the relative
      // rotation on the screw and dragging the nut along; sgn() is regularised linearly
      // inside +-friction_rate_band_rad_s so the integrator sees a continuous law.
      const double kt = spec_.friction_coefficient * spec_.screw_diameter_m;
      const double x = e.rotation_rate / spec_.friction_rate_band_rad_s;
      const double sgn = x > 1 ? 1.0 : (x < -1 ? -1.0 : x);
      e.torque_on_target = kt * std::abs(e.normal_force) * sgn * n_G;
    } else {
      // (5.19), (5.23): f_n = k_delta delta, only while the tip pushes (seed L7596-7600).
      e.normal_force = k * std::min(delta, 0.0);
      e.potential_energy = 0.5 * k * std::min(delta, 0.0) * std::min(delta, 0.0);
    }
    e.force_on_target = e.normal_force * n_G;  // (5.23) tF_e = u_n f_n
    return e;
  }

  void calcForce(const SimTK::State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces,
                 SimTK::Vector_<SimTK::Vec3>&, SimTK::Vector&) const override {
    const ContactEval e = eval(s);
    if (e.normal_force == 0 && e.torque_on_target.norm() == 0) return;
    const SimTK::Vec3 on_target = ~target_.getBodyTransform(s) * e.tip;  // tip location, target frame
    target_.applyForceToBodyPoint(s, on_target, e.force_on_target, body_forces);
    link_.applyForceToBodyPoint(s, tip_, -e.force_on_target, body_forces);
    target_.applyBodyTorque(s, e.torque_on_target, body_forces);
    link_.applyBodyTorque(s, -e.torque_on_target, body_forces);
  }
  SimTK::Real calcPotentialEnergy(const SimTK::State& s) const override { return eval(s).potential_energy; }
  bool dependsOnlyOnPositions() const override { return !is_screw(); }

 private:
  const SimTK::GeneralForceSubsystem& forces_;
  SimTK::MobilizedBody link_;
  SimTK::Vec3 tip_;
  SimTK::MobilizedBody target_;
  ContactSpec spec_;
  SimTK::Vec3 a_t_, u_n_;
  mutable SimTK::ZIndex z_;
};

/// A hinge whose angle follows the scenario's profile: a prescribed motion, so the reaction
/// that drives it acts on the base (and its work is what changes the energy).
class PrescribedHinge : public SimTK::Motion::Custom::Implementation {
 public:
  explicit PrescribedHinge(const HingeProfileSpec& profile) : p_(profile) {}
  SimTK::Motion::Level getLevel(const SimTK::State&) const override { return SimTK::Motion::Position; }
  void calcPrescribedPosition(const SimTK::State& s, int, SimTK::Real* q) const override {
    q[0] = environment::hinge_profile(p_, s.getTime()).angle;
  }
  void calcPrescribedPositionDot(const SimTK::State& s, int, SimTK::Real* qdot) const override {
    qdot[0] = environment::hinge_profile(p_, s.getTime()).rate;
  }
  void calcPrescribedPositionDotDot(const SimTK::State& s, int, SimTK::Real* qdotdot) const override {
    qdotdot[0] = environment::hinge_profile(p_, s.getTime()).acceleration;
  }

 private:
  HingeProfileSpec p_;
};

Eigen::Vector3d to_eigen(const SimTK::Vec3& v) { return {v[0], v[1], v[2]}; }
SimTK::Vec3 to_simtk(const Eigen::Vector3d& v) { return SimTK::Vec3(v[0], v[1], v[2]); }
Eigen::Matrix3d to_eigen(const SimTK::Mat33& m) {
  Eigen::Matrix3d e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) e(r, c) = m(r, c);
  return e;
}

/// The orbit environment on every body (environment.hpp), and the magnetorquers' m x B on the
/// base. The dipole is a discrete state variable held over a step, like the motor torques.
class EnvironmentForceImpl : public SimTK::Force::Custom::Implementation {
 public:
  EnvironmentForceImpl(const SimTK::GeneralForceSubsystem& forces, const SimTK::SimbodyMatterSubsystem& matter,
                       const SimTK::MobilizedBody& base, const EnvironmentSpec& env,
                       std::vector<const std::vector<FaceSpec>*> faces)
      : forces_(forces), matter_(matter), base_(base), env_(env), faces_(std::move(faces)) {}

  void realizeTopology(SimTK::State& state) const override {
    dipole_ = state.allocateDiscreteVariable(forces_.getMySubsystemIndex(), SimTK::Stage::Dynamics,
                                             new SimTK::Value<SimTK::Vec3>(SimTK::Vec3(0)));
  }
  void set_dipole(SimTK::State& state, const SimTK::Vec3& m) const {
    SimTK::Value<SimTK::Vec3>::updDowncast(state.updDiscreteVariable(forces_.getMySubsystemIndex(), dipole_)) = m;
  }
  SimTK::Vec3 dipole(const SimTK::State& state) const {
    return SimTK::Value<SimTK::Vec3>::downcast(state.getDiscreteVariable(forces_.getMySubsystemIndex(), dipole_));
  }

  /// The loads at a state (Stage::Position), and the field.
  environment::Loads eval(const SimTK::State& s) const {
    const SimTK::Vec3 c = matter_.calcSystemMassCenterLocationInGround(s);
    std::vector<environment::BodyPose>& poses = poses_;
    poses.resize(static_cast<std::size_t>(matter_.getNumBodies() - 1));
    for (int b = 1; b < matter_.getNumBodies(); ++b) {
      const SimTK::MobilizedBody& mb = matter_.getMobilizedBody(SimTK::MobilizedBodyIndex(b));
      const SimTK::MassProperties& M = mb.getBodyMassProperties(s);
      environment::BodyPose& p = poses[static_cast<std::size_t>(b - 1)];
      p.R_GB = to_eigen(mb.getBodyRotation(s).asMat33());
      p.cm_from_system_cm = to_eigen(mb.findStationLocationInGround(s, M.getMassCenter()) - c);
      p.mass = M.getMass();
      p.central_inertia = to_eigen(M.calcCentralInertia().reexpress(~mb.getBodyRotation(s)).toMat33());
      p.faces = faces_[static_cast<std::size_t>(b)];
    }
    return environment::loads(env_, s.getTime(), poses);
  }
  SimTK::Vec3 magnetic_torque(const SimTK::State& s) const {
    const SimTK::Vec3 B = to_simtk(environment::magnetic_field_inertial(env_, s.getTime()));
    return SimTK::cross(base_.getBodyRotation(s) * dipole(s), B);
  }

  void calcForce(const SimTK::State& s, SimTK::Vector_<SimTK::SpatialVec>& body_forces, SimTK::Vector_<SimTK::Vec3>&,
                 SimTK::Vector&) const override {
    const environment::Loads loads = eval(s);
    for (int b = 1; b < matter_.getNumBodies(); ++b) {
      const SimTK::MobilizedBody& mb = matter_.getMobilizedBody(SimTK::MobilizedBodyIndex(b));
      const environment::BodyLoad& l = loads.body[static_cast<std::size_t>(b - 1)];
      mb.applyForceToBodyPoint(s, mb.getBodyMassProperties(s).getMassCenter(), to_simtk(l.force), body_forces);
      mb.applyBodyTorque(s, to_simtk(l.torque), body_forces);
    }
    base_.applyBodyTorque(s, magnetic_torque(s), body_forces);
  }
  SimTK::Real calcPotentialEnergy(const SimTK::State&) const override { return 0; }
  bool dependsOnlyOnPositions() const override { return true; }

 private:
  const SimTK::GeneralForceSubsystem& forces_;
  const SimTK::SimbodyMatterSubsystem& matter_;
  SimTK::MobilizedBody base_;
  EnvironmentSpec env_;
  std::vector<const std::vector<FaceSpec>*> faces_;  // by MobilizedBodyIndex (0: ground)
  mutable SimTK::DiscreteVariableIndex dipole_;
  mutable std::vector<environment::BodyPose> poses_;
};

/// What the last link carries after the rigid connection: the target's mass properties in the
/// link frame, and where the target frame sits on the link.
struct Payload {
  SimTK::MassProperties mass_properties;  // about the link origin, link frame
  SimTK::Transform X_LT;                  // target frame in the link frame
};

}  // namespace

/// One multibody system and its handles. Rebuilt once, at the rigid connection.
struct World {
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  SimTK::GeneralForceSubsystem forces{system};
  // The motor torques: one mobility force per joint and wheel, held in the State as a
  // discrete variable, so changing it between steps needs no re-initialisation.
  SimTK::Force::DiscreteForces motors{forces, matter};
  std::unique_ptr<SimTK::GeneralContactSubsystem> contacts;    // hunt_crossley only
  std::unique_ptr<SimTK::HuntCrossleyForce> hunt_crossley;

  SimTK::MobilizedBody::Free base;
  std::vector<SimTK::MobilizedBody::Pin> appendages;  // prescribed hinges
  std::vector<SimTK::MobilizedBody::Pin> wheels;
  std::vector<SimTK::MobilizedBody::Pin> links;
  SimTK::Vec3 ee_station;  // on the last link: a_n + b_n, link frame
  const EnvironmentForceImpl* environment = nullptr;  // with an orbit (owned by the force subsystem)

  // The target: its own free body before the weld, part of the last link after it.
  const TargetSpec* target_spec = nullptr;
  bool target_body = false;
  SimTK::MobilizedBody::Free target;
  const ContactForceImpl* contact = nullptr;  // spring / screw (owned by the force subsystem)
  bool merged = false;
  SimTK::Transform X_LT;   // merged: the target frame in the last link's frame

  World(const RobotSpec& robot, const TargetSpec* target, const Payload* payload, const Vec3& disturbance,
        const EnvironmentSpec& environment);

  const SimTK::MobilizedBody::Pin& last() const { return links.back(); }
  SimTK::Transform target_transform(const SimTK::State& s) const {
    return merged ? last().getBodyTransform(s) * X_LT : target.getBodyTransform(s);
  }
  SimTK::Vec3 target_angular_velocity(const SimTK::State& s) const {
    return merged ? last().getBodyAngularVelocity(s) : target.getBodyAngularVelocity(s);
  }
  /// Velocity of a point fixed on the target, given in the target frame.
  SimTK::Vec3 target_station_velocity(const SimTK::State& s, const SimTK::Vec3& p_T) const {
    return merged ? last().findStationVelocityInGround(s, X_LT * p_T) : target.findStationVelocityInGround(s, p_T);
  }
  ContactEval contact_eval(const SimTK::State& s) const;
};

World::World(const RobotSpec& robot, const TargetSpec* target_spec_in, const Payload* payload, const Vec3& disturbance,
             const EnvironmentSpec& env) {
  // No Force::Gravity: the robot is in free fall (thesis assumption 5, zero potential energy).

  // ---- Base (body 0): Free mobilizer from Ground; body frame origin at the base CM, so
  // the Free mobilizer's translation is r_0 and its rotation ᵃA_0.
  const BaseSpec& b = robot.base;
  if (!(b.mass_kg > 0)) throw std::invalid_argument("robot.base.mass_kg: expected > 0");
  // Simbody cannot give a massless body rotational inertia (MassProperties silently drops
  // it in a release build, and asserts otherwise), yet a scenario may set a wheel's mass to
  // 0 (the thesis leaves the wheel masses out of the CM). A wheel's CM is fixed at the base
  // CM, so mass moved between the base and a wheel changes no dynamics: a massless wheel
  // borrows a tiny mass from the base, and the system mass and CM stay as specified.
  double base_mass = b.mass_kg;
  std::vector<double> wheel_mass;
  for (const WheelSpec& ws : robot.wheels) {
    wheel_mass.push_back(ws.mass_kg > 0 ? ws.mass_kg : kBorrowedWheelMass * b.mass_kg);
    if (!(ws.mass_kg > 0)) base_mass -= wheel_mass.back();
  }
  const SimTK::Body::Rigid base_body(
      SimTK::MassProperties(base_mass, SimTK::Vec3(0), SimTK::Inertia(to_vec3(b.inertia_kgm2))));
  base = SimTK::MobilizedBody::Free(matter.Ground(), SimTK::Transform(), base_body, SimTK::Transform());

  // ---- Appendages (Chapter 3's trailing half): a Pin at the hinge point whose F and M frames
  // carry the same rotation R with Z along the hinge axis (so at angle 0 the appendage frame
  // is the base frame), the body origin at the hinge point, its angle prescribed.
  for (std::size_t k = 0; k < robot.appendages.size(); ++k) {
    const AppendageSpec& as = robot.appendages[k];
    const std::string what = "robot.appendages[" + std::to_string(k) + "]";
    if (!(as.mass_kg > 0)) throw std::invalid_argument(what + ".mass_kg: expected > 0");
    const SimTK::Rotation R = z_onto(as.hinge_axis, what + ".hinge_axis");
    const SimTK::Vec3 c = to_vec3(as.com_from_hinge_m);
    const SimTK::Inertia I_hinge = SimTK::Inertia(to_vec3(as.inertia_kgm2)).shiftFromMassCenter(c, as.mass_kg);
    const SimTK::Body::Rigid body(SimTK::MassProperties(as.mass_kg, c, I_hinge));
    appendages.emplace_back(base, SimTK::Transform(R, to_vec3(as.hinge_from_base_com_m)), body,
                            SimTK::Transform(R, SimTK::Vec3(0)));
    SimTK::Motion::Custom(appendages.back(), new PrescribedHinge(as.profile));
  }

  // ---- Reaction wheels: each a Pin on the base at the base CM. The inboard frame F (on
  // the base) has its Z along the spin axis; the outboard frame M is the wheel body frame
  // itself, so the wheel's Z is its spin axis and its inertia is diag(It, It, Is) there.
  // The pin angle and rate are the wheel's rotation relative to the base (thesis Φ_W).
  for (std::size_t k = 0; k < robot.wheels.size(); ++k) {
    const WheelSpec& ws = robot.wheels[k];
    const std::string what = "robot.wheels[" + std::to_string(k) + "]";
    const SimTK::Rotation R_BF = z_onto(ws.axis, what);
    if (!(ws.spin_inertia_kgm2 > 0)) throw std::invalid_argument(what + ".spin_inertia_kgm2: expected > 0");
    const SimTK::Body::Rigid wheel_body(SimTK::MassProperties(
        wheel_mass[k], SimTK::Vec3(0),
        SimTK::Inertia(SimTK::Vec3(ws.transverse_inertia_kgm2, ws.transverse_inertia_kgm2, ws.spin_inertia_kgm2))));
    wheels.emplace_back(base, SimTK::Transform(R_BF, SimTK::Vec3(0)), wheel_body, SimTK::Transform());
  }

  // ---- Arm: link i is a Pin on its parent (the base for link 1). The link frame origin
  // is at joint i, and at zero angle the link frame is parallel to the parent frame. Both
  // F (on the parent, at the joint) and M (on the link, at its origin) carry the same
  // rotation R whose Z is the joint axis: then X_FM = Rz(φ_i) gives the link frame
  // R·Rz(φ_i)·Rᵀ relative to the parent, a rotation by φ_i about joint_axis.
  SimTK::MobilizedBody parent = base;
  SimTK::Vec3 joint_in_parent = to_vec3(b.joint1_from_com_m);  // thesis ⁰b_0
  for (std::size_t i = 0; i < robot.links.size(); ++i) {
    const LinkSpec& ls = robot.links[i];
    const std::string what = "robot.links[" + std::to_string(i) + "]";
    if (!(ls.mass_kg > 0)) throw std::invalid_argument(what + ".mass_kg: expected > 0");
    const SimTK::Rotation R = z_onto(ls.joint_axis, what + ".joint_axis");
    const SimTK::Vec3 a_i = to_vec3(ls.com_from_joint_m);   // joint i -> CM of link i
    const SimTK::Vec3 b_i = to_vec3(ls.distal_from_com_m);  // CM -> joint i+1 (or the EE)
    // Simbody wants the inertia about the body origin (joint i), so shift the central one.
    const SimTK::Inertia I_origin = SimTK::Inertia(to_vec3(ls.inertia_kgm2)).shiftFromMassCenter(a_i, ls.mass_kg);
    SimTK::MassProperties mp(ls.mass_kg, a_i, I_origin);
    if (payload && i + 1 == robot.links.size()) {
      // The rigid connection: link n and the target as one body (spec 05 §4, (5.49)).
      const SimTK::MassProperties& t = payload->mass_properties;
      const double m = ls.mass_kg + t.getMass();
      const SimTK::Vec3 com = (ls.mass_kg * a_i + t.getMass() * t.getMassCenter()) / m;
      mp = SimTK::MassProperties(m, com, I_origin + t.getInertia());
    }
    const SimTK::Body::Rigid link_body(mp);
    links.emplace_back(parent, SimTK::Transform(R, joint_in_parent), link_body, SimTK::Transform(R, SimTK::Vec3(0)));
    parent = links.back();
    joint_in_parent = a_i + b_i;  // thesis l_i = a_i + b_i, in link i's frame
  }
  ee_station = joint_in_parent;  // last link: a_n + b_n is the end-effector

  target_spec = target_spec_in;
  if (payload) {
    merged = true;
    X_LT = payload->X_LT;
  } else if (target_spec) {
    // ---- The target: a Free body from Ground, its frame at its CM along its principal axes.
    target_body = true;
    const SimTK::Body::Rigid target_rigid(SimTK::MassProperties(target_spec->mass_kg, SimTK::Vec3(0),
                                                                SimTK::Inertia(to_vec3(target_spec->inertia_kgm2))));
    target = SimTK::MobilizedBody::Free(matter.Ground(), SimTK::Transform(), target_rigid, SimTK::Transform());
    const ContactSpec& c = target_spec->contact;
    if (c.model == ContactSpec::Model::HuntCrossley) {
      // Simbody's compliant contact: a sphere on the last link whose foremost point is the
      // tip, against a half-space filling the target behind its contact face (Simbody's
      // HalfSpace occupies x > 0 of its frame, so its x axis is -u_n). Both surfaces get the
      // same stiffness and dissipation and no friction; Simbody combines two equal
      // stiffnesses k into 2^-3/2 k: f = 4/3 k_eff sqrt(R) d^1.5 (1 + 1.5 c d').
      contacts = std::make_unique<SimTK::GeneralContactSubsystem>(system);
      const SimTK::ContactSetIndex set = contacts->createContactSet();
      const SimTK::Vec3 out = to_vec3(robot.links.back().distal_from_com_m).normalize();
      contacts->addBody(set, last(), SimTK::ContactGeometry::Sphere(c.tip_radius_m),
                        SimTK::Transform(ee_station - c.tip_radius_m * out));
      const SimTK::Vec3 n = to_vec3(target_spec->surface_normal);
      contacts->addBody(set, target, SimTK::ContactGeometry::HalfSpace(),
                        SimTK::Transform(SimTK::Rotation(SimTK::UnitVec3(-n), SimTK::XAxis),
                                         to_vec3(target_spec->grapple_point_m)));
      hunt_crossley = std::make_unique<SimTK::HuntCrossleyForce>(forces, *contacts, set);
      for (int k = 0; k < 2; ++k)
        hunt_crossley->setBodyParameters(SimTK::ContactSurfaceIndex(k), c.hc_stiffness_Pa, c.hc_dissipation_s_m, 0, 0, 0);
    } else {
      auto* impl = new ContactForceImpl(forces, last(), ee_station, target, *target_spec);
      contact = impl;
      SimTK::Force::Custom(forces, impl);  // the force subsystem owns impl
    }
  }
  if (disturbance[0] != 0 || disturbance[1] != 0 || disturbance[2] != 0)
    SimTK::Force::ConstantTorque(forces, base, to_vec3(disturbance));  // (thesis §5.5 item 5), ground frame
  if (env.orbit) {
    std::vector<const std::vector<FaceSpec>*> faces(static_cast<std::size_t>(matter.getNumBodies()), nullptr);
    faces[base.getMobilizedBodyIndex()] = &robot.base.faces;
    for (std::size_t k = 0; k < appendages.size(); ++k)
      faces[appendages[k].getMobilizedBodyIndex()] = &robot.appendages[k].faces;
    auto* impl = new EnvironmentForceImpl(forces, matter, base, env, std::move(faces));
    environment = impl;
    SimTK::Force::Custom(forces, impl);  // the force subsystem owns impl
  }

  system.realizeTopology();
}

ContactEval World::contact_eval(const SimTK::State& s_in) const {
  if (!target_body) return ContactEval{};
  if (contact) return contact->eval(s_in);
  // Hunt-Crossley: read the element's own force on the target. It needs Stage::Dynamics:
  // realized in place, which fills only the state's cache (no copy of the whole State).
  system.realize(s_in, SimTK::Stage::Dynamics);
  const SimTK::State& s = s_in;
  ContactEval e;
  SimTK::Vector_<SimTK::SpatialVec> body_forces(matter.getNumBodies(), SimTK::SpatialVec(SimTK::Vec3(0), SimTK::Vec3(0)));
  SimTK::Vector_<SimTK::Vec3> particle_forces(0);
  SimTK::Vector mobility_forces(s.getNU(), 0.0);
  hunt_crossley->calcForceContribution(s, body_forces, particle_forces, mobility_forces);
  const SimTK::SpatialVec& F = body_forces[target.getMobilizedBodyIndex()];
  const SimTK::Rotation& R = target.getBodyRotation(s);
  const SimTK::Vec3 n_G = R * to_vec3(target_spec->surface_normal);
  const SimTK::Vec3 r_t = target.getBodyOriginLocation(s);
  e.tip = last().findStationLocationInGround(s, ee_station);
  e.penetration = -SimTK::dot(n_G, e.tip - (r_t + R * to_vec3(target_spec->grapple_point_m)));
  e.force_on_target = F[1];
  e.normal_force = SimTK::dot(n_G, F[1]);
  e.torque_on_target = F[0] - SimTK::cross(e.tip - r_t, F[1]);  // about the tip: ~0 without friction
  return e;
}

// ---------------------------------------------------------------------------------------

struct PlantModel::Impl {
  // Declaration order is destruction order reversed: the integrator (declared last,
  // destroyed first) refers to the world.
  Scenario scenario;  // copies: a rebuilt world needs the robot and target again
  std::unique_ptr<World> world;
  std::unique_ptr<SimTK::Integrator> integrator;

  // Torques (after limits) and flags: `pending` were set by set_torques() and act over the
  // step in progress; `applied` are those of the step that ended at the current instant.
  struct Applied {
    std::vector<double> joint_torque, wheel_torque;
    std::vector<uint8_t> joint_sat, wheel_sat, wheel_speed_sat;
    // The spacecraft block: the wheels' commands and drives, the magnetorquers.
    std::vector<double> wheel_command, wheel_voltage, wheel_current, wheel_energy;
    std::vector<uint8_t> wheel_voltage_sat;
    std::array<double, 3> dipole{};
    bool dipole_sat = false;
  };
  Applied pending, applied;
  // The DC-motor drives (index = wheel; none for an ideal torque drive) and their states.
  std::vector<std::optional<deploying::DcMotorDrive>> drives;
  std::vector<deploying::DcMotorState> drive_state;
  std::vector<double> energy;  // cumulative electrical energy per wheel, J
  bool has_drives = false;
  // The thesis's one-body form (plant.form varying_inertia) instead of the multibody.
  std::unique_ptr<VaryingInertiaBody> thesis;
  // The screw's insertion and rotation at the weld (they stop there).
  double frozen_insertion = 0, frozen_rotation = 0;
  double latch_held_s = -1;  // time the armed latch has been inside its envelope; < 0: not

  explicit Impl(const Scenario& scenario);
  SimTK::State initial_state(const InitialState& init);
  void place_target(SimTK::State& state);
  void set_motor_forces(SimTK::State& state, const std::vector<double>& joint_torque,
                        const std::vector<double>& wheel_torque) const;
  void start_integrator(const SimTK::State& state);
  /// Steps every DC-motor drive over h at these wheel speeds; its torque goes to
  /// pending.wheel_torque (`first`: the first substep of a step resets the flags).
  void step_drives(double h, const std::vector<double>& wheel_speed, bool first);
  /// The applied inputs of the spacecraft block: the drives and the magnetorquers over the step.
  void spacecraft_inputs(PlantSnapshot& s) const;
};

PlantModel::Impl::Impl(const Scenario& sc) : scenario(sc) {
  const RobotSpec& robot = scenario.robot;
  if (robot.links.empty() && scenario.target) throw std::invalid_argument("target: expected an arm (robot.links)");
  for (const WheelSpec& ws : robot.wheels) {
    if (ws.motor) {
      deploying::DcMotorParams p;
      p.resistance_ohm = ws.motor->resistance_ohm;
      p.inductance_H = ws.motor->inductance_H;
      p.torque_constant_Nm_A = ws.motor->torque_constant_Nm_A;
      p.velocity_constant_V_s = ws.motor->velocity_constant_V_s;
      p.damping_Nms = ws.motor->damping_Nms;
      p.voltage_limit_V = ws.motor->voltage_limit_V;
      p.current_loop_bandwidth_hz = ws.motor->current_loop_bandwidth_hz;
      p.acr_anti_windup = ws.motor->acr_anti_windup;
      drives.emplace_back(deploying::DcMotorDrive(p));
      has_drives = true;
    } else {
      drives.emplace_back();
    }
  }
  drive_state.assign(robot.wheels.size(), deploying::DcMotorState{});
  energy.assign(robot.wheels.size(), 0.0);
  if (scenario.plant.form == PlantForm::VaryingInertia) {
    thesis = std::make_unique<VaryingInertiaBody>(scenario);
  } else {
    world = std::make_unique<World>(robot, scenario.target ? &*scenario.target : nullptr, nullptr,
                                    scenario.plant.base_disturbance_torque_Nm, scenario.environment);
    start_integrator(initial_state(scenario.initial));
  }

  const std::size_t n = robot.links.size(), w = robot.wheels.size();
  for (Applied* a : {&pending, &applied}) {
    a->joint_torque.assign(n, 0.0);
    a->wheel_torque.assign(w, 0.0);
    a->joint_sat.assign(n, 0);
    a->wheel_sat.assign(w, 0);
    a->wheel_speed_sat.assign(w, 0);
    a->wheel_command.assign(w, 0.0);
    a->wheel_voltage.assign(w, 0.0);
    a->wheel_current.assign(w, 0.0);
    a->wheel_energy.assign(w, 0.0);
    a->wheel_voltage_sat.assign(w, 0);
  }
}

void PlantModel::Impl::start_integrator(const SimTK::State& state) {
  integrator.reset(make_integrator(world->system, scenario.plant.integrator));
  integrator->setAccuracy(scenario.plant.accuracy);
  if (scenario.plant.fixed_step_s > 0) integrator->setFixedStepSize(scenario.plant.fixed_step_s);
  // No interpolation: every state we report is a real integration point, exactly at the
  // requested time, and the torques change exactly at step boundaries.
  integrator->setAllowInterpolation(false);
  integrator->initialize(state);
}

SimTK::State PlantModel::Impl::initial_state(const InitialState& init) {
  World& m = *world;
  check_size(init.joint_angles_rad, m.links.size(), "initial.joint_angles_rad");
  check_size(init.joint_rates_rad_s, m.links.size(), "initial.joint_rates_rad_s");
  check_size(init.wheel_speeds_rad_s, m.wheels.size(), "initial.wheel_speeds_rad_s");

  SimTK::State state = m.system.getDefaultState();

  // ---- Configuration. The base position is found below; wheel angles start at zero.
  // With attitude_reference "orbit" the Euler angles are those of the base relative to the
  // orbit frame, which is the inertial frame at t = 0.
  const SimTK::Rotation R_GB = base_attitude(init.base_attitude_rad, init.euler_sequence);
  m.base.setQToFitRotation(state, R_GB);
  m.base.setQToFitTranslation(state, SimTK::Vec3(0));
  for (std::size_t i = 0; i < m.links.size(); ++i) m.links[i].setAngle(state, init.joint_angles_rad[i]);
  for (auto& wheel : m.wheels) wheel.setAngle(state, 0.0);
  if (!m.appendages.empty()) m.system.prescribe(state);  // the hinges at their angle of t = 0

  if (m.target_body) {
    place_target(state);
  } else {
    // The inertial origin is the system CM at t = 0 (thesis Σ_I, r_g = 0). Every body hangs
    // off the base, so translating the base by -r_g moves the whole system there.
    m.system.realize(state, SimTK::Stage::Position);
    const SimTK::Vec3 r_g = m.matter.calcSystemMassCenterLocationInGround(state);
    m.base.setQToFitTranslation(state, -r_g);
  }

  // ---- Velocities: the joint and wheel rates are given; the base twist is either given or
  // solved for zero total momentum.
  state.updU() = 0;
  for (std::size_t i = 0; i < m.links.size(); ++i) m.links[i].setRate(state, init.joint_rates_rad_s[i]);
  for (std::size_t k = 0; k < m.wheels.size(); ++k) m.wheels[k].setRate(state, init.wheel_speeds_rad_s[k]);
  if (m.target_body) {
    const TargetSpec& t = *m.target_spec;
    m.system.realize(state, SimTK::Stage::Position);
    m.target.setUToFitAngularVelocity(state, m.target.getBodyRotation(state) * to_vec3(t.angular_velocity_rad_s));
    m.target.setUToFitLinearVelocity(state, to_vec3(t.linear_velocity_m_s));
  }

  if (init.zero_total_momentum) {
    // Momentum about the origin is linear in the generalized speeds: h = h(u_rel) + A u_base,
    // with u_base the Free mobilizer's 6 speeds. Build A column by column by probing with
    // unit base speeds (all other speeds zero), then solve A u_base = -h(u_rel). A is the
    // locked system's spatial inertia about the origin, mapped to the base twist (ω_0 and
    // the base CM velocity): invertible whenever the system has mass and inertia. With a
    // target, h includes the target's momentum: the robot's base takes it up.
    m.system.realize(state, SimTK::Stage::Velocity);
    const SimTK::SpatialVec h_rel = m.matter.calcSystemMomentumAboutGroundOrigin(state);
    Eigen::Matrix<double, 6, 6> A;
    Eigen::Matrix<double, 6, 1> rhs;
    SimTK::State probe = state;
    for (int c = 0; c < 6; ++c) {
      probe.updU() = 0;
      SimTK::Vec6 u(0);
      u[c] = 1;
      m.base.setU(probe, u);
      m.system.realize(probe, SimTK::Stage::Velocity);
      const SimTK::SpatialVec h = m.matter.calcSystemMomentumAboutGroundOrigin(probe);
      for (int r = 0; r < 3; ++r) {
        A(r, c) = h[0][r];
        A(r + 3, c) = h[1][r];
      }
    }
    for (int r = 0; r < 3; ++r) {
      rhs(r) = -h_rel[0][r];
      rhs(r + 3) = -h_rel[1][r];
    }
    const Eigen::Matrix<double, 6, 1> x = A.fullPivLu().solve(rhs);
    SimTK::Vec6 u_base;
    for (int c = 0; c < 6; ++c) u_base[c] = x(c);
    m.base.setU(state, u_base);
  } else if (has_spacecraft_block(scenario)) {
    // The scenario gives ω_0 (or, relative to the orbit frame, ω_ob) in the base frame. The
    // base velocity is chosen so that the system CM moves at base_linear_velocity_m_s.
    SimTK::Vec3 w_G = R_GB * to_vec3(init.base_angular_velocity_rad_s);
    if (init.attitude_reference == "orbit") w_G += to_simtk(environment::orbit_rate_inertial(scenario.environment));
    m.base.setUToFitAngularVelocity(state, w_G);
    if (!m.appendages.empty()) m.system.prescribe(state);
    m.system.realize(state, SimTK::Stage::Velocity);
    const SimTK::Vec3 v_cm = m.matter.calcSystemMassCenterVelocityInGround(state);
    m.base.setUToFitLinearVelocity(state, to_vec3(init.base_linear_velocity_m_s) - v_cm);
  } else {
    // The scenario gives ω_0 in the base frame; the Free mobilizer wants it in Ground.
    m.base.setUToFitAngularVelocity(state, R_GB * to_vec3(init.base_angular_velocity_rad_s));
    m.base.setUToFitLinearVelocity(state, to_vec3(init.base_linear_velocity_m_s));
  }
  if (!m.appendages.empty()) m.system.prescribe(state);

  // Zero motor torques until the first set_torques().
  set_motor_forces(state, std::vector<double>(m.links.size(), 0.0), std::vector<double>(m.wheels.size(), 0.0));
  m.system.realize(state, SimTK::Stage::Velocity);
  return state;
}

void PlantModel::Impl::place_target(SimTK::State& state) {
  // The robot sits with its base CM at the origin. Place the target beside it (at the tip,
  // or at position_m from the robot's CM), then move both so that the CM of robot and target
  // is the origin (thesis Σa, seed L6104-6110).
  World& m = *world;
  const TargetSpec& t = *m.target_spec;
  const SimTK::Rotation R_GT = base_attitude(t.attitude_rad, scenario.initial.euler_sequence);
  m.target.setQToFitRotation(state, R_GT);
  m.target.setQToFitTranslation(state, SimTK::Vec3(0));
  m.system.realize(state, SimTK::Stage::Position);
  const double m_total = m.matter.calcSystemMass(state);
  const double m_robot = m_total - t.mass_kg;
  // The target is at the origin now, so it adds nothing to the CM sum.
  const SimTK::Vec3 r_robot = m.matter.calcSystemMassCenterLocationInGround(state) * (m_total / m_robot);
  SimTK::Vec3 r_t;
  if (t.grapple_at_end_effector) {
    const SimTK::Vec3 r_e = m.last().findStationLocationInGround(state, m.ee_station);
    // Assumption 6: the tip is at the grapple point (tip_offset_m from it, when given).
    r_t = r_e - R_GT * (to_vec3(t.grapple_point_m) + to_vec3(t.tip_offset_m));
  } else {
    r_t = r_robot + to_vec3(t.position_m);
  }
  const SimTK::Vec3 r_c = (m_robot * r_robot + t.mass_kg * r_t) / m_total;
  m.base.setQToFitTranslation(state, -r_c);
  m.target.setQToFitTranslation(state, r_t - r_c);
}

void PlantModel::Impl::set_motor_forces(SimTK::State& state, const std::vector<double>& joint_torque,
                                        const std::vector<double>& wheel_torque) const {
  // A mobility force on a Pin is a torque on the child about the pin axis and the opposite
  // torque on the parent: exactly a joint motor (link i vs. link i-1) or a wheel motor
  // (wheel vs. base).
  const World& m = *world;
  for (std::size_t i = 0; i < m.links.size(); ++i)
    m.motors.setOneMobilityForce(state, m.links[i], SimTK::MobilizerUIndex(0), joint_torque[i]);
  for (std::size_t k = 0; k < m.wheels.size(); ++k)
    m.motors.setOneMobilityForce(state, m.wheels[k], SimTK::MobilizerUIndex(0), wheel_torque[k]);
}

// ---------------------------------------------------------------------------------------

PlantModel::PlantModel(const Scenario& scenario) : impl_(std::make_unique<Impl>(scenario)) {}

PlantModel::~PlantModel() = default;

namespace {

/// A torque at its limit, whoever clipped it: the controllers clip to the same limits before
/// sending, so the plant's own cut alone would never show. The tolerance takes in a
/// controller's clip that lands a rounding below the limit.
uint8_t at_limit(double tau, double limit) { return limit > 0 && std::abs(tau) >= limit * (1 - 1e-9) ? 1 : 0; }

}  // namespace

void PlantModel::set_torques(const std::vector<double>& joint_torque_Nm, const std::vector<double>& wheel_torque_Nm) {
  Impl& m = *impl_;
  check_size(joint_torque_Nm, m.scenario.robot.links.size(), "joint torques");
  check_size(wheel_torque_Nm, m.scenario.robot.wheels.size(), "wheel torques");
  m.pending.wheel_command = wheel_torque_Nm;
  if (m.thesis) return;  // the drives act in advance_to()
  const World& w = *m.world;

  // Changes go to the integrator's advanced state (= its current state, no interpolation).
  // The DiscreteForces variable invalidates Stage::Dynamics, so the next step recomputes
  // the derivatives with the new torques; no re-initialisation is needed.
  SimTK::State& state = m.integrator->updAdvancedState();
  Impl::Applied& p = m.pending;

  for (std::size_t i = 0; i < w.links.size(); ++i) {
    double tau = joint_torque_Nm[i];
    const double limit = m.scenario.robot.links[i].torque_limit_Nm;
    if (limit > 0 && std::abs(tau) > limit) tau = std::copysign(limit, tau);
    p.joint_sat[i] = at_limit(tau, limit);
    p.joint_torque[i] = tau;
  }

  for (std::size_t k = 0; k < w.wheels.size(); ++k) {
    if (m.drives[k]) continue;  // a DC motor's torque is the drive's, in advance_to()
    double tau = wheel_torque_Nm[k];
    const WheelSpec& ws = m.scenario.robot.wheels[k];
    p.wheel_speed_sat[k] = 0;
    if (ws.torque_limit_Nm > 0 && std::abs(tau) > ws.torque_limit_Nm) tau = std::copysign(ws.torque_limit_Nm, tau);
    p.wheel_sat[k] = at_limit(tau, ws.torque_limit_Nm);  // the speed limit below has its own flag
    // At the speed limit the motor may brake the wheel but not spin it up further.
    const double speed = w.wheels[k].getRate(state);
    if (ws.speed_limit_rad_s > 0 && std::abs(speed) >= ws.speed_limit_rad_s && tau * speed > 0) {
      tau = 0;
      p.wheel_speed_sat[k] = 1;
    }
    p.wheel_torque[k] = tau;
  }

  m.set_motor_forces(state, p.joint_torque, p.wheel_torque);
}

void PlantModel::set_dipole(const std::vector<double>& dipole_A_m2) {
  Impl& m = *impl_;
  const auto& spec = m.scenario.robot.magnetorquers;
  check_size(dipole_A_m2, spec ? 3 : 0, "magnetorquer dipole");
  if (!spec) return;
  // The limit scales the whole dipole, so its direction (and the torque's, normal to B) stays.
  double largest = 0;
  for (double v : dipole_A_m2) largest = std::max(largest, std::abs(v));
  const double limit = spec->dipole_limit_A_m2;
  const double scale = limit > 0 && largest > limit ? limit / largest : 1.0;
  for (int i = 0; i < 3; ++i) m.pending.dipole[i] = scale * dipole_A_m2[i];
  m.pending.dipole_sat = scale < 1.0 || (limit > 0 && largest >= limit * (1 - 1e-9));
  if (m.thesis) return;
  if (m.world->environment)
    m.world->environment->set_dipole(m.integrator->updAdvancedState(),
                                     SimTK::Vec3(m.pending.dipole[0], m.pending.dipole[1], m.pending.dipole[2]));
}

namespace {

/// The DC-motor drives are stepped at most this far apart (the reference simulation's plant
/// step, docs/results-chapter3.md): each substep holds the drive's torque at the wheel speed of
/// its start, so the back-EMF follows the wheel within a step.
constexpr double kDriveSubstepS = 0.01;

void step_integrator_to(SimTK::Integrator& integ, double t_s) {
  // stepTo() may return early without reaching t (right after initialize() it returns
  // StartOfContinuousInterval without advancing; it can also return ReachedStepLimit), so
  // loop until the integrator is really at t. Failures are thrown by stepTo() itself.
  while (integ.getTime() < t_s) {
    const SimTK::Integrator::SuccessfulStepStatus status = integ.stepTo(t_s);
    if (status == SimTK::Integrator::EndOfSimulation)
      throw std::runtime_error("plant integrator ended the simulation at t = " + std::to_string(integ.getTime()));
  }
}

}  // namespace

void PlantModel::Impl::step_drives(double h, const std::vector<double>& wheel_speed, bool first) {
  for (std::size_t k = 0; k < drives.size(); ++k) {
    if (!drives[k]) continue;
    const deploying::DcMotorOutput out = drives[k]->step(drive_state[k], pending.wheel_command[k], wheel_speed[k], h);
    energy[k] += std::abs(out.power_W()) * h;
    pending.wheel_torque[k] = out.torque_Nm;
    pending.wheel_voltage[k] = out.voltage_V;
    pending.wheel_current[k] = out.current_A;
    pending.wheel_energy[k] = energy[k];
    // The drive could not follow its command: at the voltage limit. Past the no-load speed's
    // 90 % with the command driving the wheel on, that limit is the back-EMF speed limit.
    const uint8_t sat = out.saturated ? 1 : 0;
    const double no_load = drives[k]->params().no_load_speed_rad_s();
    const bool speed = out.saturated && pending.wheel_command[k] * wheel_speed[k] > 0 &&
                       std::abs(wheel_speed[k]) >= 0.9 * no_load;
    pending.wheel_voltage_sat[k] = first ? sat : std::max(pending.wheel_voltage_sat[k], sat);
    pending.wheel_sat[k] = pending.wheel_voltage_sat[k];
    pending.wheel_speed_sat[k] = first ? speed : std::max<uint8_t>(pending.wheel_speed_sat[k], speed);
  }
}

void PlantModel::advance_to(double t_s) {
  Impl& m = *impl_;
  const double now = time_s();
  if (!(t_s > now))
    throw std::invalid_argument("advance_to: time " + std::to_string(t_s) + " is not after the current time " +
                                std::to_string(now));
  if (m.thesis) {
    const int n = m.has_drives ? std::max(1, static_cast<int>(std::ceil((t_s - now) / kDriveSubstepS - 1e-9))) : 1;
    for (int i = 1; i <= n; ++i) {
      const double t_i = i == n ? t_s : now + i * (t_s - now) / n;
      if (m.has_drives) m.step_drives(t_i - m.thesis->time_s(), m.thesis->wheel_speeds(), i == 1);
      m.thesis->set_inputs(m.pending.wheel_torque, m.pending.dipole);
      m.thesis->advance_to(t_i);
    }
    m.applied = m.pending;
    return;
  }
  SimTK::Integrator& integ = *m.integrator;
  if (!m.has_drives) {
    step_integrator_to(integ, t_s);
  } else {
    const int n = std::max(1, static_cast<int>(std::ceil((t_s - now) / kDriveSubstepS - 1e-9)));
    for (int i = 1; i <= n; ++i) {
      const double t_i = i == n ? t_s : now + i * (t_s - now) / n;
      SimTK::State& state = integ.updAdvancedState();
      std::vector<double> speed(m.world->wheels.size());
      for (std::size_t k = 0; k < speed.size(); ++k) speed[k] = m.world->wheels[k].getRate(state);
      m.step_drives(t_i - state.getTime(), speed, i == 1);
      m.set_motor_forces(state, m.pending.joint_torque, m.pending.wheel_torque);
      step_integrator_to(integ, t_i);
    }
  }
  m.applied = m.pending;
}

double PlantModel::time_s() const { return impl_->thesis ? impl_->thesis->time_s() : impl_->integrator->getTime(); }

// Only what a step changes: time, the continuous state y = (q, u, z), the held torques (the
// one discrete state variable, the motor forces, is rebuilt from them) and the latch count.
// A whole SimTK::State copy costs a quarter of a step; this costs about a microsecond.
struct PlantModel::Checkpoint {
  const World* world;
  double t;
  SimTK::Vector y;
  Impl::Applied pending, applied;
  double latch_held_s;
  std::vector<deploying::DcMotorState> drive_state;
  std::vector<double> energy;
  std::shared_ptr<const VaryingInertiaBody> thesis;  // the thesis form: the whole body
};

std::shared_ptr<const PlantModel::Checkpoint> PlantModel::checkpoint() const {
  const Impl& m = *impl_;
  if (m.thesis)
    return std::make_shared<const Checkpoint>(Checkpoint{nullptr, m.thesis->time_s(), SimTK::Vector(), m.pending, m.applied,
                                                         m.latch_held_s, m.drive_state, m.energy,
                                                         std::make_shared<const VaryingInertiaBody>(*m.thesis)});
  const SimTK::State& s = m.integrator->getState();
  return std::make_shared<const Checkpoint>(Checkpoint{m.world.get(), s.getTime(), s.getY(), m.pending, m.applied,
                                                       m.latch_held_s, m.drive_state, m.energy, nullptr});
}

void PlantModel::restore(const Checkpoint& c) {
  Impl& m = *impl_;
  m.pending = c.pending;
  m.applied = c.applied;
  m.latch_held_s = c.latch_held_s;
  m.drive_state = c.drive_state;
  m.energy = c.energy;
  if (m.thesis) {
    *m.thesis = *c.thesis;
    return;
  }
  if (c.world != m.world.get()) throw std::logic_error("PlantModel::restore: the multibody was rebuilt since the checkpoint");
  SimTK::State state = m.integrator->getState();
  state.setTime(c.t);
  state.updY() = c.y;
  m.set_motor_forces(state, m.pending.joint_torque, m.pending.wheel_torque);
  if (m.world->environment)
    m.world->environment->set_dipole(state, SimTK::Vec3(m.pending.dipole[0], m.pending.dipole[1], m.pending.dipole[2]));
  m.world->system.realize(state, SimTK::Stage::Velocity);
  m.integrator->initialize(state);
}

PlantSnapshot PlantModel::snapshot() const {
  const Impl& m = *impl_;
  if (m.thesis) {
    PlantSnapshot s = m.thesis->snapshot();
    s.applied_wheel_torque_Nm = m.applied.wheel_torque;
    s.wheel_torque_saturated = m.applied.wheel_sat;
    s.wheel_speed_saturated = m.applied.wheel_speed_sat;
    m.spacecraft_inputs(s);
    return s;
  }
  const World& w = *m.world;
  const SimTK::State& state = m.integrator->getState();
  // Realizing only fills the state's cache; it leaves the trajectory untouched.
  w.system.realize(state, SimTK::Stage::Velocity);

  PlantSnapshot s;
  // The Free mobilizer's quaternion (w, x, y, z), read from q rather than recomputed from
  // the rotation matrix, so its sign stays continuous in time. q is not guaranteed unit.
  const SimTK::Vec7& q = w.base.getQ(state);
  const double qn = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  s.base_quaternion = {q[0] / qn, q[1] / qn, q[2] / qn, q[3] / qn};
  s.base_position_m = to_array(w.base.getBodyOriginLocation(state));
  s.base_angular_velocity_rad_s = to_array(w.base.getBodyAngularVelocity(state));
  s.base_linear_velocity_m_s = to_array(w.base.getBodyOriginVelocity(state));

  for (const auto& link : w.links) {
    s.joint_angles_rad.push_back(link.getAngle(state));
    s.joint_rates_rad_s.push_back(link.getRate(state));
  }
  for (const auto& wheel : w.wheels) {
    s.wheel_angles_rad.push_back(wheel.getAngle(state));
    s.wheel_speeds_rad_s.push_back(wheel.getRate(state));
  }

  if (!w.links.empty()) {
    const SimTK::MobilizedBody::Pin& last = w.last();
    s.end_effector_position_m = to_array(last.findStationLocationInGround(state, w.ee_station));
    s.end_effector_velocity_m_s = to_array(last.findStationVelocityInGround(state, w.ee_station));
    s.end_effector_quaternion = to_quaternion(last.getBodyRotation(state));
    s.end_effector_angular_velocity_rad_s = to_array(last.getBodyAngularVelocity(state));
  }

  const SimTK::SpatialVec h = w.matter.calcSystemMomentumAboutGroundOrigin(state);
  s.angular_momentum_Nms = to_array(h[0]);
  s.linear_momentum_Ns = to_array(h[1]);
  s.kinetic_energy_J = w.matter.calcKineticEnergy(state);

  // Per-body momentum about the ground origin: L = I_c ω + m r_c × v_c, P = m v_c.
  for (int b = 1; b < w.matter.getNumBodies(); ++b) {
    const SimTK::MobilizedBody& mb = w.matter.getMobilizedBody(SimTK::MobilizedBodyIndex(b));
    const SimTK::MassProperties& M_Bo_B = mb.getBodyMassProperties(state);
    const SimTK::Inertia I_c_G = M_Bo_B.calcCentralInertia().reexpress(~mb.getBodyRotation(state));
    const double mass = M_Bo_B.getMass();
    const SimTK::Vec3 r_c = mb.findStationLocationInGround(state, M_Bo_B.getMassCenter());
    const SimTK::Vec3 v_c = mb.findStationVelocityInGround(state, M_Bo_B.getMassCenter());
    const SimTK::Vec3 L = I_c_G * mb.getBodyAngularVelocity(state) + mass * SimTK::cross(r_c, v_c);
    const SimTK::Vec3 P = mass * v_c;
    s.max_body_angular_momentum_Nms = std::max(s.max_body_angular_momentum_Nms, L.norm());
    s.max_body_linear_momentum_Ns = std::max(s.max_body_linear_momentum_Ns, P.norm());
  }

  s.applied_joint_torque_Nm = m.applied.joint_torque;
  s.applied_wheel_torque_Nm = m.applied.wheel_torque;
  s.joint_torque_saturated = m.applied.joint_sat;
  s.wheel_torque_saturated = m.applied.wheel_sat;
  s.wheel_speed_saturated = m.applied.wheel_speed_sat;

  if (!w.links.empty()) {
    // Joint 1's reaction (thesis T~_B), which includes the joint-1 motor torque: Simbody
    // reports the force on link 1 at its M frame origin (joint 1); the base feels the opposite,
    // moved to the base CM. It needs accelerations under the torques held over the step that
    // ended here. The integrator leaves its state realized through Velocity only (it realizes
    // the derivatives at the start of the next step, under the next step's torques), so the
    // integrator's own state is realized on to Acceleration in place: that fills only its cache
    // (the same numbers a copy would get; no SimTK::State copy, a quarter of a step), and the
    // next step's new torques invalidate Stage::Dynamics, so the integrator recomputes from there.
    w.system.realize(state, SimTK::Stage::Acceleration);
    const SimTK::State& at = state;
    const SimTK::SpatialVec on_link1 = w.links.front().findMobilizerReactionOnBodyAtMInGround(at);
    const SimTK::Vec3 joint1 = w.links.front().getBodyOriginLocation(at);
    const SimTK::Vec3 c0 = w.base.getBodyOriginLocation(at);
    s.arm_on_base_force_N = to_array(-on_link1[1]);
    s.arm_on_base_torque_Nm = to_array(-(on_link1[0] + SimTK::cross(joint1 - c0, on_link1[1])));
  }

  if (has_spacecraft_block(m.scenario)) {
    s.has_spacecraft = true;
    const EnvironmentSpec& env = m.scenario.environment;
    const Eigen::Matrix3d R_GB = to_eigen(w.base.getBodyRotation(state).asMat33());
    const Eigen::Matrix3d R_OB = environment::orbit_to_inertial(env, state.getTime()).transpose() * R_GB;
    const SimTK::Quaternion q_OB = SimTK::Rotation(SimTK::Mat33(R_OB(0, 0), R_OB(0, 1), R_OB(0, 2), R_OB(1, 0), R_OB(1, 1),
                                                                R_OB(1, 2), R_OB(2, 0), R_OB(2, 1), R_OB(2, 2)),
                                                   true)
                                       .convertRotationToQuaternion();
    s.orbit_quaternion = {q_OB[0], q_OB[1], q_OB[2], q_OB[3]};
    const Eigen::Vector3d euler = deploying::euler_321_from_rotation(R_OB.transpose());
    s.orbit_euler_321_rad = {euler[0], euler[1], euler[2]};
    // omega_ob = omega - R_bo o_omega_io (3.1), in body axes.
    const Eigen::Vector3d w_b = R_GB.transpose() * to_eigen(w.base.getBodyAngularVelocity(state));
    const Eigen::Vector3d w_ob = w_b - R_GB.transpose() * environment::orbit_rate_inertial(env);
    s.orbit_angular_velocity_rad_s = {w_ob[0], w_ob[1], w_ob[2]};
    for (const auto& hinge : w.appendages) {
      s.hinge_angles_rad.push_back(hinge.getAngle(state));
      s.hinge_rates_rad_s.push_back(hinge.getRate(state));
    }
    const Eigen::Matrix3d J = R_GB.transpose() * to_eigen(w.matter.calcSystemCentralInertiaInGround(state).toMat33()) * R_GB;
    s.inertia_kgm2 = {J(0, 0), J(1, 1), J(2, 2), J(0, 1), J(0, 2), J(1, 2)};
    const Eigen::Vector3d cm =
        R_GB.transpose() * to_eigen(w.matter.calcSystemMassCenterLocationInGround(state) - w.base.getBodyOriginLocation(state));
    s.cm_from_base_m = {cm[0], cm[1], cm[2]};
    const Eigen::Vector3d B = R_GB.transpose() * environment::magnetic_field_inertial(env, state.getTime());
    s.magnetic_field_T = {B[0], B[1], B[2]};
    if (w.environment) {
      const environment::Loads loads = w.environment->eval(state);
      const Eigen::Vector3d gg = R_GB.transpose() * loads.gravity_gradient, aero = R_GB.transpose() * loads.aerodynamic;
      s.gravity_gradient_torque_Nm = {gg[0], gg[1], gg[2]};
      s.aerodynamic_torque_Nm = {aero[0], aero[1], aero[2]};
      const Eigen::Vector3d tau_m =
          Eigen::Vector3d(m.applied.dipole[0], m.applied.dipole[1], m.applied.dipole[2]).cross(B);
      s.magnetic_torque_Nm = {tau_m[0], tau_m[1], tau_m[2]};
    }
    m.spacecraft_inputs(s);
  }

  if (w.target_spec) {
    const TargetSpec& t = *w.target_spec;
    s.has_target = true;
    s.target_attached = w.merged;
    const SimTK::Transform X_GT = w.target_transform(state);
    s.target_quaternion = w.merged ? to_quaternion(X_GT.R()) : [&] {
      const SimTK::Vec7& qt = w.target.getQ(state);
      const double n = std::sqrt(qt[0] * qt[0] + qt[1] * qt[1] + qt[2] * qt[2] + qt[3] * qt[3]);
      return std::array<double, 4>{qt[0] / n, qt[1] / n, qt[2] / n, qt[3] / n};
    }();
    s.target_position_m = to_array(X_GT.p());
    s.target_angular_velocity_rad_s = to_array(w.target_angular_velocity(state));
    s.target_linear_velocity_m_s = to_array(w.target_station_velocity(state, SimTK::Vec3(0)));
    s.grapple_point_position_m = to_array(X_GT * to_vec3(t.grapple_point_m));
    s.grapple_point_velocity_m_s = to_array(w.target_station_velocity(state, to_vec3(t.grapple_point_m)));
    if (w.merged) {
      // No contact force once welded; the geometry is frozen where the weld found it.
      const SimTK::Vec3 n_G = X_GT.R() * to_vec3(t.surface_normal);
      s.contact_penetration_m = -SimTK::dot(n_G, w.last().findStationLocationInGround(state, w.ee_station) -
                                                     X_GT * to_vec3(t.grapple_point_m));
      s.insertion_depth_m = m.frozen_insertion;
      s.screw_rotation_rad = m.frozen_rotation;
    } else {
      const ContactEval e = w.contact_eval(state);
      s.contact_active = e.force_on_target.norm() > 0 || e.torque_on_target.norm() > 0;
      s.contact_force_N = to_array(e.force_on_target);
      s.contact_torque_Nm = to_array(e.torque_on_target);
      s.contact_normal_force_N = e.normal_force;
      s.contact_penetration_m = e.penetration;
      s.insertion_depth_m = e.insertion;
      s.screw_rotation_rad = e.rotation;
    }
  }
  return s;
}

void PlantModel::Impl::spacecraft_inputs(PlantSnapshot& s) const {
  s.has_spacecraft = true;
  s.applied_dipole_A_m2 = applied.dipole;
  s.dipole_saturated = applied.dipole_sat;
  s.wheel_torque_command_Nm = applied.wheel_command;
  s.wheel_voltage_V = applied.wheel_voltage;
  s.wheel_current_A = applied.wheel_current;
  s.wheel_energy_J = applied.wheel_energy;
  s.wheel_voltage_saturated = applied.wheel_voltage_sat;
}

std::vector<double> PlantModel::hinge_torques() const {
  const Impl& m = *impl_;
  if (m.thesis || m.world->appendages.empty()) return {};
  // In place: realizing fills only the cache (no copy of the whole State).
  const SimTK::State& copy = m.integrator->getState();
  m.world->system.realize(copy, SimTK::Stage::Acceleration);
  SimTK::Vector forces;
  m.world->matter.findMotionForces(copy, forces);
  std::vector<double> out;
  // Simbody's motion forces are the multipliers of the prescribed-motion constraint, the
  // opposite of the torque the hinge applies (checked by the energy balance in the tests).
  for (const auto& hinge : m.world->appendages) out.push_back(-forces[hinge.getFirstUIndex(copy)]);
  return out;
}

bool PlantModel::has_target() const { return !impl_->thesis && impl_->world->target_spec != nullptr; }

bool PlantModel::target_attached() const { return !impl_->thesis && impl_->world->merged; }

bool PlantModel::latch_ready() const {
  const World& w = *impl_->world;
  if (!w.target_body) return false;
  const SimTK::State& state = impl_->integrator->getState();
  w.system.realize(state, SimTK::Stage::Velocity);
  const LatchSpec& l = w.target_spec->latch;
  const SimTK::Vec3 a_t = to_vec3(w.target_spec->grapple_point_m);
  const SimTK::Vec3 r_tf = w.target.getBodyTransform(state) * a_t;
  const SimTK::Vec3 v_tf = w.target.findStationVelocityInGround(state, a_t);
  const double distance = (w.last().findStationLocationInGround(state, w.ee_station) - r_tf).norm();
  const double speed = (w.last().findStationVelocityInGround(state, w.ee_station) - v_tf).norm();
  const double rate = (w.last().getBodyAngularVelocity(state) - w.target.getBodyAngularVelocity(state)).norm();
  return (l.max_distance_m < 0 || distance <= l.max_distance_m) && (l.max_speed_m_s < 0 || speed <= l.max_speed_m_s) &&
         (l.max_rate_rad_s < 0 || rate <= l.max_rate_rad_s);
}

bool PlantModel::update_latch(bool armed, double elapsed_s) {
  Impl& m = *impl_;
  if (!m.world->target_body) return false;
  if (!armed || !latch_ready()) {
    m.latch_held_s = -1;
    return false;
  }
  m.latch_held_s = m.latch_held_s < 0 ? 0 : m.latch_held_s + elapsed_s;
  // Half a step of slack, so that hold_s = 1.0 closes after exactly 1.0 s of steps.
  const double hold = m.world->target_spec->latch.hold_s;
  if (hold > 0 && m.latch_held_s < hold - 1e-9 * std::max(1.0, hold) - 0.5 * elapsed_s) return false;
  attach_target();
  return true;
}

void PlantModel::attach_target() {
  Impl& m = *impl_;
  World& w = *m.world;
  if (!w.target_body) return;
  const SimTK::State& old = m.integrator->getState();
  w.system.realize(old, SimTK::Stage::Velocity);

  // The welded motions: every u but the target's, which follow from the last link's. With
  // u- = T u_m + (the target's own motion), the perfectly plastic impulse gives
  // u_m = (T'MT)^-1 T'M u-: it minimises the kinetic energy of the velocity jump and, since
  // every rigid motion of the whole system is a welded motion, keeps the momentum exactly.
  const int nu = old.getNU();
  const int t0 = w.target.getFirstUIndex(old);
  if (t0 != nu - 6) throw std::logic_error("attach_target: the target's speeds are expected last");
  const int nm = nu - 6;
  SimTK::Matrix M_s;
  w.matter.calcM(old, M_s);
  const SimTK::Transform X_GL = w.last().getBodyTransform(old);
  const SimTK::Transform X_GT = w.target.getBodyTransform(old);
  const SimTK::Transform X_LT = ~X_GL * X_GT;
  SimTK::Matrix JF_s;  // 6 x nu: [w; v] of the target origin as a point of the last link
  w.matter.calcFrameJacobian(old, w.last().getMobilizedBodyIndex(), X_LT.p(), JF_s);
  Eigen::MatrixXd M(nu, nu), T = Eigen::MatrixXd::Zero(nu, nm);
  Eigen::VectorXd u(nu);
  for (int r = 0; r < nu; ++r) {
    u(r) = old.getU()[r];
    for (int c = 0; c < nu; ++c) M(r, c) = M_s(r, c);
  }
  for (int c = 0; c < nm; ++c) {
    T(c, c) = 1;
    for (int r = 0; r < 6; ++r) T(t0 + r, c) = JF_s(r, c);
  }
  const Eigen::MatrixXd TtM = T.transpose() * M;
  const Eigen::VectorXd u_m = (TtM * T).ldlt().solve(TtM * u);

  // The merged body: the target's mass properties about the link origin, in the link frame.
  Payload payload;
  const SimTK::MassProperties& mt = w.target.getBodyMassProperties(old);  // about its CM, target frame
  const SimTK::Inertia I_T_L = mt.getInertia().reexpress(~X_LT.R());      // target frame -> link frame
  payload.mass_properties =
      SimTK::MassProperties(mt.getMass(), X_LT.p(), I_T_L.shiftFromMassCenter(X_LT.p(), mt.getMass()));
  payload.X_LT = X_LT;
  const ContactEval e = w.contact_eval(old);
  m.frozen_insertion = e.insertion;
  m.frozen_rotation = e.rotation;

  auto merged = std::make_unique<World>(m.scenario.robot, w.target_spec, &payload, m.scenario.plant.base_disturbance_torque_Nm,
                                        m.scenario.environment);
  SimTK::State state = merged->system.getDefaultState();
  state.setTime(old.getTime());
  merged->base.setQFromVector(state, w.base.getQAsVector(old));
  for (std::size_t k = 0; k < w.wheels.size(); ++k) merged->wheels[k].setQFromVector(state, w.wheels[k].getQAsVector(old));
  for (std::size_t i = 0; i < w.links.size(); ++i) merged->links[i].setQFromVector(state, w.links[i].getQAsVector(old));
  if (state.getNU() != nm) throw std::logic_error("attach_target: merged system has an unexpected size");
  for (int r = 0; r < nm; ++r) state.updU()[r] = u_m(r);

  m.integrator.reset();
  m.world = std::move(merged);
  m.set_motor_forces(state, m.pending.joint_torque, m.pending.wheel_torque);
  m.world->system.realize(state, SimTK::Stage::Velocity);
  m.start_integrator(state);
}

void PlantModel::set_state(const GeneralizedState& g) {
  Impl& m = *impl_;
  World& w = *m.world;
  check_size(g.joint_angles_rad, w.links.size(), "joint_angles_rad");
  check_size(g.joint_rates_rad_s, w.links.size(), "joint_rates_rad_s");
  check_size(g.wheel_angles_rad, w.wheels.size(), "wheel_angles_rad");
  check_size(g.wheel_speeds_rad_s, w.wheels.size(), "wheel_speeds_rad_s");

  // A discontinuous change of the continuous state: edit a copy (time and held torques are
  // kept) and restart the integrator from it.
  SimTK::State state = m.integrator->getState();
  const SimTK::Quaternion quat(SimTK::Vec4(g.base_quaternion[0], g.base_quaternion[1], g.base_quaternion[2],
                                           g.base_quaternion[3]));  // normalizes
  w.base.setQToFitRotation(state, SimTK::Rotation(quat));
  w.base.setQToFitTranslation(state, SimTK::Vec3(g.base_position_m[0], g.base_position_m[1], g.base_position_m[2]));
  for (std::size_t i = 0; i < w.links.size(); ++i) w.links[i].setAngle(state, g.joint_angles_rad[i]);
  for (std::size_t k = 0; k < w.wheels.size(); ++k) w.wheels[k].setAngle(state, g.wheel_angles_rad[k]);
  w.base.setUToFitAngularVelocity(state, SimTK::Vec3(g.base_angular_velocity_rad_s[0],
                                                     g.base_angular_velocity_rad_s[1],
                                                     g.base_angular_velocity_rad_s[2]));
  w.base.setUToFitLinearVelocity(state, SimTK::Vec3(g.base_linear_velocity_m_s[0], g.base_linear_velocity_m_s[1],
                                                    g.base_linear_velocity_m_s[2]));
  for (std::size_t i = 0; i < w.links.size(); ++i) w.links[i].setRate(state, g.joint_rates_rad_s[i]);
  for (std::size_t k = 0; k < w.wheels.size(); ++k) w.wheels[k].setRate(state, g.wheel_speeds_rad_s[k]);
  w.system.realize(state, SimTK::Stage::Velocity);
  m.integrator->initialize(state);
}

PlantModel::Accelerations PlantModel::accelerations(const std::vector<double>& joint_torque_Nm,
                                                    const std::vector<double>& wheel_torque_Nm) const {
  const Impl& m = *impl_;
  const World& w = *m.world;
  check_size(joint_torque_Nm, w.links.size(), "joint torques");
  check_size(wheel_torque_Nm, w.wheels.size(), "wheel torques");

  // Work on a copy: its DiscreteForces variable is the copy's own, so neither the held
  // torques nor the integrator's state are touched.
  SimTK::State state = m.integrator->getState();
  m.set_motor_forces(state, joint_torque_Nm, wheel_torque_Nm);
  w.system.realize(state, SimTK::Stage::Acceleration);

  Accelerations a;
  a.base_angular_acceleration_rad_s2 = to_array(w.base.getBodyAngularAcceleration(state));
  a.base_linear_acceleration_m_s2 = to_array(w.base.getBodyOriginAcceleration(state));  // origin = base CM
  for (const auto& link : w.links) a.joint_accelerations_rad_s2.push_back(link.getOneUDot(state, 0));
  for (const auto& wheel : w.wheels) a.wheel_accelerations_rad_s2.push_back(wheel.getOneUDot(state, 0));
  return a;
}

bool PlantModel::step_latch(const std::vector<std::string>& actions, int64_t step, double dt_s) {
  if (!has_target() || target_attached()) return false;
  return update_latch(has_action(actions, wire::kArmLatch), step > 0 ? dt_s : 0.0);
}

}  // namespace ffsr
