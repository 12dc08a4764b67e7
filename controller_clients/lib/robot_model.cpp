// The controllers' space-robot model (see robot_model.hpp). One templated evaluation of
// everything that depends on the joint angles only (`evaluate_shape`) serves two scalar
// types: double for values and a forward-mode dual number for exact derivatives (dH/dphi
// for C, and the time derivatives N', N~'). Nothing here allocates once the workspace exists:
// dynamic matrices are sized in the workspace constructor and every product is `noalias`.
#include "ffsr/robot_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace ffsr {
namespace detail {

/// Forward-mode dual number v + d*eps (eps^2 = 0): d carries one directional derivative.
struct Dual {
  double v = 0;
  double d = 0;
  Dual() = default;
  Dual(double value) : v(value) {}  // NOLINT: implicit, so double constants mix freely
  Dual(double value, double derivative) : v(value), d(derivative) {}
  Dual& operator+=(const Dual& o) { v += o.v; d += o.d; return *this; }
  Dual& operator-=(const Dual& o) { v -= o.v; d -= o.d; return *this; }
  Dual& operator*=(const Dual& o) { d = d * o.v + v * o.d; v *= o.v; return *this; }
  Dual& operator/=(const Dual& o) { d = (d * o.v - v * o.d) / (o.v * o.v); v /= o.v; return *this; }
};
inline Dual operator+(Dual a, const Dual& b) { return a += b; }
inline Dual operator-(Dual a, const Dual& b) { return a -= b; }
inline Dual operator*(Dual a, const Dual& b) { return a *= b; }
inline Dual operator/(Dual a, const Dual& b) { return a /= b; }
inline Dual operator-(const Dual& a) { return {-a.v, -a.d}; }
inline Dual operator+(const Dual& a) { return a; }
inline bool operator<(const Dual& a, const Dual& b) { return a.v < b.v; }
inline bool operator>(const Dual& a, const Dual& b) { return a.v > b.v; }
inline bool operator<=(const Dual& a, const Dual& b) { return a.v <= b.v; }
inline bool operator>=(const Dual& a, const Dual& b) { return a.v >= b.v; }
inline bool operator==(const Dual& a, const Dual& b) { return a.v == b.v && a.d == b.d; }
inline bool operator!=(const Dual& a, const Dual& b) { return !(a == b); }
inline Dual sin(const Dual& a) { return {std::sin(a.v), a.d * std::cos(a.v)}; }
inline Dual cos(const Dual& a) { return {std::cos(a.v), -a.d * std::sin(a.v)}; }
inline Dual sqrt(const Dual& a) {
  const double s = std::sqrt(a.v);
  return {s, a.d / (2 * s)};
}
inline Dual abs(const Dual& a) { return a.v < 0 ? -a : a; }
inline Dual conj(const Dual& a) { return a; }
inline Dual real(const Dual& a) { return a; }
inline Dual imag(const Dual&) { return 0.0; }
inline Dual abs2(const Dual& a) { return a * a; }
inline bool isfinite(const Dual& a) { return std::isfinite(a.v) && std::isfinite(a.d); }

}  // namespace detail
}  // namespace ffsr

namespace Eigen {
template <>
struct NumTraits<ffsr::detail::Dual> : NumTraits<double> {
  using Real = ffsr::detail::Dual;
  using NonInteger = ffsr::detail::Dual;
  using Nested = ffsr::detail::Dual;
  using Literal = ffsr::detail::Dual;
  enum { IsComplex = 0, IsInteger = 0, IsSigned = 1, RequireInitialization = 1, ReadCost = 2, AddCost = 2, MulCost = 3 };
};
}  // namespace Eigen

