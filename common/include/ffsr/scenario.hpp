// Typed scenario: the one place a scenario file becomes data. Everything downstream
// reads these structs, never raw JSON. Units are SI; angles in radians (the loader
// converts keys ending in `_deg`).
#pragma once

#include <array>
#include <cstddef>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace ffsr {

using Vec3 = std::array<double, 3>;

/// Thrown for any invalid scenario; what() is one line: "FILE: KEY: expected WHAT, got GOT".
class ScenarioError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Limits the loader enforces, so that no file can crash a process or overflow a clock.
/// Arrays and objects nested deeper than this are refused before any JSON value is built:
/// nlohmann's dump and destructor recurse once per level. The scenarios use 8.
constexpr int kMaxNestingDepth = 64;
/// The scenario `name` and every id or name become parts of file names (results folder,
/// logs/<id>.log, diagnostics_<id>.csv), which Linux caps at 255 bytes.
constexpr std::size_t kMaxNameLength = 64;
/// max_time_s at most this (about 31.7 years): every t_ns = k * dt_ns of a run then stays far
/// inside int64 (9.2e18 ns), with room for the step past the end.
constexpr double kMaxTimeS = 1e9;
/// dt_s at least this: t_ns counts whole nanoseconds, and a smaller step rounds to 0 ns.
constexpr double kMinStepS = 1e-9;

/// One flat face of a body that the rarefied flow can strike (App. A.3): its centre from the
/// body's CM and its outward unit normal, both in the body's frame, and its area. The plant
/// counts a face with A max(0, n . v_hat), v_hat the flow direction in that frame.
struct FaceSpec {
  Vec3 centre_m{};
  Vec3 normal{};
  double area_m2 = 0;
};

/// Free-floating base (thesis body 0; Chapter 3's reference half B1). Inertia is about the
/// base CM, in the base frame.
struct BaseSpec {
  double mass_kg = 0;
  Vec3 inertia_kgm2{};        // principal moments Ixx, Iyy, Izz in the base frame
  Vec3 joint1_from_com_m{};   // thesis 0b_0: base CM -> joint 1, base frame (an arm only)
  std::vector<FaceSpec> faces;  // aerodynamics only
};

/// The prescribed angle of a hinge: `initial` until start_s, `final` from start_s + duration_s,
/// and between them, with tau = (t - start_s)/duration_s,
///   "smooth": initial + (final - initial) [tau - sin(2 pi tau)/(2 pi)] (C2, at rest at both ends:
///             spec 03 §4.1's replacement for the thesis's "linear, then curve fitted");
///   "linear": initial + (final - initial) tau (the thesis's "proportional to time", seed L2114).
/// Angles in [0, pi].
struct HingeProfileSpec {
  std::string shape = "smooth";
  double start_s = 0;
  double duration_s = 0;          // > 0
  double initial_angle_rad = 0;
  double final_angle_rad = 0;
};

/// A body on a hinge of the base whose angle is prescribed (Chapter 3's trailing half B2): the
/// hinge's reaction on the base is part of the dynamics. At hinge angle 0 its frame is parallel
/// to the base frame; at angle d it is turned by d about hinge_axis.
struct AppendageSpec {
  std::string name;
  double mass_kg = 0;
  Vec3 inertia_kgm2{};            // principal moments about its CM, its own frame
  Vec3 hinge_from_base_com_m{};   // the hinge point, base frame
  Vec3 hinge_axis{};              // unit, base frame
  Vec3 com_from_hinge_m{};        // its CM from the hinge point at angle 0, base (= its) frame
  HingeProfileSpec profile;
  std::vector<FaceSpec> faces;    // aerodynamics only
};

/// The DC motor that drives a wheel (Table 3.2, seed L3498-3520) under its PI current loop
/// (ACR, Fig. 3.5) and the +-voltage_limit_V saturation: the commanded torque is the loop's
/// reference; the torque limit and the back-EMF speed limit arise from the motor.
struct DcMotorSpec {
  double resistance_ohm = 1.3;
  double inductance_H = 0.1e-3;
  double torque_constant_Nm_A = 0.031;     // k_mt
  double velocity_constant_V_s = 0.031;    // k_me, V/(rad/s)
  double damping_Nms = 0;                  // B_m
  double voltage_limit_V = 12;
  double current_loop_bandwidth_hz = 1000; // the ACR gains are not printed (spec 03 §5.5)
  bool acr_anti_windup = true;
};

