#include "ffsr/state_columns.hpp"

namespace ffsr {
namespace {

void columns(std::string& out, const std::string& base, size_t count, const std::string& unit) {
  for (size_t i = 1; i <= count; ++i) out += "," + base + std::to_string(i) + " {" + unit + "}";
}

/// The columns a scenario with a target adds at the end of each row (Chapter 5).
const char* const kTargetColumns =
    ",ee_qw {1},ee_qx {1},ee_qy {1},ee_qz {1},ee_wx {rad/s},ee_wy {rad/s},ee_wz {rad/s}"
    ",arm_on_base_fx {N},arm_on_base_fy {N},arm_on_base_fz {N}"
    ",arm_on_base_tx {N m},arm_on_base_ty {N m},arm_on_base_tz {N m}"
    ",target_attached {1}"
    ",target_qw {1},target_qx {1},target_qy {1},target_qz {1}"
    ",target_x {m},target_y {m},target_z {m}"
    ",target_wx {rad/s},target_wy {rad/s},target_wz {rad/s}"
    ",target_vx {m/s},target_vy {m/s},target_vz {m/s}"
    ",grapple_x {m},grapple_y {m},grapple_z {m},grapple_vx {m/s},grapple_vy {m/s},grapple_vz {m/s}"
    ",contact_active {1},contact_fx {N},contact_fy {N},contact_fz {N}"
    ",contact_tx {N m},contact_ty {N m},contact_tz {N m}"
    ",contact_normal_force {N},contact_penetration {m},insertion_depth {m},screw_rotation {rad}";

/// The columns a scenario with the spacecraft block adds after those (Chapter 3, spec 03 §10).
std::string spacecraft_columns(const RobotSpec& robot) {
  std::string h =
      ",orbit_qw {1},orbit_qx {1},orbit_qy {1},orbit_qz {1}"
      ",roll_error {rad},pitch_error {rad},yaw_error {rad}"
      ",omega_ob_x {rad/s},omega_ob_y {rad/s},omega_ob_z {rad/s}";
  columns(h, "hinge_angle_", robot.appendages.size(), "rad");
  columns(h, "hinge_rate_", robot.appendages.size(), "rad/s");
  h += ",J_xx {kg m^2},J_yy {kg m^2},J_zz {kg m^2},J_xy {kg m^2},J_xz {kg m^2},J_yz {kg m^2}"
       ",cm_x {m},cm_y {m},cm_z {m}"
       ",B_x {T},B_y {T},B_z {T}"
       ",dipole_x {A m^2},dipole_y {A m^2},dipole_z {A m^2},dipole_saturated {1}"
       ",tau_gg_x {N m},tau_gg_y {N m},tau_gg_z {N m}"
       ",tau_aero_x {N m},tau_aero_y {N m},tau_aero_z {N m}"
       ",tau_mag_x {N m},tau_mag_y {N m},tau_mag_z {N m}";
  const size_t m = robot.wheels.size();
  columns(h, "wheel_torque_cmd_", m, "N m");
  columns(h, "wheel_voltage_", m, "V");
  columns(h, "wheel_current_", m, "A");
  columns(h, "wheel_energy_", m, "J");
  columns(h, "wheel_voltage_saturated_", m, "1");
  return h;
}

std::string robot_columns(const RobotSpec& robot) {
  const size_t n = robot.links.size(), m = robot.wheels.size();
  std::string h = "t {s},step {1},phase {name}";
  h += ",base_qw {1},base_qx {1},base_qy {1},base_qz {1}";
  h += ",base_x {m},base_y {m},base_z {m}";
  h += ",base_wx {rad/s},base_wy {rad/s},base_wz {rad/s}";
  h += ",base_vx {m/s},base_vy {m/s},base_vz {m/s}";
  columns(h, "joint_angle_", n, "rad");
  columns(h, "joint_rate_", n, "rad/s");
  columns(h, "wheel_angle_", m, "rad");
  columns(h, "wheel_speed_", m, "rad/s");
  h += ",ee_x {m},ee_y {m},ee_z {m},ee_vx {m/s},ee_vy {m/s},ee_vz {m/s}";
  h += ",L_x {N m s},L_y {N m s},L_z {N m s},P_x {N s},P_y {N s},P_z {N s}";
  h += ",kinetic_energy {J},max_body_L {N m s},max_body_P {N s}";
  columns(h, "joint_torque_", n, "N m");
  columns(h, "wheel_torque_", m, "N m");
  columns(h, "joint_torque_saturated_", n, "1");
  columns(h, "wheel_torque_saturated_", m, "1");
  columns(h, "wheel_speed_saturated_", m, "1");
  return h + "\n";
}

}  // namespace

std::string state_csv_header(const Scenario& scenario) {
  std::string header = robot_columns(scenario.robot);
  if (scenario.target) header.insert(header.size() - 1, kTargetColumns);
  if (has_spacecraft_block(scenario)) header.insert(header.size() - 1, spacecraft_columns(scenario.robot));
  return header;
}

std::vector<std::string> state_column_names(const Scenario& scenario) {
  const std::string header = state_csv_header(scenario);
  std::vector<std::string> names;
  size_t start = 0;
  while (start < header.size()) {
    size_t end = header.find_first_of(",\n", start);
    const std::string cell = header.substr(start, end - start);
    names.push_back(cell.substr(0, cell.find(" {")));
    start = end + 1;
  }
  return names;
}

}  // namespace ffsr