namespace ffsr {

using detail::Dual;

namespace {

template <class S> using Vec3T = Eigen::Matrix<S, 3, 1>;
template <class S> using Mat3T = Eigen::Matrix<S, 3, 3>;
template <class S> using Mat3XT = Eigen::Matrix<S, 3, Eigen::Dynamic>;
template <class S> using MatXT = Eigen::Matrix<S, Eigen::Dynamic, Eigen::Dynamic>;
template <class S> using VecXT = Eigen::Matrix<S, Eigen::Dynamic, 1>;

template <class S>
Mat3T<S> skew(const Vec3T<S>& v) {
  Mat3T<S> m;
  m << S(0.0), -v.z(), v.y(), v.z(), S(0.0), -v.x(), -v.y(), v.x(), S(0.0);
  return m;
}

/// Rotation by `angle` about the unit axis u (Rodrigues).
template <class S>
Mat3T<S> axis_rotation(const Eigen::Vector3d& u, const S& angle) {
  using std::cos;
  using std::sin;
  using detail::cos;
  using detail::sin;
  const S c = cos(angle), s = sin(angle), t = S(1.0) - c;
  const double x = u.x(), y = u.y(), z = u.z();
  Mat3T<S> R;
  R << t * (x * x) + c, t * (x * y) - s * z, t * (x * z) + s * y,
       t * (x * y) + s * z, t * (y * y) + c, t * (y * z) - s * x,
       t * (x * z) - s * y, t * (y * z) + s * x, t * (z * z) + c;
  return R;
}

/// A0(Phi_S) and Omega_S(Phi_S) (inertial rates w = Omega_S Phi_S'), spec §1.4: the base as a
/// virtual chain of three joints (B.14), Omega_S's columns being their inertial axes.
template <class S>
void attitude_terms(EulerSequence seq, const Vec3T<S>& phi, Mat3T<S>& A0, Mat3T<S>& Omega) {
  const Eigen::Vector3d ex = Eigen::Vector3d::UnitX(), ey = Eigen::Vector3d::UnitY(),
                        ez = Eigen::Vector3d::UnitZ();
  const Mat3T<S> Rx = axis_rotation<S>(ex, phi[0]), Ry = axis_rotation<S>(ey, phi[1]),
                 Rz = axis_rotation<S>(ez, phi[2]);
  if (seq == EulerSequence::XYZ) {
    const Mat3T<S> RxRy = Rx * Ry;
    A0 = RxRy * Rz;
    Omega.col(0) = ex.cast<S>();
    Omega.col(1) = Rx.col(1);
    Omega.col(2) = RxRy.col(2);
  } else {
    const Mat3T<S> RzRy = Rz * Ry;
    A0 = RzRy * Rx;
    Omega.col(0) = RzRy.col(0);
    Omega.col(1) = Rz.col(1);
    Omega.col(2) = ez.cast<S>();
  }
}

enum class Level { Kinematics, Momentum, Inertia };

/// Everything that depends on Phi_M only, for one scalar type. Base frame, from the base CM.
template <class S>
struct Shape {
  VecXT<S> phi;                   // Phi_M (input)
  std::vector<Mat3T<S>> R;        // body i -> base
  std::vector<Vec3T<S>> joint;    // joint i position
  std::vector<Vec3T<S>> axis;     // joint i axis
  std::vector<Vec3T<S>> p;        // CM of body i
  std::vector<Vec3T<S>> rho;      // CM of body i from the system CM
  std::vector<Mat3XT<S>> J_p;     // dp_i/dPhi_M
  std::vector<Mat3XT<S>> J_rho;   // drho_i/dPhi_M
  std::vector<Mat3T<S>> I_B;      // body inertia about its CM, base frame
  Vec3T<S> p_e, r_c;
  Vec3T<S> e;                     // p_e - r_c: the end-effector from the system CM
  Mat3XT<S> J_pe, J_rc;
  Mat3XT<S> J_e;                  // de/dPhi_M
  Mat3T<S> I_lock;
  Mat3XT<S> K;                    // [H_wM, H_wW], 3 x (n+3)
  Mat3XT<S> Linv_K;
  MatXT<S> H;