/// One reaction wheel, at the base CM, spinning about `axis` (unit, base frame).
struct WheelSpec {
  Vec3 axis{};
  double mass_kg = 0;                  // carried by the plant as a point mass at the base CM
  double spin_inertia_kgm2 = 0;        // about the spin axis
  double transverse_inertia_kgm2 = 0;  // about any axis normal to the spin axis
  double torque_limit_Nm = 0;          // |motor torque| is clipped to this
  double speed_limit_rad_s = 0;        // torque that would drive |speed| past this is zeroed
  /// The drive: none = an ideal torque source (Chapters 4 and 5); a DC motor otherwise (the
  /// two limits above must then be 0: the motor's own limits hold).
  std::optional<DcMotorSpec> motor;
};

/// Three orthogonal magnetorquers on the base (the `magnetorquers` channel: the dipole in
/// base axes, A m^2); their torque is m x B.
struct MagnetorquerSpec {
  double dipole_limit_A_m2 = 0;        // |m_i| above this scales the whole dipole down; 0 = none
};

/// One arm link with the revolute joint at its proximal end (thesis link i).
/// At zero joint angles every link frame is parallel to the base frame.
struct LinkSpec {
  std::string name;
  Vec3 joint_axis{};           // unit, in the link frame (= parent frame at zero angle)
  Vec3 com_from_joint_m{};     // thesis a_i, link frame
  Vec3 distal_from_com_m{};    // thesis b_i: CM -> next joint, or -> end-effector for the last link
  double mass_kg = 0;
  Vec3 inertia_kgm2{};         // principal moments about the link CM, link frame
  double torque_limit_Nm = 0;  // 0 = unlimited
};

struct RobotSpec {
  BaseSpec base;
  std::vector<AppendageSpec> appendages;  // hinged bodies with prescribed motion (Chapter 3)
  std::vector<WheelSpec> wheels;   // 3 in Chapters 4 and 5, a 4-wheel pyramid in Chapter 3
  std::vector<LinkSpec> links;     // the arm; empty: no arm (Chapter 3)
  std::optional<MagnetorquerSpec> magnetorquers;
};

/// A circular orbit and its orbit (LVLH) frame Sigma_O: X along the velocity, Z to nadir, Y
/// against the orbit normal (spec 03 §1). The plant simulates attitude about the system CM; the
/// orbit enters through the frame's rotation ([0, -rate, 0] in Sigma_O) and the environment.
/// At t = 0 Sigma_O is the inertial frame.
struct OrbitSpec {
  double altitude_m = 470e3;               // Table 3.3
  double earth_radius_m = 6378.137e3;
  double inclination_rad = 83 * 3.14159265358979323846 / 180;
  double rate_rad_s = 0.0011;              // omega_o as printed (Table 3.3)
  double time_since_ascending_node_s = 0;  // t_o(0)
};

/// The orbit environment, each term switchable; every term is logged as a torque.
struct EnvironmentSpec {
  std::optional<OrbitSpec> orbit;        // none: deep space; every term below needs an orbit
  bool gravity_gradient = false;         // (3.11) about the system CM
  bool aerodynamics = false;             // (3.9)-(3.10) on the bodies' faces
  double atmospheric_density_kg_m3 = 1.14e-12;
  bool magnetic_field = false;           // the tilted dipole (3.15); needed by magnetorquers
  double earth_dipole_T_m3 = 7.9e15;
};

