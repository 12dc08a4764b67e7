// The Simbody plant: the free-floating three-link space robot of the thesis (Table 4.1,
// spec 04 §1.3): a free base (body 0), reaction wheels pinned at the base CM, and a serial
// arm of pin joints. No gravity, no external forces: linear and angular momentum are
// conserved, and the only inputs are the joint and wheel motor torques.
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

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace ffsr {

namespace {

/// Fraction of the base mass lent to a massless wheel (see Impl::build).
constexpr double kBorrowedWheelMass = 1e-9;

SimTK::Vec3 to_vec3(const Vec3& v) { return SimTK::Vec3(v[0], v[1], v[2]); }

std::array<double, 3> to_array(const SimTK::Vec3& v) { return {v[0], v[1], v[2]}; }

/// A rotation whose Z axis is `axis` (given in the frame the rotation is expressed in).
/// A Pin mobilizer always turns about the Z axis of its F and M frames, so this is how a
/// joint or wheel axis is pointed. For an axis already along +Z this is the identity.
SimTK::Rotation z_onto(const Vec3& axis, const std::string& what) {
  const SimTK::Vec3 a = to_vec3(axis);
  if (!(a.norm() > 0)) throw std::invalid_argument(what + ": axis must be non-zero");
  return SimTK::Rotation(SimTK::UnitVec3(a), SimTK::ZAxis);
}

/// Base attitude ᵃA_0 from [roll, pitch, yaw] = [a, b, c] about base x, y, z (spec 04 §1.4).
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

}  // namespace

struct PlantModel::Impl {
  // Declaration order is construction order: every subsystem refers to `system`, the
  // force elements to `matter`, and the integrator (declared last, destroyed first) to all.
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  SimTK::GeneralForceSubsystem forces{system};
  // The motor torques: one mobility force per joint and wheel, held in the State as a
  // discrete variable, so changing it between steps needs no re-initialisation.
  SimTK::Force::DiscreteForces motors{forces, matter};

  SimTK::MobilizedBody::Free base;
  std::vector<SimTK::MobilizedBody::Pin> wheels;
  std::vector<SimTK::MobilizedBody::Pin> links;
  SimTK::Vec3 ee_station;  // on the last link: a_n + b_n, link frame

  std::vector<WheelSpec> wheel_specs;
  std::vector<LinkSpec> link_specs;

  std::unique_ptr<SimTK::Integrator> integrator;

  // Torques (after limits) and flags: `pending` were set by set_torques() and act over the
  // step in progress; `applied` are those of the step that ended at the current instant.
  struct Applied {
    std::vector<double> joint_torque, wheel_torque;
    std::vector<uint8_t> joint_sat, wheel_sat, wheel_speed_sat;
  };
  Applied pending, applied;

  explicit Impl(const Scenario& scenario);
  void build(const RobotSpec& robot);
  SimTK::State initial_state(const InitialState& init);
  void set_motor_forces(SimTK::State& state, const std::vector<double>& joint_torque,
                        const std::vector<double>& wheel_torque) const;
};

PlantModel::Impl::Impl(const Scenario& scenario)
    : wheel_specs(scenario.robot.wheels), link_specs(scenario.robot.links) {
  if (scenario.robot.links.empty()) throw std::invalid_argument("robot.links: expected at least one link");
  build(scenario.robot);

  const SimTK::State state = initial_state(scenario.initial);

  integrator.reset(make_integrator(system, scenario.plant.integrator));
  integrator->setAccuracy(scenario.plant.accuracy);
  if (scenario.plant.fixed_step_s > 0) integrator->setFixedStepSize(scenario.plant.fixed_step_s);
  // No interpolation: every state we report is a real integration point, exactly at the
  // requested time, and the torques change exactly at step boundaries.
  integrator->setAllowInterpolation(false);
  integrator->initialize(state);

  const std::size_t n = links.size(), w = wheels.size();
  for (Applied* a : {&pending, &applied}) {
    a->joint_torque.assign(n, 0.0);
    a->wheel_torque.assign(w, 0.0);
    a->joint_sat.assign(n, 0);
    a->wheel_sat.assign(w, 0);
    a->wheel_speed_sat.assign(w, 0);
  }
}

void PlantModel::Impl::build(const RobotSpec& robot) {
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
    const SimTK::Body::Rigid link_body(SimTK::MassProperties(ls.mass_kg, a_i, I_origin));
    links.emplace_back(parent, SimTK::Transform(R, joint_in_parent), link_body, SimTK::Transform(R, SimTK::Vec3(0)));
    parent = links.back();
    joint_in_parent = a_i + b_i;  // thesis l_i = a_i + b_i, in link i's frame
  }
  ee_station = joint_in_parent;  // last link: a_n + b_n is the end-effector

  system.realizeTopology();
}