  Shape(int n, int nw)
      : phi(VecXT<S>::Zero(n)), R(n + 1), joint(n + 1), axis(n + 1), p(n + 1), rho(n + 1),
        J_p(n + 1, Mat3XT<S>::Zero(3, n)), J_rho(n + 1, Mat3XT<S>::Zero(3, n)), I_B(n + 1),
        J_pe(Mat3XT<S>::Zero(3, n)), J_rc(Mat3XT<S>::Zero(3, n)), J_e(Mat3XT<S>::Zero(3, n)), K(Mat3XT<S>::Zero(3, n + nw)),
        Linv_K(Mat3XT<S>::Zero(3, n + nw)), H(MatXT<S>::Zero(n + nw, n + nw)) {}
};

/// The serial chain (B.8), the system CM (B.9-B.10) and, by level, the momentum blocks and the
/// reduced inertia matrix (spec §1.6-1.7). Joint Jacobians are the revolute-joint columns
/// z_j x (p - joint_j), so they are exact for either scalar type.
template <class S>
void evaluate_shape(const RobotModel& m, Shape<S>& s, Level level) {
  const int n = m.n_joints, nw = m.n_wheels;
  s.R[0].setIdentity();
  s.p[0].setZero();
  s.joint[0].setZero();
  s.axis[0].setZero();
  for (int i = 1; i <= n; ++i) {
    const RobotModel::Body& body = m.bodies[i];
    s.axis[i].noalias() = s.R[i - 1] * body.joint_axis.cast<S>();
    s.joint[i] = s.p[i - 1];
    s.joint[i].noalias() += s.R[i - 1] * m.bodies[i - 1].b_m.cast<S>();
    s.R[i].noalias() = s.R[i - 1] * axis_rotation<S>(body.joint_axis, s.phi[i - 1]);
    s.p[i] = s.joint[i];
    s.p[i].noalias() += s.R[i] * body.a_m.cast<S>();
  }
  s.p_e = s.p[n];
  s.p_e.noalias() += s.R[n] * m.bodies[n].b_m.cast<S>();

  s.r_c.setZero();
  s.J_rc.setZero();
  s.J_pe.setZero();
  for (int i = 0; i <= n; ++i) {
    s.J_p[i].setZero();
    for (int j = 1; j <= i; ++j) s.J_p[i].col(j - 1) = s.axis[j].cross(s.p[i] - s.joint[j]);
    const S w(m.bodies[i].cm_weight);
    s.r_c += w * s.p[i];
    s.J_rc += w * s.J_p[i];
  }
  for (int j = 1; j <= n; ++j) s.J_pe.col(j - 1) = s.axis[j].cross(s.p_e - s.joint[j]);
  for (int i = 0; i <= n; ++i) {
    s.rho[i] = s.p[i] - s.r_c;
    s.J_rho[i] = s.J_p[i] - s.J_rc;
  }
  s.e = s.p_e - s.r_c;
  s.J_e = s.J_pe - s.J_rc;
  if (level == Level::Kinematics) return;

  // Base-frame momentum about the system CM: I_lock w_B + K Phi'. The wheel masses sit at the
  // base CM and move with it (B.18), so they are in the base's kinetic mass.
  s.I_lock = m.wheel_inertia_base_kgm2.cast<S>();
  s.K.setZero();
  s.K.rightCols(nw) = m.H_wW.cast<S>();
  for (int i = 0; i <= n; ++i) {
    const RobotModel::Body& body = m.bodies[i];
    s.I_B[i].noalias() = s.R[i] * body.inertia_kgm2.cast<S>() * s.R[i].transpose();
    const Mat3T<S> rx = skew<S>(s.rho[i]);
    const Mat3T<S> m_rx = S(body.mass_kg) * rx;
    s.I_lock += s.I_B[i];
    s.I_lock.noalias() -= m_rx * rx;
    s.K.leftCols(n).noalias() += m_rx * s.J_rho[i];
    for (int j = 1; j <= i; ++j) s.K.col(j - 1).noalias() += s.I_B[i] * s.axis[j];
  }
  if (level == Level::Momentum) return;

  // Metric over (Phi_M', Phi_W') at w_B = 0, then the zero-momentum reduction.
  s.H.setZero();
  for (int i = 0; i <= n; ++i) {
    const S mass(m.bodies[i].mass_kg);
    for (int j = 0; j < n; ++j)
      for (int k = 0; k < n; ++k) s.H(k, j) += mass * s.J_rho[i].col(k).dot(s.J_rho[i].col(j));
    for (int j = 1; j <= i; ++j) {
      const Vec3T<S> Iz = s.I_B[i] * s.axis[j];
      for (int k = 1; k <= i; ++k) s.H(k - 1, j - 1) += s.axis[k].dot(Iz);
    }
  }
  for (int k = 0; k < nw; ++k) s.H(n + k, n + k) += S(m.wheels[k].spin_inertia_kgm2);
  s.Linv_K.noalias() = s.I_lock.inverse() * s.K;
  s.H.noalias() -= s.K.transpose() * s.Linv_K;
}

/// P_e, J_M and J_S of (4.1) from a kinematics-level shape and the attitude terms.
template <class S, class JacobianM>
void end_effector_terms(const Shape<S>& s, const Mat3T<S>& A0, const Mat3T<S>& Omega, Vec3T<S>& P_e,
                        JacobianM& J_M, Mat3T<S>& J_S) {
  P_e.noalias() = A0 * s.e;
  J_M.noalias() = A0 * s.J_e;
  for (int j = 0; j < 3; ++j) J_S.col(j) = Omega.col(j).cross(P_e);
}

template <class Derived>
auto derivative_part(const Eigen::MatrixBase<Derived>& x) {
  return x.unaryExpr([](const Dual& v) { return v.d; });
}

void check_size(const VectorRef& v, int expected, const char* what) {
  if (v.size() != expected)
    throw std::invalid_argument(std::string(what) + ": expected " + std::to_string(expected) + " values, got " +
                                std::to_string(v.size()));
}

}  // namespace

struct RobotWorkspace::Scratch {
  Shape<double> shape;
  Shape<Dual> dual;
  Eigen::MatrixXd D;        // D_ij = sum_k dH_ik/dphi_j Phi'_k (Christoffel terms)
  Eigen::VectorXd rhs;      // forward_dynamics
  Eigen::MatrixXd task_tmp; // N~' N~^-1
  Eigen::LLT<Eigen::MatrixXd> llt;
  Mat3XT<Dual> J_M_dual;    // J_M along a direction (task_space_map)
  Mat3XT<Dual> N_dual;      // N's bottom-left block along a direction (coordinate_map)