/// Initial state. The inertial origin is the system CM at t = 0 (thesis Sigma_I).
struct InitialState {
  std::vector<double> joint_angles_rad;   // size n
  std::vector<double> joint_rates_rad_s;  // size n
  Vec3 base_attitude_rad{};               // Euler angles, sequence `euler_sequence`
  std::string euler_sequence = "XYZ";     // intrinsic: "XYZ" (X-Y'-Z'') or "ZYX"
  Vec3 base_angular_velocity_rad_s{};     // base frame
  Vec3 base_linear_velocity_m_s{};        // inertial
  std::vector<double> wheel_speeds_rad_s; // size = wheels, relative to the base
  /// true (default): the base twist is solved so that total linear and angular momentum
  /// are zero (the thesis's stationary start); the base velocities above must then be 0.
  bool zero_total_momentum = true;
  /// "inertial" (default) or "orbit": base_attitude_rad is then the attitude of the base
  /// relative to the orbit frame and base_angular_velocity_rad_s is omega_ob (base frame); needs
  /// environment.orbit and zero_total_momentum false.
  std::string attitude_reference = "inertial";
};

enum class IntegratorKind { RungeKuttaMerson, RungeKuttaFeldberg, RungeKutta3, Verlet, SemiExplicitEuler2, ExplicitEuler };

/// How the plant models a spacecraft with prescribed hinges.
enum class PlantForm {
  Multibody,       // Simbody: every body, the hinges prescribed (the default)
  VaryingInertia,  // the thesis's form (3.8): one rigid body with J(t) and the J' omega term,
                   // fixed-step RK4 at fixed_step_s (or dt_s); no arm, no target
};

struct PlantConfig {
  PlantForm form = PlantForm::Multibody;
  IntegratorKind integrator = IntegratorKind::RungeKuttaMerson;
  double accuracy = 1e-9;      // error-controlled integrators
  double fixed_step_s = 0;     // > 0: fixed step (integrators that support it); 0 = error control
  /// A constant external torque on the base, inertial frame (thesis §5.5 item 5: D = [0, 0, 0.1]
  /// N m). It is the only external action: with it the angular momentum grows by D t.
  Vec3 base_disturbance_torque_Nm{};
  /// Divergence bounds: a published state past one of these (or not finite) ends the run
  /// `error`, naming the quantity and the step, instead of the integrator grinding on.
  /// |base angular velocity| in rad/s; the shipped scenarios stay below 0.5.
  double max_base_rate_rad_s = 10;
  /// Each |joint rate| in rad/s; Example 2's screwdriver joint peaks at 50 (2880 deg/s).
  double max_joint_rate_rad_s = 200;
  /// Each |wheel speed| in rad/s; 0 = twice that wheel's speed_limit_rad_s (the plant stops
  /// spinning a wheel up at its limit, so a healthy run stays just about at or below it).
  double max_wheel_speed_rad_s = 0;
};

/// How the end-effector tip and the target touch before the rigid connection (spec 05 §2.4).
struct ContactSpec {
  enum class Model {
    Spring,        // (5.19)-(5.23): f_n = k_delta min(delta, 0) along u_n, pushing only
    Screw,         // (5.52)-(5.56): threaded insertion, bilateral axial spring, friction torque
    HuntCrossley,  // Simbody's compliant contact: a sphere at the tip against the target face
  };
  Model model = Model::Spring;
  double stiffness_N_m = 0;            // k_delta (spring, screw)
  // Screw only.
  double pitch_m = 0;                  // p: advance per turn
  double friction_coefficient = 0;     // c
  double screw_diameter_m = 0;         // d; k_t = c d
  double friction_rate_band_rad_s = 0.05;  // |d(theta)/dt| below which the Coulomb torque is linear
  // HuntCrossley only (Simbody HuntCrossleyForce, no friction).
  double hc_stiffness_Pa = 0;          // plane strain modulus of the sphere/face pair
  double hc_dissipation_s_m = 0;       // Hunt-Crossley c
  double tip_radius_m = 0;             // sphere radius; its foremost point is the tip
};

/// When a phase asks for the rigid connection, the latch closes at the first step boundary at
/// which the end-effector is inside this envelope (every bound optional; none = at once).
struct LatchSpec {
  double max_distance_m = -1;          // |r_e - r_tf|; < 0: not checked
  double max_speed_m_s = -1;           // |v_e - v_tf|
  double max_rate_rad_s = -1;          // |w_e - w_t|
  double hold_s = 0;                   // the envelope must hold this long (the latch's closing time)
};