SimTK::State PlantModel::Impl::initial_state(const InitialState& init) {
  check_size(init.joint_angles_rad, links.size(), "initial.joint_angles_rad");
  check_size(init.joint_rates_rad_s, links.size(), "initial.joint_rates_rad_s");
  check_size(init.wheel_speeds_rad_s, wheels.size(), "initial.wheel_speeds_rad_s");

  SimTK::State state = system.getDefaultState();

  // ---- Configuration. The base position is found below; wheel angles start at zero.
  const SimTK::Rotation R_GB = base_attitude(init.base_attitude_rad, init.euler_sequence);
  base.setQToFitRotation(state, R_GB);
  base.setQToFitTranslation(state, SimTK::Vec3(0));
  for (std::size_t i = 0; i < links.size(); ++i) links[i].setAngle(state, init.joint_angles_rad[i]);
  for (auto& wheel : wheels) wheel.setAngle(state, 0.0);

  // The inertial origin is the system CM at t = 0 (thesis Σ_I, r_g = 0). Every body hangs
  // off the base, so translating the base by -r_g moves the whole system there.
  system.realize(state, SimTK::Stage::Position);
  const SimTK::Vec3 r_g = matter.calcSystemMassCenterLocationInGround(state);
  base.setQToFitTranslation(state, -r_g);

  // ---- Velocities: the joint and wheel rates are given; the base twist is either given or
  // solved for zero total momentum.
  state.updU() = 0;
  for (std::size_t i = 0; i < links.size(); ++i) links[i].setRate(state, init.joint_rates_rad_s[i]);
  for (std::size_t k = 0; k < wheels.size(); ++k) wheels[k].setRate(state, init.wheel_speeds_rad_s[k]);

  if (init.zero_total_momentum) {
    // Momentum about the origin is linear in the generalized speeds: h = h(u_rel) + A u_base,
    // with u_base the Free mobilizer's 6 speeds. Build A column by column by probing with
    // unit base speeds (all other speeds zero), then solve A u_base = -h(u_rel). A is the
    // locked system's spatial inertia about the origin, mapped to the base twist (ω_0 and
    // the base CM velocity): invertible whenever the system has mass and inertia.
    system.realize(state, SimTK::Stage::Velocity);
    const SimTK::SpatialVec h_rel = matter.calcSystemMomentumAboutGroundOrigin(state);
    Eigen::Matrix<double, 6, 6> A;
    Eigen::Matrix<double, 6, 1> rhs;
    SimTK::State probe = state;
    for (int c = 0; c < 6; ++c) {
      probe.updU() = 0;
      SimTK::Vec6 u(0);
      u[c] = 1;
      base.setU(probe, u);
      system.realize(probe, SimTK::Stage::Velocity);
      const SimTK::SpatialVec h = matter.calcSystemMomentumAboutGroundOrigin(probe);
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
    base.setU(state, u_base);
  } else {
    // The scenario gives ω_0 in the base frame; the Free mobilizer wants it in Ground.
    base.setUToFitAngularVelocity(state, R_GB * to_vec3(init.base_angular_velocity_rad_s));
    base.setUToFitLinearVelocity(state, to_vec3(init.base_linear_velocity_m_s));
  }

  // Zero motor torques until the first set_torques().
  set_motor_forces(state, std::vector<double>(links.size(), 0.0), std::vector<double>(wheels.size(), 0.0));
  system.realize(state, SimTK::Stage::Velocity);
  return state;
}

void PlantModel::Impl::set_motor_forces(SimTK::State& state, const std::vector<double>& joint_torque,
                                        const std::vector<double>& wheel_torque) const {
  // A mobility force on a Pin is a torque on the child about the pin axis and the opposite
  // torque on the parent: exactly a joint motor (link i vs. link i-1) or a wheel motor
  // (wheel vs. base).
  for (std::size_t i = 0; i < links.size(); ++i)
    motors.setOneMobilityForce(state, links[i], SimTK::MobilizerUIndex(0), joint_torque[i]);
  for (std::size_t k = 0; k < wheels.size(); ++k)
    motors.setOneMobilityForce(state, wheels[k], SimTK::MobilizerUIndex(0), wheel_torque[k]);
}

// ---------------------------------------------------------------------------------------

PlantModel::PlantModel(const Scenario& scenario) : impl_(std::make_unique<Impl>(scenario)) {}

PlantModel::~PlantModel() = default;

void PlantModel::set_torques(const std::vector<double>& joint_torque_Nm, const std::vector<double>& wheel_torque_Nm) {
  Impl& m = *impl_;
  check_size(joint_torque_Nm, m.links.size(), "joint torques");
  check_size(wheel_torque_Nm, m.wheels.size(), "wheel torques");

  // Changes go to the integrator's advanced state (= its current state, no interpolation).
  // The DiscreteForces variable invalidates Stage::Dynamics, so the next step recomputes
  // the derivatives with the new torques; no re-initialisation is needed.
  SimTK::State& state = m.integrator->updAdvancedState();
  Impl::Applied& p = m.pending;

  for (std::size_t i = 0; i < m.links.size(); ++i) {
    double tau = joint_torque_Nm[i];
    const double limit = m.link_specs[i].torque_limit_Nm;
    p.joint_sat[i] = 0;
    if (limit > 0 && std::abs(tau) > limit) {
      tau = std::copysign(limit, tau);
      p.joint_sat[i] = 1;
    }
    p.joint_torque[i] = tau;
  }

  for (std::size_t k = 0; k < m.wheels.size(); ++k) {
    double tau = wheel_torque_Nm[k];
    const WheelSpec& ws = m.wheel_specs[k];
    p.wheel_sat[k] = 0;
    p.wheel_speed_sat[k] = 0;
    if (ws.torque_limit_Nm > 0 && std::abs(tau) > ws.torque_limit_Nm) {
      tau = std::copysign(ws.torque_limit_Nm, tau);
      p.wheel_sat[k] = 1;
    }
    // At the speed limit the motor may brake the wheel but not spin it up further.
    const double speed = m.wheels[k].getRate(state);
    if (ws.speed_limit_rad_s > 0 && std::abs(speed) >= ws.speed_limit_rad_s && tau * speed > 0) {
      tau = 0;
      p.wheel_speed_sat[k] = 1;
    }
    p.wheel_torque[k] = tau;
  }

  m.set_motor_forces(state, p.joint_torque, p.wheel_torque);
}

void PlantModel::advance_to(double t_s) {
  Impl& m = *impl_;
  SimTK::Integrator& integ = *m.integrator;
  if (!(t_s > integ.getTime()))
    throw std::invalid_argument("advance_to: time " + std::to_string(t_s) + " is not after the current time " +
                                std::to_string(integ.getTime()));
  // stepTo() may return early without reaching t (right after initialize() it returns
  // StartOfContinuousInterval without advancing; it can also return ReachedStepLimit), so
  // loop until the integrator is really at t. Failures are thrown by stepTo() itself.
  while (integ.getTime() < t_s) {
    const SimTK::Integrator::SuccessfulStepStatus status = integ.stepTo(t_s);
    if (status == SimTK::Integrator::EndOfSimulation)
      throw std::runtime_error("plant integrator ended the simulation at t = " + std::to_string(integ.getTime()));
  }
  m.applied = m.pending;
}

double PlantModel::time_s() const { return impl_->integrator->getTime(); }

PlantSnapshot PlantModel::snapshot() const {
  const Impl& m = *impl_;
  const SimTK::State& state = m.integrator->getState();
  // Realizing only fills the state's cache; it leaves the trajectory untouched.
  m.system.realize(state, SimTK::Stage::Velocity);

  PlantSnapshot s;
  // The Free mobilizer's quaternion (w, x, y, z), read from q rather than recomputed from
  // the rotation matrix, so its sign stays continuous in time. q is not guaranteed unit.
  const SimTK::Vec7& q = m.base.getQ(state);
  const double qn = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  s.base_quaternion = {q[0] / qn, q[1] / qn, q[2] / qn, q[3] / qn};
  s.base_position_m = to_array(m.base.getBodyOriginLocation(state));
  s.base_angular_velocity_rad_s = to_array(m.base.getBodyAngularVelocity(state));
  s.base_linear_velocity_m_s = to_array(m.base.getBodyOriginVelocity(state));

  for (const auto& link : m.links) {
    s.joint_angles_rad.push_back(link.getAngle(state));
    s.joint_rates_rad_s.push_back(link.getRate(state));
  }
  for (const auto& wheel : m.wheels) {
    s.wheel_angles_rad.push_back(wheel.getAngle(state));
    s.wheel_speeds_rad_s.push_back(wheel.getRate(state));
  }

  const SimTK::MobilizedBody::Pin& last = m.links.back();
  s.end_effector_position_m = to_array(last.findStationLocationInGround(state, m.ee_station));
  s.end_effector_velocity_m_s = to_array(last.findStationVelocityInGround(state, m.ee_station));

  const SimTK::SpatialVec h = m.matter.calcSystemMomentumAboutGroundOrigin(state);
  s.angular_momentum_Nms = to_array(h[0]);
  s.linear_momentum_Ns = to_array(h[1]);
  s.kinetic_energy_J = m.matter.calcKineticEnergy(state);

  // Per-body momentum about the ground origin: L = I_c ω + m r_c × v_c, P = m v_c.
  for (int b = 1; b < m.matter.getNumBodies(); ++b) {
    const SimTK::MobilizedBody& mb = m.matter.getMobilizedBody(SimTK::MobilizedBodyIndex(b));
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
  return s;
}

void PlantModel::set_state(const GeneralizedState& g) {
  Impl& m = *impl_;
  check_size(g.joint_angles_rad, m.links.size(), "joint_angles_rad");
  check_size(g.joint_rates_rad_s, m.links.size(), "joint_rates_rad_s");
  check_size(g.wheel_angles_rad, m.wheels.size(), "wheel_angles_rad");
  check_size(g.wheel_speeds_rad_s, m.wheels.size(), "wheel_speeds_rad_s");

  // A discontinuous change of the continuous state: edit a copy (time and held torques are
  // kept) and restart the integrator from it.
  SimTK::State state = m.integrator->getState();
  const SimTK::Quaternion quat(SimTK::Vec4(g.base_quaternion[0], g.base_quaternion[1], g.base_quaternion[2],
                                           g.base_quaternion[3]));  // normalizes
  m.base.setQToFitRotation(state, SimTK::Rotation(quat));
  m.base.setQToFitTranslation(state, SimTK::Vec3(g.base_position_m[0], g.base_position_m[1], g.base_position_m[2]));
  for (std::size_t i = 0; i < m.links.size(); ++i) m.links[i].setAngle(state, g.joint_angles_rad[i]);
  for (std::size_t k = 0; k < m.wheels.size(); ++k) m.wheels[k].setAngle(state, g.wheel_angles_rad[k]);
  m.base.setUToFitAngularVelocity(state, SimTK::Vec3(g.base_angular_velocity_rad_s[0],
                                                     g.base_angular_velocity_rad_s[1],
                                                     g.base_angular_velocity_rad_s[2]));
  m.base.setUToFitLinearVelocity(state, SimTK::Vec3(g.base_linear_velocity_m_s[0], g.base_linear_velocity_m_s[1],
                                                    g.base_linear_velocity_m_s[2]));
  for (std::size_t i = 0; i < m.links.size(); ++i) m.links[i].setRate(state, g.joint_rates_rad_s[i]);
  for (std::size_t k = 0; k < m.wheels.size(); ++k) m.wheels[k].setRate(state, g.wheel_speeds_rad_s[k]);
  m.system.realize(state, SimTK::Stage::Velocity);
  m.integrator->initialize(state);
}

PlantModel::Accelerations PlantModel::accelerations(const std::vector<double>& joint_torque_Nm,
                                                    const std::vector<double>& wheel_torque_Nm) const {
  const Impl& m = *impl_;
  check_size(joint_torque_Nm, m.links.size(), "joint torques");
  check_size(wheel_torque_Nm, m.wheels.size(), "wheel torques");

  // Work on a copy: its DiscreteForces variable is the copy's own, so neither the held
  // torques nor the integrator's state are touched.
  SimTK::State state = m.integrator->getState();
  m.set_motor_forces(state, joint_torque_Nm, wheel_torque_Nm);
  m.system.realize(state, SimTK::Stage::Acceleration);

  Accelerations a;
  a.base_angular_acceleration_rad_s2 = to_array(m.base.getBodyAngularAcceleration(state));
  a.base_linear_acceleration_m_s2 = to_array(m.base.getBodyOriginAcceleration(state));  // origin = base CM
  for (const auto& link : m.links) a.joint_accelerations_rad_s2.push_back(link.getOneUDot(state, 0));
  for (const auto& wheel : m.wheels) a.wheel_accelerations_rad_s2.push_back(wheel.getOneUDot(state, 0));
  return a;
}

}  // namespace ffsr