  explicit Scratch(int n, int nw)
      : shape(n, nw), dual(n, nw), D(Eigen::MatrixXd::Zero(n + nw, n + nw)), rhs(Eigen::VectorXd::Zero(n + nw)),
        task_tmp(Eigen::MatrixXd::Zero(6, 6)), llt(n + nw), J_M_dual(Mat3XT<Dual>::Zero(3, n)),
        N_dual(Mat3XT<Dual>::Zero(3, n)) {}
};

// ---------------------------------------------------------------------------------------
// Model and workspace
// ---------------------------------------------------------------------------------------

EulerSequence euler_sequence_from_string(const std::string& name) {
  if (name == "XYZ") return EulerSequence::XYZ;
  if (name == "ZYX") return EulerSequence::ZYX;
  throw std::invalid_argument("euler_sequence: expected \"XYZ\" or \"ZYX\", got \"" + name + "\"");
}

namespace {
Eigen::Vector3d to_eigen(const Vec3& v) { return {v[0], v[1], v[2]}; }

Eigen::Vector3d unit_axis(const Vec3& v, const std::string& what) {
  const Eigen::Vector3d a = to_eigen(v);
  if (!(a.norm() > 1e-12)) throw std::invalid_argument(what + ": axis must be non-zero");
  return a.normalized();
}

Eigen::Matrix3d principal_inertia(const Vec3& I, double scale, const std::string& what) {
  if (!(I[0] >= 0 && I[1] >= 0 && I[2] >= 0)) throw std::invalid_argument(what + ": inertia must be >= 0");
  return scale * to_eigen(I).asDiagonal().toDenseMatrix();
}
}  // namespace

RobotModel make_robot_model(const RobotSpec& spec, const ModelOptions& options) {
  if (spec.links.empty()) throw std::invalid_argument("robot: at least one link is required");
  if (spec.wheels.size() != 3)
    throw std::invalid_argument("robot.wheels: the model needs exactly 3 reaction wheels, got " +
                                std::to_string(spec.wheels.size()));
  if (!(options.mass_scale > 0) || !(options.inertia_scale > 0))
    throw std::invalid_argument("ModelOptions: mass_scale and inertia_scale must be > 0");
  if (!(spec.base.mass_kg > 0)) throw std::invalid_argument("robot.base.mass_kg: must be > 0");

  const double sm = options.mass_scale, si = options.inertia_scale;
  const size_t bodies = spec.links.size() + 1;
  for (const auto* scales : {&options.body_mass_scale, &options.body_inertia_scale})
    if (!scales->empty() && (scales->size() != bodies || std::any_of(scales->begin(), scales->end(), [](double x) { return !(x > 0); })))
      throw std::invalid_argument("ModelOptions: body scales must be " + std::to_string(bodies) + " numbers > 0 (base, links)");
  auto body_scale = [](const std::vector<double>& scales, size_t body) { return scales.empty() ? 1.0 : scales[body]; };
  RobotModel m;
  m.options = options;
  m.n_joints = static_cast<int>(spec.links.size());
  m.n_wheels = 3;

  double wheel_mass = 0;
  m.wheel_inertia_base_kgm2.setZero();
  for (std::size_t k = 0; k < spec.wheels.size(); ++k) {
    const WheelSpec& w = spec.wheels[k];
    const std::string what = "robot.wheels[" + std::to_string(k) + "]";
    if (!(w.mass_kg >= 0) || !(w.spin_inertia_kgm2 > 0) || !(w.transverse_inertia_kgm2 >= 0))
      throw std::invalid_argument(what + ": mass must be >= 0, spin inertia > 0, transverse inertia >= 0");
    RobotModel::Wheel wheel;
    wheel.axis = unit_axis(w.axis, what);
    wheel.mass_kg = sm * w.mass_kg;
    wheel.spin_inertia_kgm2 = si * w.spin_inertia_kgm2;
    wheel.transverse_inertia_kgm2 = si * w.transverse_inertia_kgm2;
    wheel_mass += wheel.mass_kg;
    const Eigen::Matrix3d uu = wheel.axis * wheel.axis.transpose();
    m.wheel_inertia_base_kgm2 +=
        wheel.transverse_inertia_kgm2 * (Eigen::Matrix3d::Identity() - uu) + wheel.spin_inertia_kgm2 * uu;
    m.H_wW.col(static_cast<Eigen::Index>(k)) = wheel.spin_inertia_kgm2 * wheel.axis;
    m.wheels.push_back(wheel);
  }
  Eigen::Matrix3d axes;
  for (int k = 0; k < 3; ++k) axes.col(k) = m.wheels[k].axis;
  if (std::abs(axes.determinant()) < 1e-6)
    throw std::invalid_argument("robot.wheels: the three spin axes must be linearly independent");
  m.H_wW_inv = m.H_wW.inverse();

  RobotModel::Body base;
  const double base_mass = sm * body_scale(options.body_mass_scale, 0) * spec.base.mass_kg;
  base.mass_kg = base_mass + wheel_mass;  // B.18, B.20: wheels move with the base CM
  base.cm_weight = base_mass + (options.wheel_mass_in_cm ? wheel_mass : 0.0);
  base.inertia_kgm2 = principal_inertia(spec.base.inertia_kgm2, si * body_scale(options.body_inertia_scale, 0), "robot.base");
  base.joint_axis.setZero();
  base.a_m.setZero();
  base.b_m = to_eigen(spec.base.joint1_from_com_m);
  m.bodies.push_back(base);
  for (std::size_t i = 0; i < spec.links.size(); ++i) {
    const LinkSpec& l = spec.links[i];
    const std::string what = "robot.links[" + std::to_string(i) + "]";
    if (!(l.mass_kg >= 0)) throw std::invalid_argument(what + ": mass must be >= 0");
    RobotModel::Body body;
    body.mass_kg = sm * body_scale(options.body_mass_scale, i + 1) * l.mass_kg;
    body.cm_weight = body.mass_kg;
    body.inertia_kgm2 = principal_inertia(l.inertia_kgm2, si * body_scale(options.body_inertia_scale, i + 1), what);
    body.joint_axis = unit_axis(l.joint_axis, what + ".joint_axis");
    body.a_m = to_eigen(l.com_from_joint_m);
    body.b_m = to_eigen(l.distal_from_com_m);
    m.bodies.push_back(body);
  }
  m.cm_mass_kg = 0;
  for (const auto& b : m.bodies) m.cm_mass_kg += b.cm_weight;
  for (auto& b : m.bodies) b.cm_weight /= m.cm_mass_kg;  // B.10: k_ij are built from m_i / m_g
  return m;
}

RobotWorkspace::RobotWorkspace(const RobotModel& model) {
  const int n = model.n_joints, nw = model.n_wheels, dof = n + nw;
  link_rotation.assign(n + 1, Eigen::Matrix3d::Identity());
  joint_position.assign(n + 1, Eigen::Vector3d::Zero());
  joint_axis.assign(n + 1, Eigen::Vector3d::Zero());
  com_position.assign(n + 1, Eigen::Vector3d::Zero());
  rho.assign(n + 1, Eigen::Vector3d::Zero());
  system_com.setZero();
  end_effector_base.setZero();
  A0.setIdentity();
  P_e.setZero();
  J_M = Eigen::MatrixXd::Zero(3, n);
  J_S.setZero();
  I_lock.setZero();
  H_wM = Eigen::MatrixXd::Zero(3, n);
  H_wW = model.H_wW;
  E.setIdentity();
  H_ms = Eigen::MatrixXd::Zero(3, n);
  H_ws.setZero();
  H = C = H_dot = Eigen::MatrixXd::Zero(dof, dof);
  dH_dphi.assign(n, Eigen::MatrixXd::Zero(dof, dof));
  N = N_inv = N_dot = A = B = Eigen::MatrixXd::Zero(dof, dof);
  Phi_dot = Phi_ddot = q_ddot = Eigen::VectorXd::Zero(dof);
  N_tilde = N_tilde_dot = Eigen::MatrixXd::Zero(6, dof);
  N_tilde_inv = A_tilde = B_tilde = Eigen::MatrixXd::Zero(dof, 6);
  scratch = std::make_unique<Scratch>(n, nw);
}

RobotWorkspace::~RobotWorkspace() = default;
RobotWorkspace::RobotWorkspace(RobotWorkspace&&) noexcept = default;
RobotWorkspace& RobotWorkspace::operator=(RobotWorkspace&&) noexcept = default;

// ---------------------------------------------------------------------------------------
// Kinematics
// ---------------------------------------------------------------------------------------

namespace {
/// Double-valued shape at phi_M, copied into the public kinematics fields.
void evaluate(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M, Level level) {
  check_size(phi_M, model.n_joints, "phi_M");
  Shape<double>& s = ws.scratch->shape;
  s.phi = phi_M;
  evaluate_shape(model, s, level);
  for (int i = 0; i <= model.n_joints; ++i) {
    ws.link_rotation[i] = s.R[i];
    ws.joint_position[i] = s.joint[i];
    ws.joint_axis[i] = s.axis[i];
    ws.com_position[i] = s.p[i];
    ws.rho[i] = s.rho[i];
  }
  ws.system_com = s.r_c;
  ws.end_effector_base = s.p_e;
  if (level == Level::Kinematics) return;
  ws.I_lock = s.I_lock;
  ws.H_wM = s.K.leftCols(model.n_joints);
  if (level == Level::Inertia) ws.H = s.H;
}

/// Loads phi_M (value) and a direction (derivative) into the dual shape.
void seed_dual(Shape<Dual>& d, const VectorRef& phi_M, const VectorRef& direction) {
  for (Eigen::Index j = 0; j < phi_M.size(); ++j) d.phi[j] = Dual(phi_M[j], direction[j]);
}

Vec3T<Dual> dual_vec3(const Eigen::Vector3d& v, const Eigen::Vector3d& dv) {
  return {Dual(v[0], dv[0]), Dual(v[1], dv[1]), Dual(v[2], dv[2])};
}
}  // namespace

void forward_kinematics(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M) {
  evaluate(model, ws, phi_M, Level::Kinematics);
}

const Eigen::Vector3d& end_effector_position(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M,
                                             const Eigen::Vector3d& phi_S) {
  evaluate(model, ws, phi_M, Level::Kinematics);
  Eigen::Matrix3d Omega;
  attitude_terms<double>(model.options.euler_sequence, phi_S, ws.A0, Omega);
  end_effector_terms<double>(ws.scratch->shape, ws.A0, Omega, ws.P_e, ws.J_M, ws.J_S);
  return ws.P_e;
}

BaseMotion base_motion(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q, const VectorRef& q_dot) {
  const int n = model.n_joints;
  check_size(q, n + 3, "q");
  check_size(q_dot, n + 3, "q_dot");
  evaluate(model, ws, q.head(n), Level::Kinematics);
  const Eigen::Vector3d phi_S = q.tail<3>(), phi_S_dot = q_dot.tail<3>();
  Eigen::Matrix3d A0, Omega;
  attitude_terms<double>(model.options.euler_sequence, phi_S, A0, Omega);
  const Shape<double>& s = ws.scratch->shape;
  const Eigen::Vector3d w_B = A0.transpose() * (Omega * phi_S_dot);
  const Eigen::Vector3d rho0_dot = s.J_rho[0] * q_dot.head(n);
  BaseMotion b;
  b.position_m = A0 * s.rho[0];
  b.linear_velocity_m_s = A0 * (w_B.cross(s.rho[0]) + rho0_dot);
  b.angular_velocity_rad_s = A0 * w_B;
  return b;
}

// ---------------------------------------------------------------------------------------
// Momentum
// ---------------------------------------------------------------------------------------

const Eigen::Matrix3d& locked_inertia(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M) {
  evaluate(model, ws, phi_M, Level::Momentum);
  return ws.I_lock;
}

void momentum_blocks(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M,
                     const Eigen::Vector3d& phi_S) {
  evaluate(model, ws, phi_M, Level::Momentum);
  ws.H_wW = model.H_wW;
  ws.E = body_rate_matrix(model.options.euler_sequence, phi_S);
  // (4.3) with H_S = A0 I_lock E, H_M = A0 H_wM, H_W = A0 H_wW: the A0 cancels.
  const Eigen::Matrix3d EL_inv = -(ws.I_lock * ws.E).inverse();
  ws.H_ms.noalias() = EL_inv * ws.H_wM;
  ws.H_ws.noalias() = EL_inv * ws.H_wW;
}

Eigen::Vector3d attitude_rate_from_momentum(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M,
                                            const Eigen::Vector3d& phi_S, const VectorRef& phi_M_dot,
                                            const Eigen::Vector3d& phi_W_dot) {
  check_size(phi_M_dot, model.n_joints, "phi_M_dot");
  momentum_blocks(model, ws, phi_M, phi_S);
  Eigen::Vector3d phi_S_dot;  // fixed-size target: no temporary for the 3 x n product
  phi_S_dot.noalias() = ws.H_ms * phi_M_dot;
  phi_S_dot.noalias() += ws.H_ws * phi_W_dot;
  return phi_S_dot;
}

// ---------------------------------------------------------------------------------------
// Dynamics
// ---------------------------------------------------------------------------------------

const Eigen::MatrixXd& inertia_matrix(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M) {
  evaluate(model, ws, phi_M, Level::Inertia);
  return ws.H;
}

const Eigen::MatrixXd& coriolis_matrix(const RobotModel& model, RobotWorkspace& ws, const VectorRef& phi_M,
                                       const VectorRef& Phi_dot) {
  const int n = model.n_joints;
  check_size(Phi_dot, model.dof(), "Phi_dot");
  inertia_matrix(model, ws, phi_M);
  RobotWorkspace::Scratch& sc = *ws.scratch;
  // dH/dphi_k exactly: one dual pass per joint with the k-th unit direction.
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) sc.dual.phi[j] = Dual(phi_M[j], j == k ? 1.0 : 0.0);
    evaluate_shape(model, sc.dual, Level::Inertia);
    ws.dH_dphi[k] = derivative_part(sc.dual.H);
  }
  // H' = sum_k dH/dphi_k Phi'_k (H does not depend on Phi_W);
  // C = 1/2 (H' + D - D^T), D_ij = sum_k dH_ik/dPhi_j Phi'_k (the Christoffel form of (B.26)).
  ws.H_dot.setZero();
  sc.D.setZero();
  for (int k = 0; k < n; ++k) {
    ws.H_dot += Phi_dot[k] * ws.dH_dphi[k];
    sc.D.col(k).noalias() = ws.dH_dphi[k] * Phi_dot;
  }
  ws.C = 0.5 * (ws.H_dot + sc.D - sc.D.transpose());
  return ws.C;
}