/// A free-floating target body beside the robot (thesis Tables 5.1/5.4/5.2/5.5).
struct TargetSpec {
  double mass_kg = 0;
  Vec3 inertia_kgm2{};                 // principal moments about its CM, target frame
  /// true: the target is placed so that its grapple point is at the end-effector tip at t = 0
  /// (thesis Assumption 6); `position_m` is then not given.
  bool grapple_at_end_effector = false;
  /// With grapple_at_end_effector: where the tip starts from the grapple point, target frame
  /// (a gap along the surface normal, a miss along the surface); zero: at it.
  Vec3 tip_offset_m{};
  Vec3 position_m{};                   // target CM from the robot's CM at t = 0, inertial axes
  Vec3 attitude_rad{};                 // Euler angles (initial_state.euler_sequence)
  Vec3 linear_velocity_m_s{};          // inertial
  Vec3 angular_velocity_rad_s{};       // target frame
  Vec3 grapple_point_m{};              // thesis ta_t: contact point from the target CM, target frame
  Vec3 surface_normal{1, 0, 0};        // thesis tu_n: outward unit normal there, target frame
  ContactSpec contact;
  LatchSpec latch;
};

/// A condition on the published state, true when `signal` is below / above `bound`.
struct Condition {
  enum class Signal {
    EeDistance, EeSpeed, BaseRate, JointRate, WheelSpeed, SimTime, PhaseTime,
    // Need a target (Chapter 5).
    EeToGrappleDistance,  // ee_to_grapple_distance_m: |r_e - r_tf|
    EeToGrappleSpeed,     // ee_to_grapple_speed_m_s: |v_e - v_tf|
    ContactForce,         // contact_force_N: |F_e|
    TargetAttached,       // target_attached: 1 once the rigid connection is made, else 0
    InsertionDepth,       // insertion_depth_m: h of the screw
    TargetRate,           // target_rate_rad_s: |w_t|
  };
  Signal signal = Signal::SimTime;
  bool below = true;           // false: above
  double bound = 0;
  Vec3 goal_m{};               // EeDistance only
};

/// A way out of a phase: after `after_s` of phase time, or when every condition holds
/// for `for_steps` consecutive steps (either may be set; both set = whichever first).
struct PhaseExit {
  std::string to;              // a phase name, or "end"
  std::optional<double> after_s;
  std::vector<Condition> when;
  int for_steps = 1;
};

struct PhaseSpec {
  std::string name;
  std::map<std::string, std::string> assign;               // channel -> active controller id
  std::map<std::string, std::vector<std::string>> shadow;  // channel -> shadow controller ids
  std::vector<PhaseExit> exits;
  /// Arms the latch: from the first step of this phase the plant makes the rigid connection
  /// (end-effector welded to the target) at the first step boundary inside target.latch. Once
  /// made it stays made.
  bool attach_target = false;
};

enum class FaultPolicy { Abort, Hold, Zero, Failover };

struct ChannelSpec {
  std::string name;            // "wheels" or "joints"
  FaultPolicy fault_policy = FaultPolicy::Abort;
  std::string standby;         // Failover only: controller id that takes over
};

/// A controller instance: `type` selects the class, `params` are its typed parameters,
/// kept as a flat map of numeric vectors that the controller library validates.
struct ControllerSpec {
  std::string id;
  std::string type;
  std::map<std::string, std::vector<double>> params;
  std::map<std::string, std::string> string_params;
};

struct RuntimeSpec {
  double step_timeout_s = 0.5;    // wall clock: a missing sample for this long is a fault
  double start_timeout_s = 30;    // wall clock: participants must be matched within this
  double liveliness_lease_s = 0.5;  // wall clock: a process silent this long (dead, stopped) has lost its liveliness
  int domain_id = 0;
  /// Who a participant of the run discovers: "run" (the run's own participants only: a per-run
  /// Cyclone discovery tag, so side-by-side runs cost each other nothing) or "domain" (every
  /// participant of the domain: DDS tools of other vendors, or any tool that cannot set a tag).
  std::string discovery = "run";
};

/// A scenario entry that moves a channel at a step (a scripted live swap).
struct ScheduledAssign {
  long step = 0;
  std::string channel;
  std::string controller;
};

