// The orbit environment (see environment.hpp).
#include "environment.hpp"

#include <algorithm>
#include <cmath>

#include "ffsr/deploying.hpp"

namespace ffsr::environment {

Eigen::Matrix3d orbit_to_inertial(const EnvironmentSpec& env, double t) {
  if (!env.orbit) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(-env.orbit->rate_rad_s * t, Eigen::Vector3d::UnitY()).toRotationMatrix();
}

Eigen::Vector3d orbit_rate_inertial(const EnvironmentSpec& env) {
  return env.orbit ? Eigen::Vector3d(0, -env.orbit->rate_rad_s, 0) : Eigen::Vector3d::Zero();
}

Eigen::Vector3d magnetic_field_inertial(const EnvironmentSpec& env, double t) {
  if (!env.orbit || !env.magnetic_field) return Eigen::Vector3d::Zero();
  deploying::EnvironmentParams p;
  p.orbit.altitude_m = env.orbit->altitude_m;
  p.orbit.earth_radius_m = env.orbit->earth_radius_m;
  p.orbit.inclination_rad = env.orbit->inclination_rad;
  p.orbit.orbit_rate_rad_s = env.orbit->rate_rad_s;
  p.orbit.time_since_ascending_node_at_start_s = env.orbit->time_since_ascending_node_s;
  p.earth_dipole_T_m3 = env.earth_dipole_T_m3;
  return orbit_to_inertial(env, t) * deploying::geomagnetic_field_orbit(p, t);
}

Loads loads(const EnvironmentSpec& env, double t, const std::vector<BodyPose>& bodies) {
  Loads out;
  out.body.resize(bodies.size());
  if (!env.orbit) return out;
  const Eigen::Matrix3d R_GO = orbit_to_inertial(env, t);
  const double w2 = env.orbit->rate_rad_s * env.orbit->rate_rad_s;
  if (env.gravity_gradient) {
    const Eigen::Vector3d u = R_GO.col(2);  // nadir
    for (std::size_t b = 0; b < bodies.size(); ++b) {
      const BodyPose& p = bodies[b];
      const Eigen::Vector3d& r = p.cm_from_system_cm;
      BodyLoad& l = out.body[b];
      l.force += -w2 * p.mass * (r - 3 * u.dot(r) * u);
      l.torque += 3 * w2 * u.cross(p.central_inertia * u);
      out.gravity_gradient += l.torque + r.cross(-w2 * p.mass * (r - 3 * u.dot(r) * u));
    }
  }
  if (env.aerodynamics) {
    const Eigen::Vector3d v_hat = R_GO.col(0);
    const double v0 = env.orbit->rate_rad_s * (env.orbit->earth_radius_m + env.orbit->altitude_m);
    const double pressure = env.atmospheric_density_kg_m3 * v0 * v0;
    Eigen::Vector3d drag = Eigen::Vector3d::Zero();
    double mass = 0;
    for (std::size_t b = 0; b < bodies.size(); ++b) {
      const BodyPose& p = bodies[b];
      mass += p.mass;
      if (!p.faces) continue;
      for (const FaceSpec& f : *p.faces) {
        const Eigen::Vector3d n = p.R_GB * Eigen::Vector3d(f.normal[0], f.normal[1], f.normal[2]);
        const Eigen::Vector3d c = p.R_GB * Eigen::Vector3d(f.centre_m[0], f.centre_m[1], f.centre_m[2]);
        const Eigen::Vector3d F = -pressure * f.area_m2 * std::max(0.0, n.dot(v_hat)) * v_hat;
        out.body[b].force += F;
        out.body[b].torque += c.cross(F);
        out.aerodynamic += (p.cm_from_system_cm + c).cross(F);
        drag += F;
      }
    }
    // The drag's share at every CM: no net force, the same torque about the system CM.
    if (mass > 0)
      for (std::size_t b = 0; b < bodies.size(); ++b) out.body[b].force -= bodies[b].mass / mass * drag;
  }
  return out;
}

}  // namespace ffsr::environment

namespace ffsr::environment {

HingeSample hinge_profile(const HingeProfileSpec& p, double t) {
  constexpr double kTwoPi = 6.283185307179586476925;
  HingeSample s;
  const double span = p.final_angle_rad - p.initial_angle_rad;
  const double tau = (t - p.start_s) / p.duration_s;
  if (tau <= 0) {
    s.angle = p.initial_angle_rad;
  } else if (tau >= 1) {
    s.angle = p.final_angle_rad;
  } else if (p.shape == "linear") {
    s.angle = p.initial_angle_rad + span * tau;
    s.rate = span / p.duration_s;
  } else {  // "smooth"
    s.angle = p.initial_angle_rad + span * (tau - std::sin(kTwoPi * tau) / kTwoPi);
    s.rate = span / p.duration_s * (1 - std::cos(kTwoPi * tau));
    s.acceleration = span / (p.duration_s * p.duration_s) * kTwoPi * std::sin(kTwoPi * tau);
  }
  return s;
}

}  // namespace ffsr::environment