void coordinate_map(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q, const VectorRef& q_dot) {
  const int n = model.n_joints;
  check_size(q, n + 3, "q");
  check_size(q_dot, n + 3, "q_dot");
  const Eigen::Vector3d phi_S = q.tail<3>();
  momentum_blocks(model, ws, q.head(n), phi_S);

  // (4.6): Phi_W' = -H_wW^-1 (H_wM Phi_M' + I_lock E Phi_S'), from BH_0 = 0.
  ws.N.setZero();
  ws.N.topLeftCorner(n, n).setIdentity();
  ws.N.bottomLeftCorner(3, n).noalias() = -model.H_wW_inv * ws.H_wM;
  ws.N.bottomRightCorner(3, 3).noalias() = -model.H_wW_inv * (ws.I_lock * ws.E);
  ws.N_inv.setZero();
  ws.N_inv.topLeftCorner(n, n).setIdentity();
  ws.N_inv.bottomLeftCorner(3, n) = ws.H_ms;
  ws.N_inv.bottomRightCorner(3, 3) = ws.H_ws;
  ws.Phi_dot.noalias() = ws.N * q_dot;

  // N' along q': one dual pass with direction q'.
  RobotWorkspace::Scratch& sc = *ws.scratch;
  seed_dual(sc.dual, q.head(n), q_dot.head(n));
  evaluate_shape(model, sc.dual, Level::Momentum);
  Mat3T<Dual> A0, Omega;
  attitude_terms<Dual>(model.options.euler_sequence, dual_vec3(phi_S, q_dot.tail<3>()), A0, Omega);
  const Mat3T<Dual> LE = sc.dual.I_lock * (A0.transpose() * Omega);
  const Mat3T<Dual> Hinv = -model.H_wW_inv.cast<Dual>();
  ws.N_dot.setZero();
  sc.N_dual.noalias() = Hinv * sc.dual.K.leftCols(n);
  ws.N_dot.bottomLeftCorner(3, n) = derivative_part(sc.N_dual);
  ws.N_dot.bottomRightCorner(3, 3) = derivative_part(Hinv * LE);
}