/// A number a run reports in summary.json's `metrics` (docs/scenario.md, `metrics`), evaluated
/// from the run's state.csv at its end (ffsr/metrics.hpp). Every value is in the column's unit
/// (the loader converts `goal_deg` / `band_deg` to radians).
struct MetricSpec {
  enum class Kind {
    SettlingTime,   // the first time from which every column stays within band of its goal to the end
    Max,            // the largest value of the column
    MaxAbs,         // the largest |value|
    MaxError,       // the largest |value - goal|
    TimeSaturated,  // seconds (dt_s per row) with a flag column nonzero, or |value| >= limit
    Rms,            // sqrt(mean((value - goal)^2)), goal 0 by default
    Final,          // value - goal at the last row (goal 0 by default)
  };
  std::string name;
  Kind kind = Kind::Final;
  std::vector<std::string> columns;  // state.csv column names; more than one for settling_time, time_saturated only
  std::vector<double> goals;         // one per column (settling_time), else one; empty: none given
  double band = 0;                   // settling_time: > 0
  double limit = 0;                  // time_saturated on a value column: > 0; 0 = the columns are flags
  std::string phase;                 // empty: every phase; else only the rows of this phase
  std::optional<double> from_s, to_s;  // only the rows with from_s <= t <= to_s
  /// Empty: the columns are state.csv's (or base_euler_1..3, derived from its base
  /// quaternion in `euler_sequence`, the scenario's). A controller id: they are that
  /// controller's diagnostics (diagnostics_<id>.csv), a column "ID.NAME" in the file.
  std::string source;
  std::string euler_sequence = "XYZ";
};

struct Scenario {
  std::string file;            // path it was loaded from
  std::string name;
  double dt_s = 0.01;
  double max_time_s = 60;      // the run ends `completed` with reason "time limit" past this
  RobotSpec robot;
  InitialState initial;
  std::optional<TargetSpec> target;  // none: the robot alone, exactly as without this key
  PlantConfig plant;
  EnvironmentSpec environment;
  std::vector<ControllerSpec> controllers;
  std::map<std::string, ChannelSpec> channels;
  std::vector<PhaseSpec> phases;     // phases[0] is the first
  std::vector<ScheduledAssign> schedule;
  RuntimeSpec runtime;
  std::vector<MetricSpec> metrics;   // in file order; names unique

  const ControllerSpec* find_controller(const std::string& id) const;
  const PhaseSpec* find_phase(const std::string& name) const;
};

/// Channel names the plant knows, with the number of values each carries: joints and
/// joint_force n, wheels the wheel count, magnetorquers 3 (0 without magnetorquers). A channel
/// of width 0 is not the plant's: a phase leaves it out.
int channel_width(const RobotSpec& robot, const std::string& channel);  // -1 if unknown
/// The magnetorquers' channel: the commanded dipole, base axes, A m^2.
inline const char* const kMagnetorquerChannel = "magnetorquers";
/// True if the scenario describes a Chapter 3 spacecraft: an orbit, a hinge, a motor-driven
/// wheel or magnetorquers. Its state then carries the spacecraft block (plant_state.hpp).
bool has_spacecraft_block(const Scenario& scenario);
/// The joint-torque channel of a separate force controller (the force loop of a hybrid
/// motion/force law, the design card's "force" role): the plant applies joints + joint_force,
/// limited together. A phase may leave it out; it is then zero (kUnassignedZero).
inline const char* const kJointForceChannel = "joint_force";
/// What a phase's table names for a channel it leaves out: the zero source ("$zero").
inline const char* const kUnassignedZero = "$zero";
std::vector<std::string> known_channels();

/// Throws ScenarioError (key `controllers[i].type`) if a controller's type is not in `known_types`.
void check_controller_types(const Scenario& scenario, const std::vector<std::string>& known_types);

/// True for the guard signals that need a target (Chapter 5); a scenario without a target
/// may not use them, and a switch they fire logs their values.
bool is_target_signal(Condition::Signal s);

/// Load and validate; throws ScenarioError naming the file and the key.
Scenario load_scenario(const std::string& path);
/// Same, from text (`file` is used in messages only).
Scenario parse_scenario(const std::string& json_text, const std::string& file);

}  // namespace ffsr
