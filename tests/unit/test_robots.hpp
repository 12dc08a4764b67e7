// Robots the unit tests share: the thesis's Table 4.1 robot and an asymmetric one.
#pragma once

#include "ffsr/scenario.hpp"

namespace ffsr::test_robots {

/// Table 4.1 with the joint layout reconstructed in spec 04 §1.3.
inline RobotSpec thesis_robot() {
  RobotSpec r;
  r.base.mass_kg = 100;
  r.base.inertia_kgm2 = {30, 30, 30};
  r.base.joint1_from_com_m = {0, -0.75, 0};
  for (int k = 0; k < 3; ++k) {
    WheelSpec w;
    w.axis = {k == 0 ? 1.0 : 0.0, k == 1 ? 1.0 : 0.0, k == 2 ? 1.0 : 0.0};
    w.mass_kg = 5;
    w.spin_inertia_kgm2 = 0.3;
    w.transverse_inertia_kgm2 = 0.3;
    r.wheels.push_back(w);
  }
  auto link = [](const char* name, Vec3 axis, Vec3 half, double m, Vec3 I) {
    LinkSpec l;
    l.name = name;
    l.joint_axis = axis;
    l.com_from_joint_m = half;
    l.distal_from_com_m = half;
    l.mass_kg = m;
    l.inertia_kgm2 = I;
    return l;
  };
  r.links.push_back(link("link1", {0, 1, 0}, {0, -0.25, 0}, 8, {0.2, 0.0064, 0.2}));
  r.links.push_back(link("link2", {0, 0, 1}, {-0.5, 0, 0}, 10, {0.008, 0.8, 0.8}));
  r.links.push_back(link("link3", {0, 0, 1}, {-0.5, 0, 0}, 10, {0.008, 0.8, 0.8}));
  return r;
}

/// A spec with no symmetry to hide behind: skewed axes, offsets in every direction, unequal
/// and anisotropic wheels, four links (inertias physically valid: triangle inequality holds).
inline RobotSpec asymmetric_robot() {
  RobotSpec r;
  r.base.mass_kg = 80;
  r.base.inertia_kgm2 = {20, 35, 28};
  r.base.joint1_from_com_m = {0.3, -0.6, 0.2};
  const Vec3 axes[3] = {{1, 0.2, 0}, {0.1, 1, 0.3}, {-0.2, 0.1, 1}};
  for (int k = 0; k < 3; ++k) {
    WheelSpec w;
    w.axis = axes[k];
    w.mass_kg = 3 + k;
    w.spin_inertia_kgm2 = 0.2 + 0.05 * k;
    w.transverse_inertia_kgm2 = 0.12 + 0.03 * k;
    r.wheels.push_back(w);
  }
  auto link = [](Vec3 axis, Vec3 a, Vec3 b, double m, Vec3 I) {
    LinkSpec l;
    l.name = "l";
    l.joint_axis = axis;
    l.com_from_joint_m = a;
    l.distal_from_com_m = b;
    l.mass_kg = m;
    l.inertia_kgm2 = I;
    return l;
  };
  r.links.push_back(link({0, 1, 0.2}, {0.05, -0.3, 0.02}, {0, -0.2, 0.1}, 7, {0.2, 0.03, 0.18}));
  r.links.push_back(link({0.3, 0, 1}, {-0.4, 0.05, 0}, {-0.45, 0, 0.03}, 9, {0.05, 0.7, 0.72}));
  r.links.push_back(link({1, 0.1, 0}, {-0.3, 0.1, 0.05}, {-0.35, -0.05, 0}, 6, {0.05, 0.4, 0.42}));
  r.links.push_back(link({0, 0.2, 1}, {-0.2, 0, 0.1}, {-0.25, 0.02, 0}, 3, {0.03, 0.1, 0.12}));
  return r;
}

}  // namespace ffsr::test_robots