Eigen::Vector3d wheel_rates(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q, const VectorRef& q_dot) {
  const int n = model.n_joints;
  check_size(q, n + 3, "q");
  check_size(q_dot, n + 3, "q_dot");
  momentum_blocks(model, ws, q.head(n), q.tail<3>());
  const Eigen::Vector3d phi_S_dot = q_dot.tail<3>();
  Eigen::Vector3d h;  // base-frame momentum of the arm and the locked system, without the wheels
  h.noalias() = ws.H_wM * q_dot.head(n);
  h.noalias() += ws.I_lock * (ws.E * phi_S_dot);
  return -model.H_wW_inv * h;
}

void joint_space_dynamics(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q, const VectorRef& q_dot) {
  coordinate_map(model, ws, q, q_dot);
  coriolis_matrix(model, ws, q.head(model.n_joints), ws.Phi_dot);
  ws.A.noalias() = ws.H * ws.N;
  ws.B.noalias() = ws.H * ws.N_dot;
  ws.B.noalias() += ws.C * ws.N;
}

const Eigen::VectorXd& forward_dynamics(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q,
                                        const VectorRef& q_dot, const VectorRef& tau) {
  check_size(tau, model.dof(), "tau");
  joint_space_dynamics(model, ws, q, q_dot);
  RobotWorkspace::Scratch& sc = *ws.scratch;
  sc.rhs = tau;
  sc.rhs.noalias() -= ws.C * ws.Phi_dot;
  sc.llt.compute(ws.H);
  ws.Phi_ddot = sc.llt.solve(sc.rhs);
  sc.rhs = ws.Phi_ddot;
  sc.rhs.noalias() -= ws.N_dot * q_dot;
  ws.q_ddot.noalias() = ws.N_inv * sc.rhs;
  return ws.q_ddot;
}

// ---------------------------------------------------------------------------------------
// Task space
// ---------------------------------------------------------------------------------------

void task_space_map(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q, const VectorRef& q_dot) {
  const int n = model.n_joints;
  if (n != 3) throw std::logic_error("task space X = [Phi_S; P_e] needs n = 3 joints (N~ square)");
  check_size(q, n + 3, "q");
  check_size(q_dot, n + 3, "q_dot");
  end_effector_position(model, ws, q.head(n), q.tail<3>());
  ws.N_tilde.setZero();
  ws.N_tilde.topRightCorner(3, 3).setIdentity();
  ws.N_tilde.bottomLeftCorner(3, n) = ws.J_M;
  ws.N_tilde.bottomRightCorner(3, 3) = ws.J_S;
  const Eigen::Matrix3d J_M3 = ws.J_M.leftCols<3>();  // fixed size: the 3x3 inverse is closed-form
  const Eigen::Matrix3d J_M_inv = J_M3.inverse();
  ws.N_tilde_inv.setZero();
  ws.N_tilde_inv.topLeftCorner(3, 3).noalias() = -J_M_inv * ws.J_S;
  ws.N_tilde_inv.topRightCorner(3, 3) = J_M_inv;
  ws.N_tilde_inv.bottomLeftCorner(3, 3).setIdentity();

  // N~' = [[0, 0], [J_M', J_S']] along q': one dual kinematics pass.
  RobotWorkspace::Scratch& sc = *ws.scratch;
  seed_dual(sc.dual, q.head(n), q_dot.head(n));
  evaluate_shape(model, sc.dual, Level::Kinematics);
  Mat3T<Dual> A0, Omega, J_S;
  Vec3T<Dual> P_e;
  attitude_terms<Dual>(model.options.euler_sequence, dual_vec3(q.tail<3>(), q_dot.tail<3>()), A0, Omega);
  end_effector_terms<Dual>(sc.dual, A0, Omega, P_e, sc.J_M_dual, J_S);
  ws.N_tilde_dot.setZero();
  ws.N_tilde_dot.bottomLeftCorner(3, n) = derivative_part(sc.J_M_dual);
  ws.N_tilde_dot.bottomRightCorner(3, 3) = derivative_part(J_S);
}

void task_space_dynamics(const RobotModel& model, RobotWorkspace& ws, const VectorRef& q, const VectorRef& q_dot) {
  joint_space_dynamics(model, ws, q, q_dot);
  task_space_map(model, ws, q, q_dot);
  RobotWorkspace::Scratch& sc = *ws.scratch;
  ws.A_tilde.noalias() = ws.A * ws.N_tilde_inv;
  sc.task_tmp.noalias() = ws.N_tilde_dot * ws.N_tilde_inv;
  ws.B_tilde.noalias() = ws.B * ws.N_tilde_inv;
  ws.B_tilde.noalias() -= ws.A_tilde * sc.task_tmp;
}

// ---------------------------------------------------------------------------------------
// Attitude
// ---------------------------------------------------------------------------------------

Eigen::Matrix3d attitude_matrix(EulerSequence seq, const Eigen::Vector3d& phi_S) {
  Eigen::Matrix3d A0, Omega;
  attitude_terms<double>(seq, phi_S, A0, Omega);
  return A0;
}

Eigen::Matrix3d inertial_rate_matrix(EulerSequence seq, const Eigen::Vector3d& phi_S) {
  Eigen::Matrix3d A0, Omega;
  attitude_terms<double>(seq, phi_S, A0, Omega);
  return Omega;
}

Eigen::Matrix3d body_rate_matrix(EulerSequence seq, const Eigen::Vector3d& phi_S) {
  Eigen::Matrix3d A0, Omega;
  attitude_terms<double>(seq, phi_S, A0, Omega);
  return A0.transpose() * Omega;
}

Eigen::Vector3d attitude_from_rotation(EulerSequence seq, const Eigen::Matrix3d& A) {
  auto clamp1 = [](double x) { return std::max(-1.0, std::min(1.0, x)); };
  if (seq == EulerSequence::XYZ)  // A = Rx(a) Ry(b) Rz(c): A02 = sin b, A12 = -sin a cos b, ...
    return {std::atan2(-A(1, 2), A(2, 2)), std::asin(clamp1(A(0, 2))), std::atan2(-A(0, 1), A(0, 0))};
  // A = Rz(c) Ry(b) Rx(a): A20 = -sin b, A21 = cos b sin a, A10 = sin c cos b
  return {std::atan2(A(2, 1), A(2, 2)), -std::asin(clamp1(A(2, 0))), std::atan2(A(1, 0), A(0, 0))};
}

Eigen::Vector3d attitude_from_quaternion(EulerSequence seq, const std::array<double, 4>& q) {
  const Eigen::Quaterniond quat(q[0], q[1], q[2], q[3]);
  return attitude_from_rotation(seq, quat.normalized().toRotationMatrix());
}

std::array<double, 4> quaternion_from_attitude(EulerSequence seq, const Eigen::Vector3d& phi_S) {
  Eigen::Quaterniond quat(attitude_matrix(seq, phi_S));
  quat.normalize();
  if (quat.w() < 0) quat.coeffs() = -quat.coeffs();
  return {quat.w(), quat.x(), quat.y(), quat.z()};
}

Eigen::Vector3d attitude_rate_from_angular_velocity(EulerSequence seq, const Eigen::Vector3d& phi_S,
                                                    const Eigen::Vector3d& omega_inertial) {
  return inertial_rate_matrix(seq, phi_S).inverse() * omega_inertial;
}

Eigen::Vector3d angular_velocity_from_attitude_rate(EulerSequence seq, const Eigen::Vector3d& phi_S,
                                                    const Eigen::Vector3d& phi_S_dot) {
  return inertial_rate_matrix(seq, phi_S) * phi_S_dot;
}

namespace {
/// Omega_S and its time derivative along phi_S_dot.
void inertial_rate_and_derivative(EulerSequence seq, const Eigen::Vector3d& phi_S, const Eigen::Vector3d& phi_S_dot,
                                  Eigen::Matrix3d& Omega, Eigen::Matrix3d& Omega_dot) {
  Mat3T<Dual> A0, Om;
  attitude_terms<Dual>(seq, dual_vec3(phi_S, phi_S_dot), A0, Om);
  Omega = Om.unaryExpr([](const Dual& v) { return v.v; });
  Omega_dot = derivative_part(Om);
}
}  // namespace

Eigen::Vector3d attitude_acceleration_from_angular_acceleration(EulerSequence seq, const Eigen::Vector3d& phi_S,
                                                                const Eigen::Vector3d& phi_S_dot,
                                                                const Eigen::Vector3d& omega_dot_inertial) {
  Eigen::Matrix3d Omega, Omega_dot;
  inertial_rate_and_derivative(seq, phi_S, phi_S_dot, Omega, Omega_dot);
  return Omega.inverse() * (omega_dot_inertial - Omega_dot * phi_S_dot);
}

Eigen::Vector3d angular_acceleration_from_attitude(EulerSequence seq, const Eigen::Vector3d& phi_S,
                                                   const Eigen::Vector3d& phi_S_dot,
                                                   const Eigen::Vector3d& phi_S_ddot) {
  Eigen::Matrix3d Omega, Omega_dot;
  inertial_rate_and_derivative(seq, phi_S, phi_S_dot, Omega, Omega_dot);
  return Omega * phi_S_ddot + Omega_dot * phi_S_dot;
}

void control_state_from_plant(const RobotModel& model, const std::array<double, 4>& base_quaternion_wxyz,
                              const std::array<double, 3>& base_angular_velocity_inertial,
                              const std::vector<double>& joint_angles_rad, const std::vector<double>& joint_rates_rad_s,
                              Eigen::VectorXd& q, Eigen::VectorXd& q_dot) {
  const int n = model.n_joints;
  if (static_cast<int>(joint_angles_rad.size()) != n || static_cast<int>(joint_rates_rad_s.size()) != n)
    throw std::invalid_argument("control_state_from_plant: expected " + std::to_string(n) + " joint angles and rates");
  q.resize(n + 3);
  q_dot.resize(n + 3);
  const EulerSequence seq = model.options.euler_sequence;
  const Eigen::Vector3d phi_S = attitude_from_quaternion(seq, base_quaternion_wxyz);
  const Eigen::Vector3d omega(base_angular_velocity_inertial[0], base_angular_velocity_inertial[1],
                              base_angular_velocity_inertial[2]);
  for (int j = 0; j < n; ++j) {
    q[j] = joint_angles_rad[j];
    q_dot[j] = joint_rates_rad_s[j];
  }
  q.tail<3>() = phi_S;
  q_dot.tail<3>() = attitude_rate_from_angular_velocity(seq, phi_S, omega);
}

void control_state_from_plant(const RobotModel& model, const PlantSnapshot& snapshot, Eigen::VectorXd& q,
                              Eigen::VectorXd& q_dot) {
  control_state_from_plant(model, snapshot.base_quaternion, snapshot.base_angular_velocity_rad_s,
                           snapshot.joint_angles_rad, snapshot.joint_rates_rad_s, q, q_dot);
}

}  // namespace ffsr
