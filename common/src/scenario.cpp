// Scenario loading and validation: JSON text -> typed Scenario, or one ScenarioError
// "FILE: KEY: expected WHAT, got GOT" naming the first problem found.
#include "ffsr/scenario.hpp"
#include "ffsr/state_columns.hpp"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <set>
#include <utility>

#include <nlohmann/json.hpp>

namespace ffsr {

namespace {

// ordered_json keeps the file's key order, so "the first unknown key" is the first in the file.
using json = nlohmann::ordered_json;

constexpr double kPi = 3.14159265358979323846;
constexpr double kRadPerDeg = kPi / 180.0;

// ---------------------------------------------------------------------------------------
// Message helpers

/// Escape control characters so that every message stays on one line.
std::string one_line(const std::string& s) {
  std::string out;
  out.reserve(s.size());
  for (unsigned char c : s) {
    if (c == '\n') {
      out += "\\n";
    } else if (c == '\r') {
      out += "\\r";
    } else if (c == '\t') {
      out += "\\t";
    } else if (c < 0x20 || c == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    } else {
      out += static_cast<char>(c);
    }
  }
  return out;
}

/// Anything from the file that a message quotes (a value, a key, a token) is cut to 60
/// characters, so that a message stays a line even when the file holds a 100 kB string.
std::string shortened(std::string s) {
  constexpr std::size_t kMax = 60;
  if (s.size() > kMax) {
    std::size_t cut = kMax - 3;
    while (cut > 0 && (static_cast<unsigned char>(s[cut]) & 0xC0) == 0x80) --cut;  // UTF-8 boundary
    s = s.substr(0, cut) + "...";
  }
  return s;
}

/// A JSON value as it would appear in the file, shortened if long.
std::string describe(const json& v) { return shortened(v.dump(-1, ' ', false, json::error_handler_t::replace)); }

std::string as_json_string(const std::string& s) { return describe(json(s)); }

std::string join(const std::vector<std::string>& items, const std::string& sep = ", ") {
  std::string out;
  for (std::size_t i = 0; i < items.size(); ++i) {
    if (i) out += sep;
    out += items[i];
  }
  return out;
}

std::string sub(const std::string& path, const std::string& key) {
  return path.empty() ? shortened(key) : path + "." + shortened(key);
}
std::string idx(const std::string& path, std::size_t i) { return path + "[" + std::to_string(i) + "]"; }
std::string shown(const std::string& path) { return path.empty() ? "(root)" : path; }

bool is_identifier(const std::string& s) {
  if (s.empty() || s.size() > kMaxNameLength) return false;
  return std::all_of(s.begin(), s.end(), [](unsigned char c) { return std::isalnum(c) || c == '_'; });
}

// The scenario name starts the results folder's name: no '/', no leading '.' ("..", hidden
// folders), nothing a shell or a terminal would read as more than one word or line.
bool is_run_name(const std::string& s) {
  if (s.empty() || s.size() > kMaxNameLength || s[0] == '.') return false;
  return std::all_of(s.begin(), s.end(),
                     [](unsigned char c) { return std::isalnum(c) || c == '_' || c == '.' || c == '-'; });
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

[[noreturn]] void throw_error(const std::string& file, const std::string& key, const std::string& what,
                              const std::string& got) {
  throw ScenarioError(one_line(file + ": " + shown(key) + ": expected " + what + ", got " + got));
}

[[noreturn]] void throw_missing(const std::string& file, const std::string& key, const std::string& what) {
  throw ScenarioError(one_line(file + ": " + shown(key) + ": expected " + what + ", missing"));
}

// ---------------------------------------------------------------------------------------
// Syntax pass: a SAX handler that only checks, so that parse errors, number overflow and
// duplicate keys (which nlohmann would silently collapse) are reported with their key.

class CheckingSax {
 public:
  using number_integer_t = json::number_integer_t;
  using number_unsigned_t = json::number_unsigned_t;
  using number_float_t = json::number_float_t;
  using string_t = json::string_t;
  using binary_t = json::binary_t;

  std::string error_key;
  std::string error_what;
  std::string error_got;

  bool null() { return value(); }
  bool boolean(bool) { return value(); }
  bool number_integer(number_integer_t) { return value(); }
  bool number_unsigned(number_unsigned_t) { return value(); }
  bool number_float(number_float_t, const string_t&) { return value(); }
  bool string(string_t&) { return value(); }
  bool binary(binary_t&) { return value(); }

  bool start_object(std::size_t) { return open(true); }
  bool key(string_t& k) {
    Frame& f = frames_.back();
    f.key = k;
    if (!f.keys.insert(k).second) {
      error_key = path(false);
      error_what = "each key once";
      error_got = "a duplicate key";
      return false;
    }
    return true;
  }
  bool end_object() {
    frames_.pop_back();
    return true;
  }
  bool start_array(std::size_t) { return open(false); }
  bool end_array() {
    frames_.pop_back();
    return true;
  }
  bool parse_error(std::size_t, const std::string& last_token, const nlohmann::detail::exception& ex) {
    if (ex.id == 406) {  // number overflow: the value would be +-inf
      error_key = path(true);
      error_what = "a finite number";
      error_got = shortened(last_token);
      return false;
    }
    std::string msg = ex.what();
    const auto close = msg.find("] ");
    if (msg.rfind("[json.exception.", 0) == 0 && close != std::string::npos) msg = msg.substr(close + 2);
    // The token read is all of an unterminated or invalid string, up to the whole file.
    const std::string read = "last read: '" + last_token + "'";
    if (const auto at = msg.find(read); at != std::string::npos)
      msg.replace(at, read.size(), "last read: '" + shortened(last_token) + "'");
    error_key = "(json)";
    error_what = "valid JSON";
    error_got = msg;
    return false;
  }

 private:
  struct Frame {
    bool object;
    std::string key;
    long index;
    std::set<std::string> keys;
  };
  std::vector<Frame> frames_;

  bool value() {
    if (!frames_.empty() && !frames_.back().object) ++frames_.back().index;
    return true;
  }
  // Stops the parse at the first level too deep, before any DOM of that depth exists.
  bool open(bool object) {
    value();
    if (frames_.size() >= static_cast<std::size_t>(kMaxNestingDepth)) {
      error_key = path(false);
      error_what = "arrays and objects nested at most " + std::to_string(kMaxNestingDepth) + " deep";
      error_got = "a level deeper";
      return false;
    }
    frames_.push_back(Frame{object, {}, -1, {}});
    return true;
  }
  // pending: the value being read has not been announced yet (array index + 1).
  std::string path(bool pending) const {
    std::string p;
    for (std::size_t i = 0; i < frames_.size(); ++i) {
      const Frame& f = frames_[i];
      if (f.object) {
        p = sub(p, f.key);
      } else {
        long k = f.index + ((pending && i + 1 == frames_.size()) ? 1 : 0);
        p = idx(p, static_cast<std::size_t>(std::max(0L, k)));
      }
    }
    return p;
  }
};

// ---------------------------------------------------------------------------------------
// Typed pass

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  [[noreturn]] void fail(const std::string& key, const std::string& what, const std::string& got) const {
    throw_error(file_, key, what, got);
  }
  [[noreturn]] void missing(const std::string& key, const std::string& what) const {
    throw_missing(file_, key, what);
  }

  // -- objects --------------------------------------------------------------------------
  void object(const json& v, const std::string& path, const std::vector<std::string>& allowed) const {
    if (!v.is_object()) fail(path, "an object", describe(v));
    for (const auto& item : v.items()) {
      if (std::find(allowed.begin(), allowed.end(), item.key()) == allowed.end())
        fail(sub(path, item.key()), "one of " + join(allowed), "an unknown key");
    }
  }
  const json& required(const json& obj, const std::string& path, const std::string& key) const {
    auto it = obj.find(key);
    if (it == obj.end()) missing(path, "key \"" + key + "\"");
    return *it;
  }
  static const json* optional(const json& obj, const std::string& key) {
    auto it = obj.find(key);
    return it == obj.end() ? nullptr : &*it;
  }
  const json& array(const json& v, const std::string& path, bool non_empty, const std::string& of) const {
    if (!v.is_array() || (non_empty && v.empty()))
      fail(path, std::string(non_empty ? "a non-empty array of " : "an array of ") + of, describe(v));
    return v;
  }

  // -- scalars --------------------------------------------------------------------------
  double number(const json& v, const std::string& path) const {
    if (!v.is_number()) fail(path, "a number", describe(v));
    const double d = v.get<double>();
    if (!std::isfinite(d)) fail(path, "a finite number", describe(v));
    return d;
  }
  double positive(const json& v, const std::string& path) const {
    const double d = number(v, path);
    if (!(d > 0)) fail(path, "a positive number", describe(v));
    return d;
  }
  double non_negative(const json& v, const std::string& path) const {
    const double d = number(v, path);
    if (!(d >= 0)) fail(path, "a non-negative number", describe(v));
    return d;
  }
  long integer(const json& v, const std::string& path, long lo, long hi, const std::string& what) const {
    if (!v.is_number()) fail(path, what, describe(v));
    if (v.is_number_integer() && !v.is_number_unsigned()) {
      const auto i = v.get<json::number_integer_t>();
      if (i < lo || i > hi) fail(path, what, describe(v));
      return static_cast<long>(i);
    }
    if (v.is_number_unsigned()) {
      const auto u = v.get<json::number_unsigned_t>();
      if (u > static_cast<json::number_unsigned_t>(hi) || static_cast<long double>(u) < lo)
        fail(path, what, describe(v));
      return static_cast<long>(u);
    }
    const double d = v.get<double>();  // e.g. 20.0 or 3e2: accepted when integral
    // The cast is undefined outside long's range, and hi = LONG_MAX rounds up to 2^63 as a
    // double: test against 2^63 itself (exact), then the bounds as longs.
    const double two_63 = -static_cast<double>(std::numeric_limits<long>::min());
    if (!std::isfinite(d) || d != std::floor(d) || d < -two_63 || d >= two_63) fail(path, what, describe(v));
    const long i = static_cast<long>(d);
    if (i < lo || i > hi) fail(path, what, describe(v));
    return i;
  }
  std::string string(const json& v, const std::string& path, bool non_empty = true) const {
    if (!v.is_string() || (non_empty && v.get_ref<const std::string&>().empty()))
      fail(path, non_empty ? "a non-empty string" : "a string", describe(v));
    return v.get<std::string>();
  }
  std::string identifier(const json& v, const std::string& path) const {
    if (!v.is_string() || !is_identifier(v.get_ref<const std::string&>()))
      fail(path, "a name of letters, digits and _ (at most " + std::to_string(kMaxNameLength) + " characters)", describe(v));
    return v.get<std::string>();
  }
  std::string run_name(const json& v, const std::string& path) const {
    if (!v.is_string() || !is_run_name(v.get_ref<const std::string&>()))
      fail(path,
           "a name of letters, digits, _, . and - (1 to " + std::to_string(kMaxNameLength) +
               " characters, not starting with .)",
           describe(v));
    return v.get<std::string>();
  }
  bool boolean(const json& v, const std::string& path) const {
    if (!v.is_boolean()) fail(path, "true or false", describe(v));
    return v.get<bool>();
  }
  std::string one_of(const json& v, const std::string& path, const std::vector<std::string>& options) const {
    const std::string what = "one of " + join(options);
    if (!v.is_string()) fail(path, what, describe(v));
    const auto& s = v.get_ref<const std::string&>();
    if (std::find(options.begin(), options.end(), s) == options.end()) fail(path, what, describe(v));
    return s;
  }

  // -- vectors --------------------------------------------------------------------------
  std::vector<double> numbers(const json& v, const std::string& path, std::size_t n,
                              const std::string& what) const {
    if (!v.is_array() || v.size() != n) fail(path, what, describe(v));
    std::vector<double> out;
    out.reserve(n);
    for (std::size_t i = 0; i < n; ++i) out.push_back(number(v[i], idx(path, i)));
    return out;
  }
  Vec3 vec3(const json& v, const std::string& path) const {
    const auto n = numbers(v, path, 3, "an array of 3 numbers");
    return {n[0], n[1], n[2]};
  }
  Vec3 positive3(const json& v, const std::string& path) const {
    Vec3 out = vec3(v, path);
    for (std::size_t i = 0; i < 3; ++i) positive(v[i], idx(path, i));
    return out;
  }
  // Principal moments of a real body: each positive, and no one larger than the other two
  // together (Simbody refuses such an inertia).
  Vec3 inertia3(const json& v, const std::string& path) const {
    Vec3 m = positive3(v, path);
    const double slack = 1e-12 * (m[0] + m[1] + m[2]);
    for (int i = 0; i < 3; ++i)
      if (m[i] > m[(i + 1) % 3] + m[(i + 2) % 3] + slack)
        fail(path, "principal moments satisfying the triangle inequality (each <= the sum of the other two)", describe(v));
    return m;
  }
  Vec3 axis(const json& v, const std::string& path) const {
    Vec3 a = vec3(v, path);
    const double norm = std::hypot(a[0], a[1], a[2]);  // scaled: no overflow or underflow of the squares
    if (!(norm > 0) || !std::isfinite(norm)) fail(path, "a non-zero axis", describe(v));
    for (double& c : a) c /= norm;
    return a;
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
};

/// The newest of `items` (entry `list_path`[i], i its index) must not repeat an earlier one's
/// `field` (its name or id): a list whose entries are looked up by it.
template <class T, class Key>
void check_unique(const Reader& r, const std::vector<T>& items, const std::string& list_path, const char* field,
                  const char* article, Key key) {
  const std::size_t i = items.size() - 1;
  for (std::size_t j = 0; j < i; ++j)
    if (key(items[j]) == key(items[i]))
      r.fail(sub(idx(list_path, i), field), std::string(article) + " " + field + " not used by " + idx(list_path, j),
             as_json_string(key(items[i])));
}
template <class T>
void check_unique_name(const Reader& r, const std::vector<T>& items, const std::string& list_path) {
  check_unique(r, items, list_path, "name", "a", [](const T& x) -> const std::string& { return x.name; });
}

// ---------------------------------------------------------------------------------------
// Sections

/// An angle given in degrees that must lie in [0, 180] (a hinge, an inclination); radians out.
double angle_0_180_deg(const Reader& r, const json& v, const std::string& p) {
  const double d = r.number(v, p);
  if (!(d >= 0 && d <= 180)) r.fail(p, "an angle in [0, 180] deg", describe(v));
  return d * kRadPerDeg;
}

/// Optional faces (aerodynamics): centre from the body's CM, outward normal (normalised), area.
std::vector<FaceSpec> read_faces(const Reader& r, const json* v, const std::string& p) {
  std::vector<FaceSpec> faces;
  if (!v) return faces;
  r.array(*v, p, false, "faces");
  for (std::size_t i = 0; i < v->size(); ++i) {
    const std::string fp = idx(p, i);
    const json& f = (*v)[i];
    r.object(f, fp, {"centre_m", "normal", "area_m2"});
    FaceSpec face;
    face.centre_m = r.vec3(r.required(f, fp, "centre_m"), sub(fp, "centre_m"));
    face.normal = r.axis(r.required(f, fp, "normal"), sub(fp, "normal"));
    face.area_m2 = r.positive(r.required(f, fp, "area_m2"), sub(fp, "area_m2"));
    faces.push_back(face);
  }
  return faces;
}

/// `arm`: the robot has links; joint1_from_com_m is then required (else optional).
BaseSpec read_base(const Reader& r, const json& v, const std::string& p, bool arm) {
  r.object(v, p, {"mass_kg", "inertia_kgm2", "joint1_from_com_m", "faces"});
  BaseSpec b;
  b.mass_kg = r.positive(r.required(v, p, "mass_kg"), sub(p, "mass_kg"));
  b.inertia_kgm2 = r.inertia3(r.required(v, p, "inertia_kgm2"), sub(p, "inertia_kgm2"));
  const json* joint1 = Reader::optional(v, "joint1_from_com_m");
  if (arm && !joint1) r.missing(p, "key \"joint1_from_com_m\"");
  if (joint1) b.joint1_from_com_m = r.vec3(*joint1, sub(p, "joint1_from_com_m"));
  b.faces = read_faces(r, Reader::optional(v, "faces"), sub(p, "faces"));
  return b;
}

DcMotorSpec read_motor(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p,
           {"resistance_ohm", "inductance_H", "torque_constant_Nm_A", "velocity_constant_V_s", "damping_Nms",
            "voltage_limit_V", "current_loop_bandwidth_hz", "acr_anti_windup"});
  DcMotorSpec m;
  for (auto [key, value] : {std::pair{"resistance_ohm", &m.resistance_ohm}, std::pair{"inductance_H", &m.inductance_H},
                            std::pair{"torque_constant_Nm_A", &m.torque_constant_Nm_A},
                            std::pair{"velocity_constant_V_s", &m.velocity_constant_V_s},
                            std::pair{"voltage_limit_V", &m.voltage_limit_V},
                            std::pair{"current_loop_bandwidth_hz", &m.current_loop_bandwidth_hz}})
    if (const json* x = Reader::optional(v, key)) *value = r.positive(*x, sub(p, key));
  if (const json* x = Reader::optional(v, "damping_Nms")) m.damping_Nms = r.non_negative(*x, sub(p, "damping_Nms"));
  if (const json* x = Reader::optional(v, "acr_anti_windup")) m.acr_anti_windup = r.boolean(*x, sub(p, "acr_anti_windup"));
  return m;
}

WheelSpec read_wheel(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p,
           {"axis", "mass_kg", "spin_inertia_kgm2", "transverse_inertia_kgm2", "torque_limit_Nm",
            "speed_limit_rad_s", "motor"});
  WheelSpec w;
  w.axis = r.axis(r.required(v, p, "axis"), sub(p, "axis"));
  w.mass_kg = r.non_negative(r.required(v, p, "mass_kg"), sub(p, "mass_kg"));
  w.spin_inertia_kgm2 = r.positive(r.required(v, p, "spin_inertia_kgm2"), sub(p, "spin_inertia_kgm2"));
  w.transverse_inertia_kgm2 =
      r.positive(r.required(v, p, "transverse_inertia_kgm2"), sub(p, "transverse_inertia_kgm2"));
  const json* motor = Reader::optional(v, "motor");
  for (auto [key, limit] : {std::pair{"torque_limit_Nm", &w.torque_limit_Nm},
                            std::pair{"speed_limit_rad_s", &w.speed_limit_rad_s}}) {
    if (!motor) {
      *limit = r.positive(r.required(v, p, key), sub(p, key));
      continue;
    }
    const json* x = Reader::optional(v, key);  // with a motor: absent or 0 (the motor's own limits hold)
    if (x && r.number(*x, sub(p, key)) != 0)
      r.fail(sub(p, key), "0 or no key for a wheel with a motor (the motor's own limits hold)", describe(*x));
  }
  if (motor) w.motor = read_motor(r, *motor, sub(p, "motor"));
  return w;
}

HingeProfileSpec read_profile(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"shape", "start_s", "duration_s", "initial_angle_deg", "final_angle_deg"});
  HingeProfileSpec h;
  if (const json* s = Reader::optional(v, "shape")) h.shape = r.one_of(*s, sub(p, "shape"), {"smooth", "linear"});
  if (const json* s = Reader::optional(v, "start_s")) h.start_s = r.non_negative(*s, sub(p, "start_s"));
  h.duration_s = r.positive(r.required(v, p, "duration_s"), sub(p, "duration_s"));
  if (const json* a = Reader::optional(v, "initial_angle_deg"))
    h.initial_angle_rad = angle_0_180_deg(r, *a, sub(p, "initial_angle_deg"));
  h.final_angle_rad = angle_0_180_deg(r, r.required(v, p, "final_angle_deg"), sub(p, "final_angle_deg"));
  return h;
}

AppendageSpec read_appendage(const Reader& r, const json& v, const std::string& p, std::size_t i) {
  r.object(v, p,
           {"name", "mass_kg", "inertia_kgm2", "hinge_from_base_com_m", "hinge_axis", "com_from_hinge_m", "profile",
            "faces"});
  AppendageSpec a;
  a.name = "appendage" + std::to_string(i + 1);
  if (const json* n = Reader::optional(v, "name")) a.name = r.identifier(*n, sub(p, "name"));
  a.mass_kg = r.positive(r.required(v, p, "mass_kg"), sub(p, "mass_kg"));
  a.inertia_kgm2 = r.inertia3(r.required(v, p, "inertia_kgm2"), sub(p, "inertia_kgm2"));
  a.hinge_from_base_com_m = r.vec3(r.required(v, p, "hinge_from_base_com_m"), sub(p, "hinge_from_base_com_m"));
  a.hinge_axis = r.axis(r.required(v, p, "hinge_axis"), sub(p, "hinge_axis"));
  a.com_from_hinge_m = r.vec3(r.required(v, p, "com_from_hinge_m"), sub(p, "com_from_hinge_m"));
  a.profile = read_profile(r, r.required(v, p, "profile"), sub(p, "profile"));
  a.faces = read_faces(r, Reader::optional(v, "faces"), sub(p, "faces"));
  return a;
}

LinkSpec read_link(const Reader& r, const json& v, const std::string& p, std::size_t i) {
  r.object(v, p,
           {"name", "joint_axis", "com_from_joint_m", "distal_from_com_m", "mass_kg", "inertia_kgm2",
            "torque_limit_Nm"});
  LinkSpec l;
  if (const json* n = Reader::optional(v, "name")) {
    l.name = r.identifier(*n, sub(p, "name"));
  } else {
    l.name = "link" + std::to_string(i + 1);
  }
  l.joint_axis = r.axis(r.required(v, p, "joint_axis"), sub(p, "joint_axis"));
  l.com_from_joint_m = r.vec3(r.required(v, p, "com_from_joint_m"), sub(p, "com_from_joint_m"));
  l.distal_from_com_m = r.vec3(r.required(v, p, "distal_from_com_m"), sub(p, "distal_from_com_m"));
  l.mass_kg = r.positive(r.required(v, p, "mass_kg"), sub(p, "mass_kg"));
  l.inertia_kgm2 = r.inertia3(r.required(v, p, "inertia_kgm2"), sub(p, "inertia_kgm2"));
  if (const json* t = Reader::optional(v, "torque_limit_Nm"))
    l.torque_limit_Nm = r.non_negative(*t, sub(p, "torque_limit_Nm"));
  return l;
}

/// Reads the optional array at `key` of `v` (absent or empty: none) with `read_one`, refusing a
/// name that an earlier entry uses.
template <typename T, typename ReadOne>
std::vector<T> read_named_list(const Reader& r, const json& v, const std::string& p, const std::string& key,
                               ReadOne read_one) {
  std::vector<T> out;
  const json* list = Reader::optional(v, key);
  if (!list) return out;
  const std::string lp = sub(p, key);
  r.array(*list, lp, false, key);
  for (std::size_t i = 0; i < list->size(); ++i) {
    out.push_back(read_one((*list)[i], idx(lp, i), i));
    check_unique_name(r, out, lp);
  }
  return out;
}

RobotSpec read_robot(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"base", "appendages", "wheels", "links", "magnetorquers"});
  RobotSpec robot;
  // An arm: `links` given and not an empty array (a malformed value is reported below).
  const json* links = Reader::optional(v, "links");
  const bool arm = links && !(links->is_array() && links->empty());
  robot.base = read_base(r, r.required(v, p, "base"), sub(p, "base"), arm);

  robot.appendages = read_named_list<AppendageSpec>(
      r, v, p, "appendages",
      [&](const json& a, const std::string& ap, std::size_t i) { return read_appendage(r, a, ap, i); });

  const std::string wp = sub(p, "wheels");
  const json& wheels = r.array(r.required(v, p, "wheels"), wp, true, "wheels");
  for (std::size_t i = 0; i < wheels.size(); ++i) robot.wheels.push_back(read_wheel(r, wheels[i], idx(wp, i)));

  robot.links = read_named_list<LinkSpec>(
      r, v, p, "links",
      [&](const json& l, const std::string& lp, std::size_t i) { return read_link(r, l, lp, i); });

  if (const json* m = Reader::optional(v, "magnetorquers")) {
    const std::string mp = sub(p, "magnetorquers");
    r.object(*m, mp, {"dipole_limit_A_m2"});
    robot.magnetorquers = MagnetorquerSpec{};
    if (const json* d = Reader::optional(*m, "dipole_limit_A_m2"))
      robot.magnetorquers->dipole_limit_A_m2 = r.non_negative(*d, sub(mp, "dipole_limit_A_m2"));
  }
  return robot;
}

/// Reads `deg_key` (converted) or `rad_key` (at most one of them), `n` numbers; zeros if absent.
/// Returns the key that was given ("" if none).
std::string read_angles(const Reader& r, const json& v, const std::string& p, const std::string& deg_key,
                        const std::string& rad_key, std::size_t n, const std::string& what,
                        std::vector<double>& out) {
  const json* deg = Reader::optional(v, deg_key);
  const json* rad = Reader::optional(v, rad_key);
  out.assign(n, 0.0);
  if (deg && rad) {
    // Name the one that comes second in the file.
    std::string second = rad_key;
    for (const auto& item : v.items()) {
      if (item.key() == rad_key) {
        second = deg_key;
        break;
      }
      if (item.key() == deg_key) break;
    }
    r.fail(sub(p, second), "only one of " + deg_key + ", " + rad_key, "both");
  }
  if (deg) {
    out = r.numbers(*deg, sub(p, deg_key), n, what);
    for (double& x : out) x *= kRadPerDeg;
    return deg_key;
  }
  if (rad) {
    out = r.numbers(*rad, sub(p, rad_key), n, what);
    return rad_key;
  }
  return "";
}

Vec3 to_vec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

std::string n_numbers(std::size_t n, const std::string& per) {
  return "an array of " + std::to_string(n) + " number" + (n == 1 ? "" : "s") + " (one per " + per + ")";
}

InitialState read_initial(const Reader& r, const json& v, const std::string& p, const RobotSpec& robot,
                          const EnvironmentSpec& env) {
  r.object(v, p,
           {"joint_angles_deg", "joint_angles_rad", "joint_rates_deg_s", "joint_rates_rad_s", "base_attitude_deg",
            "base_attitude_rad", "euler_sequence", "base_angular_velocity_deg_s", "base_angular_velocity_rad_s",
            "base_linear_velocity_m_s", "wheel_speeds_rad_s", "zero_total_momentum", "attitude_reference"});
  InitialState s;
  const std::size_t n = robot.links.size();
  const std::size_t w = robot.wheels.size();
  read_angles(r, v, p, "joint_angles_deg", "joint_angles_rad", n, n_numbers(n, "link"), s.joint_angles_rad);
  read_angles(r, v, p, "joint_rates_deg_s", "joint_rates_rad_s", n, n_numbers(n, "link"), s.joint_rates_rad_s);
  std::vector<double> tmp;
  read_angles(r, v, p, "base_attitude_deg", "base_attitude_rad", 3, "an array of 3 numbers", tmp);
  s.base_attitude_rad = to_vec3(tmp);
  if (const json* e = Reader::optional(v, "euler_sequence"))
    s.euler_sequence = r.one_of(*e, sub(p, "euler_sequence"), {"XYZ", "ZYX"});
  const std::string omega_key = read_angles(r, v, p, "base_angular_velocity_deg_s", "base_angular_velocity_rad_s",
                                            3, "an array of 3 numbers", tmp);
  s.base_angular_velocity_rad_s = to_vec3(tmp);
  if (const json* lv = Reader::optional(v, "base_linear_velocity_m_s"))
    s.base_linear_velocity_m_s = r.vec3(*lv, sub(p, "base_linear_velocity_m_s"));
  s.wheel_speeds_rad_s.assign(w, 0.0);
  if (const json* ws = Reader::optional(v, "wheel_speeds_rad_s"))
    s.wheel_speeds_rad_s = r.numbers(*ws, sub(p, "wheel_speeds_rad_s"), w, n_numbers(w, "wheel"));
  if (const json* z = Reader::optional(v, "zero_total_momentum"))
    s.zero_total_momentum = r.boolean(*z, sub(p, "zero_total_momentum"));

  if (s.zero_total_momentum) {
    auto nonzero = [](const Vec3& a) { return a[0] != 0 || a[1] != 0 || a[2] != 0; };
    if (nonzero(s.base_angular_velocity_rad_s))
      r.fail(sub(p, omega_key), "zeros when zero_total_momentum is true", describe(v.at(omega_key)));
    if (nonzero(s.base_linear_velocity_m_s))
      r.fail(sub(p, "base_linear_velocity_m_s"), "zeros when zero_total_momentum is true",
             describe(v.at("base_linear_velocity_m_s")));
  }

  if (const json* a = Reader::optional(v, "attitude_reference")) {
    const std::string ap = sub(p, "attitude_reference");
    s.attitude_reference = r.one_of(*a, ap, {"inertial", "orbit"});
    if (s.attitude_reference == "orbit") {
      if (!env.orbit) r.fail(ap, "\"inertial\" without an environment.orbit", describe(*a));
      if (s.zero_total_momentum) {
        if (const json* z = Reader::optional(v, "zero_total_momentum"))
          r.fail(sub(p, "zero_total_momentum"), "false when attitude_reference is \"orbit\"", describe(*z));
        r.fail(ap, "\"inertial\" unless zero_total_momentum is false (it defaults to true)", describe(*a));
      }
    }
  }
  return s;
}

OrbitSpec read_orbit(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"altitude_m", "earth_radius_m", "inclination_deg", "rate_rad_s", "time_since_ascending_node_s"});
  OrbitSpec o;
  for (auto [key, value] : {std::pair{"altitude_m", &o.altitude_m}, std::pair{"earth_radius_m", &o.earth_radius_m},
                            std::pair{"rate_rad_s", &o.rate_rad_s}})
    if (const json* x = Reader::optional(v, key)) *value = r.positive(*x, sub(p, key));
  if (const json* x = Reader::optional(v, "inclination_deg"))
    o.inclination_rad = angle_0_180_deg(r, *x, sub(p, "inclination_deg"));
  if (const json* x = Reader::optional(v, "time_since_ascending_node_s"))
    o.time_since_ascending_node_s = r.number(*x, sub(p, "time_since_ascending_node_s"));
  return o;
}

EnvironmentSpec read_environment(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p,
           {"orbit", "gravity_gradient", "aerodynamics", "atmospheric_density_kg_m3", "magnetic_field",
            "earth_dipole_T_m3"});
  EnvironmentSpec e;
  if (const json* o = Reader::optional(v, "orbit")) e.orbit = read_orbit(r, *o, sub(p, "orbit"));
  for (auto [key, term] : {std::pair{"gravity_gradient", &e.gravity_gradient},
                           std::pair{"aerodynamics", &e.aerodynamics}, std::pair{"magnetic_field", &e.magnetic_field}})
    if (const json* x = Reader::optional(v, key)) {
      *term = r.boolean(*x, sub(p, key));
      if (*term && !e.orbit) r.fail(sub(p, key), "false without an environment.orbit (the term needs one)", "true");
    }
  if (const json* x = Reader::optional(v, "atmospheric_density_kg_m3"))
    e.atmospheric_density_kg_m3 = r.non_negative(*x, sub(p, "atmospheric_density_kg_m3"));
  if (const json* x = Reader::optional(v, "earth_dipole_T_m3"))
    e.earth_dipole_T_m3 = r.positive(*x, sub(p, "earth_dipole_T_m3"));
  return e;
}

PlantConfig read_plant(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"form", "integrator", "accuracy", "fixed_step_s", "base_disturbance_torque_Nm",
                  "max_base_rate_rad_s", "max_joint_rate_rad_s", "max_wheel_speed_rad_s"});
  static const std::vector<std::pair<std::string, IntegratorKind>> kinds = {
      {"RungeKuttaMerson", IntegratorKind::RungeKuttaMerson},
      {"RungeKuttaFeldberg", IntegratorKind::RungeKuttaFeldberg},
      {"RungeKutta3", IntegratorKind::RungeKutta3},
      {"Verlet", IntegratorKind::Verlet},
      {"SemiExplicitEuler2", IntegratorKind::SemiExplicitEuler2},
      {"ExplicitEuler", IntegratorKind::ExplicitEuler},
  };
  PlantConfig c;
  if (const json* f = Reader::optional(v, "form"))
    c.form = r.one_of(*f, sub(p, "form"), {"multibody", "varying_inertia"}) == "multibody" ? PlantForm::Multibody
                                                                                          : PlantForm::VaryingInertia;
  if (const json* i = Reader::optional(v, "integrator")) {
    std::vector<std::string> names;
    for (const auto& k : kinds) names.push_back(k.first);
    const std::string name = r.one_of(*i, sub(p, "integrator"), names);
    for (const auto& k : kinds)
      if (k.first == name) c.integrator = k.second;
  }
  if (const json* a = Reader::optional(v, "accuracy")) c.accuracy = r.positive(*a, sub(p, "accuracy"));
  if (const json* f = Reader::optional(v, "fixed_step_s")) c.fixed_step_s = r.non_negative(*f, sub(p, "fixed_step_s"));
  if (const json* d = Reader::optional(v, "base_disturbance_torque_Nm"))
    c.base_disturbance_torque_Nm = r.vec3(*d, sub(p, "base_disturbance_torque_Nm"));
  for (auto [key, bound] : {std::pair{"max_base_rate_rad_s", &c.max_base_rate_rad_s},
                            std::pair{"max_joint_rate_rad_s", &c.max_joint_rate_rad_s},
                            std::pair{"max_wheel_speed_rad_s", &c.max_wheel_speed_rad_s}})
    if (const json* b = Reader::optional(v, key)) *bound = r.positive(*b, sub(p, key));
  return c;
}

ContactSpec read_contact(const Reader& r, const json& v, const std::string& p) {
  static const std::vector<std::pair<std::string, ContactSpec::Model>> models = {
      {"spring", ContactSpec::Model::Spring},
      {"screw", ContactSpec::Model::Screw},
      {"hunt_crossley", ContactSpec::Model::HuntCrossley}};
  std::vector<std::string> names;
  for (const auto& m : models) names.push_back(m.first);
  if (!v.is_object()) r.fail(p, "an object", describe(v));
  const std::string model = r.one_of(r.required(v, p, "model"), sub(p, "model"), names);
  ContactSpec c;
  for (const auto& m : models)
    if (m.first == model) c.model = m.second;
  switch (c.model) {
    case ContactSpec::Model::Spring:
      r.object(v, p, {"model", "stiffness_N_m"});
      c.stiffness_N_m = r.positive(r.required(v, p, "stiffness_N_m"), sub(p, "stiffness_N_m"));
      break;
    case ContactSpec::Model::Screw:
      r.object(v, p, {"model", "stiffness_N_m", "pitch_m", "friction_coefficient", "screw_diameter_m",
                      "friction_rate_band_rad_s"});
      c.stiffness_N_m = r.positive(r.required(v, p, "stiffness_N_m"), sub(p, "stiffness_N_m"));
      c.pitch_m = r.positive(r.required(v, p, "pitch_m"), sub(p, "pitch_m"));
      c.friction_coefficient =
          r.non_negative(r.required(v, p, "friction_coefficient"), sub(p, "friction_coefficient"));
      c.screw_diameter_m = r.positive(r.required(v, p, "screw_diameter_m"), sub(p, "screw_diameter_m"));
      if (const json* b = Reader::optional(v, "friction_rate_band_rad_s"))
        c.friction_rate_band_rad_s = r.positive(*b, sub(p, "friction_rate_band_rad_s"));
      break;
    case ContactSpec::Model::HuntCrossley:
      r.object(v, p, {"model", "stiffness_Pa", "dissipation_s_m", "tip_radius_m"});
      c.hc_stiffness_Pa = r.positive(r.required(v, p, "stiffness_Pa"), sub(p, "stiffness_Pa"));
      c.hc_dissipation_s_m = r.non_negative(r.required(v, p, "dissipation_s_m"), sub(p, "dissipation_s_m"));
      c.tip_radius_m = r.positive(r.required(v, p, "tip_radius_m"), sub(p, "tip_radius_m"));
      break;
  }
  return c;
}

LatchSpec read_latch(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"max_distance_m", "max_speed_m_s", "max_rate_rad_s", "hold_s"});
  LatchSpec l;
  if (const json* x = Reader::optional(v, "hold_s")) l.hold_s = r.non_negative(*x, sub(p, "hold_s"));
  if (const json* x = Reader::optional(v, "max_distance_m")) l.max_distance_m = r.positive(*x, sub(p, "max_distance_m"));
  if (const json* x = Reader::optional(v, "max_speed_m_s")) l.max_speed_m_s = r.positive(*x, sub(p, "max_speed_m_s"));
  if (const json* x = Reader::optional(v, "max_rate_rad_s")) l.max_rate_rad_s = r.positive(*x, sub(p, "max_rate_rad_s"));
  return l;
}

TargetSpec read_target(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p,
           {"mass_kg", "inertia_kgm2", "grapple_at_end_effector", "position_m", "attitude_deg", "attitude_rad",
            "linear_velocity_m_s", "angular_velocity_deg_s", "angular_velocity_rad_s", "grapple_point_m", "tip_offset_m",
            "surface_normal", "contact", "latch"});
  TargetSpec t;
  t.mass_kg = r.positive(r.required(v, p, "mass_kg"), sub(p, "mass_kg"));
  t.inertia_kgm2 = r.inertia3(r.required(v, p, "inertia_kgm2"), sub(p, "inertia_kgm2"));
  if (const json* g = Reader::optional(v, "grapple_at_end_effector"))
    t.grapple_at_end_effector = r.boolean(*g, sub(p, "grapple_at_end_effector"));
  const json* pos = Reader::optional(v, "position_m");
  if (t.grapple_at_end_effector && pos)
    r.fail(sub(p, "position_m"), "no position_m when grapple_at_end_effector is true", describe(*pos));
  if (!t.grapple_at_end_effector && !pos) r.missing(p, "key \"position_m\" (or \"grapple_at_end_effector\": true)");
  if (pos) t.position_m = r.vec3(*pos, sub(p, "position_m"));
  if (const json* off = Reader::optional(v, "tip_offset_m")) {
    if (!t.grapple_at_end_effector) r.fail(sub(p, "tip_offset_m"), "no tip_offset_m unless grapple_at_end_effector is true", describe(*off));
    t.tip_offset_m = r.vec3(*off, sub(p, "tip_offset_m"));
  }
  std::vector<double> tmp;
  read_angles(r, v, p, "attitude_deg", "attitude_rad", 3, "an array of 3 numbers", tmp);
  t.attitude_rad = to_vec3(tmp);
  read_angles(r, v, p, "angular_velocity_deg_s", "angular_velocity_rad_s", 3, "an array of 3 numbers", tmp);
  t.angular_velocity_rad_s = to_vec3(tmp);
  if (const json* lv = Reader::optional(v, "linear_velocity_m_s"))
    t.linear_velocity_m_s = r.vec3(*lv, sub(p, "linear_velocity_m_s"));
  t.grapple_point_m = r.vec3(r.required(v, p, "grapple_point_m"), sub(p, "grapple_point_m"));
  if (const json* n = Reader::optional(v, "surface_normal")) t.surface_normal = r.axis(*n, sub(p, "surface_normal"));
  t.contact = read_contact(r, r.required(v, p, "contact"), sub(p, "contact"));
  if (const json* l = Reader::optional(v, "latch")) t.latch = read_latch(r, *l, sub(p, "latch"));
  return t;
}

/// "X_deg_s" -> "X_rad_s", "X_deg" -> "X_rad"; other keys are not angles ("" returned).
std::string radian_key(const std::string& key) {
  if (ends_with(key, "_deg_s")) return key.substr(0, key.size() - 6) + "_rad_s";
  if (ends_with(key, "_deg")) return key.substr(0, key.size() - 4) + "_rad";
  return "";
}

ControllerSpec read_controller(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"id", "type", "params"});
  ControllerSpec c;
  c.id = r.identifier(r.required(v, p, "id"), sub(p, "id"));
  c.type = r.string(r.required(v, p, "type"), sub(p, "type"));
  const json* params = Reader::optional(v, "params");
  if (!params) return c;
  const std::string pp = sub(p, "params");
  if (!params->is_object()) r.fail(pp, "an object", describe(*params));
  std::map<std::string, std::string> origin;  // stored key -> key in the file
  for (const auto& item : params->items()) {
    const std::string& key = item.key();
    const json& value = item.value();
    const std::string kp = sub(pp, key);
    const std::string rad = radian_key(key);
    const std::string stored = rad.empty() ? key : rad;
    if (origin.count(stored))
      r.fail(kp, "only one of " + origin[stored] + ", " + key, "both");
    origin[stored] = key;
    if (value.is_string() && rad.empty()) {
      c.string_params[stored] = value.get<std::string>();
      continue;
    }
    std::vector<double> values;
    if (value.is_number()) {
      values.push_back(r.number(value, kp));
    } else if (value.is_array()) {
      for (std::size_t i = 0; i < value.size(); ++i) values.push_back(r.number(value[i], idx(kp, i)));
    } else {
      r.fail(kp,
             rad.empty() ? "a number, an array of numbers or a string"
                         : "a number or an array of numbers (in degrees)",
             describe(value));
    }
    if (!rad.empty())
      for (double& x : values) x *= kRadPerDeg;
    c.params[stored] = std::move(values);
  }
  return c;
}

std::string controller_id_list(const std::vector<ControllerSpec>& cs) {
  std::vector<std::string> ids;
  for (const auto& c : cs) ids.push_back(c.id);
  return join(ids);
}

/// A string naming an existing controller.
std::string controller_ref(const Reader& r, const json& v, const std::string& p,
                           const std::vector<ControllerSpec>& cs) {
  const std::string what = "a controller id (one of " + controller_id_list(cs) + ")";
  if (!v.is_string()) r.fail(p, what, describe(v));
  const std::string id = v.get<std::string>();
  for (const auto& c : cs)
    if (c.id == id) return id;
  r.fail(p, what, describe(v));
}

std::map<std::string, ChannelSpec> read_channels(const Reader& r, const json* v, const std::string& p,
                                                 const std::vector<ControllerSpec>& cs) {
  std::map<std::string, ChannelSpec> out;
  for (const auto& name : known_channels()) out[name].name = name;
  if (!v) return out;
  r.object(*v, p, known_channels());
  static const std::vector<std::pair<std::string, FaultPolicy>> policies = {
      {"abort", FaultPolicy::Abort}, {"hold", FaultPolicy::Hold}, {"zero", FaultPolicy::Zero},
      {"failover", FaultPolicy::Failover}};
  std::vector<std::string> policy_names;
  for (const auto& pn : policies) policy_names.push_back(pn.first);
  for (const auto& item : v->items()) {
    const std::string cp = sub(p, item.key());
    const json& c = item.value();
    r.object(c, cp, {"fault_policy", "standby"});
    ChannelSpec& spec = out[item.key()];
    std::string policy = "abort";
    if (const json* fp = Reader::optional(c, "fault_policy")) {
      policy = r.one_of(*fp, sub(cp, "fault_policy"), policy_names);
      for (const auto& pn : policies)
        if (pn.first == policy) spec.fault_policy = pn.second;
    }
    const json* standby = Reader::optional(c, "standby");
    if (spec.fault_policy == FaultPolicy::Failover) {
      if (!standby) r.missing(cp, "key \"standby\" when fault_policy is failover");
      spec.standby = controller_ref(r, *standby, sub(cp, "standby"), cs);
    } else if (standby) {
      r.fail(sub(cp, "standby"), "no standby when fault_policy is " + policy, describe(*standby));
    }
  }
  return out;
}

Condition read_condition(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"signal", "below", "above", "goal_m"});
  static const std::vector<std::pair<std::string, Condition::Signal>> signals = {
      {"ee_distance_m", Condition::Signal::EeDistance},     {"ee_speed_m_s", Condition::Signal::EeSpeed},
      {"base_rate_rad_s", Condition::Signal::BaseRate},     {"joint_rate_rad_s", Condition::Signal::JointRate},
      {"wheel_speed_rad_s", Condition::Signal::WheelSpeed}, {"sim_time_s", Condition::Signal::SimTime},
      {"phase_time_s", Condition::Signal::PhaseTime},
      {"ee_to_grapple_distance_m", Condition::Signal::EeToGrappleDistance},
      {"ee_to_grapple_speed_m_s", Condition::Signal::EeToGrappleSpeed},
      {"contact_force_N", Condition::Signal::ContactForce},
      {"target_attached", Condition::Signal::TargetAttached},
      {"insertion_depth_m", Condition::Signal::InsertionDepth},
      {"target_rate_rad_s", Condition::Signal::TargetRate}};
  std::vector<std::string> names;
  for (const auto& s : signals) names.push_back(s.first);
  Condition c;
  const std::string signal = r.one_of(r.required(v, p, "signal"), sub(p, "signal"), names);
  for (const auto& s : signals)
    if (s.first == signal) c.signal = s.second;

  const json* below = Reader::optional(v, "below");
  const json* above = Reader::optional(v, "above");
  if (below && above) r.fail(p, "exactly one of \"below\", \"above\"", "both");
  if (!below && !above) r.missing(p, "key \"below\" or \"above\"");
  c.below = below != nullptr;
  c.bound = below ? r.number(*below, sub(p, "below")) : r.number(*above, sub(p, "above"));

  const json* goal = Reader::optional(v, "goal_m");
  if (c.signal == Condition::Signal::EeDistance) {
    if (!goal) r.missing(p, "key \"goal_m\" for signal ee_distance_m");
    c.goal_m = r.vec3(*goal, sub(p, "goal_m"));
  } else if (goal) {
    r.fail(sub(p, "goal_m"), "no goal_m for signal " + signal, describe(*goal));
  }
  return c;
}

PhaseExit read_exit(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"to", "after_s", "when", "for_steps"});
  PhaseExit e;
  e.to = r.identifier(r.required(v, p, "to"), sub(p, "to"));
  const json* after = Reader::optional(v, "after_s");
  const json* when = Reader::optional(v, "when");
  if (!after && !when) r.missing(p, "key \"after_s\" or \"when\"");
  if (after) e.after_s = r.positive(*after, sub(p, "after_s"));
  if (when) {
    const std::string wp = sub(p, "when");
    r.array(*when, wp, true, "conditions");
    for (std::size_t i = 0; i < when->size(); ++i) e.when.push_back(read_condition(r, (*when)[i], idx(wp, i)));
  }
  if (const json* fs = Reader::optional(v, "for_steps"))
    e.for_steps = static_cast<int>(r.integer(*fs, sub(p, "for_steps"), 1, 2147483647L, "an integer >= 1"));
  return e;
}

PhaseSpec read_phase(const Reader& r, const json& v, const std::string& p, const std::vector<ControllerSpec>& cs,
                     const RobotSpec& robot) {
  r.object(v, p, {"name", "assign", "shadow", "exits", "attach_target"});
  PhaseSpec ph;
  ph.name = r.identifier(r.required(v, p, "name"), sub(p, "name"));
  if (ph.name == "end") r.fail(sub(p, "name"), "a name other than \"end\"", as_json_string(ph.name));

  const std::string ap = sub(p, "assign");
  const json& assign = r.required(v, p, "assign");
  r.object(assign, ap, known_channels());
  for (const auto& ch : known_channels()) {
    const json* id = Reader::optional(assign, ch);
    // joint_force and magnetorquers are optional (zero unless a controller drives them), and so
    // is any channel of width 0 (joints without an arm).
    if (!id && (ch == kJointForceChannel || ch == kMagnetorquerChannel || channel_width(robot, ch) == 0)) {
      ph.assign[ch] = kUnassignedZero;
      continue;
    }
    if (!id) r.missing(ap, "a controller for channel \"" + ch + "\"");
    ph.assign[ch] = controller_ref(r, *id, sub(ap, ch), cs);
  }

  if (const json* shadow = Reader::optional(v, "shadow")) {
    const std::string sp = sub(p, "shadow");
    r.object(*shadow, sp, known_channels());
    for (const auto& item : shadow->items()) {
      const std::string cp = sub(sp, item.key());
      r.array(item.value(), cp, false, "controller ids");
      std::vector<std::string>& ids = ph.shadow[item.key()];
      for (std::size_t i = 0; i < item.value().size(); ++i) {
        const std::string ip = idx(cp, i);
        const std::string id = controller_ref(r, item.value()[i], ip, cs);
        if (id == ph.assign[item.key()])
          r.fail(ip, "a controller other than the active one on channel \"" + item.key() + "\"", as_json_string(id));
        if (std::find(ids.begin(), ids.end(), id) != ids.end())
          r.fail(ip, "each shadow once", as_json_string(id) + " again");
        ids.push_back(id);
      }
    }
  }

  const std::string ep = sub(p, "exits");
  const json& exits = r.array(r.required(v, p, "exits"), ep, true, "exits");
  for (std::size_t i = 0; i < exits.size(); ++i) ph.exits.push_back(read_exit(r, exits[i], idx(ep, i)));
  if (const json* a = Reader::optional(v, "attach_target")) ph.attach_target = r.boolean(*a, sub(p, "attach_target"));
  return ph;
}


bool is_arm_signal(Condition::Signal s) {
  return s == Condition::Signal::EeDistance || s == Condition::Signal::EeSpeed || s == Condition::Signal::JointRate;
}

/// Without a target, no phase may arm the latch or watch a target signal; without an arm, no
/// phase may watch a signal of the arm (ee_distance_m, ee_speed_m_s, joint_rate_rad_s).
void check_signal_use(const Reader& r, const json& phases_json, const Scenario& s) {
  const bool arm = !s.robot.links.empty();
  if (s.target && arm) return;
  for (std::size_t i = 0; i < s.phases.size(); ++i) {
    const std::string pp = idx("phases", i);
    if (s.phases[i].attach_target && !s.target)
      r.fail(sub(pp, "attach_target"), "a scenario with a \"target\"", "true without one");
    for (std::size_t e = 0; e < s.phases[i].exits.size(); ++e)
      for (std::size_t c = 0; c < s.phases[i].exits[e].when.size(); ++c) {
        const Condition::Signal signal = s.phases[i].exits[e].when[c].signal;
        const std::string key = sub(idx(sub(idx(sub(pp, "exits"), e), "when"), c), "signal");
        const auto got = [&] { return describe(phases_json.at(i).at("exits").at(e).at("when").at(c).at("signal")); };
        if (!s.target && is_target_signal(signal))
          r.fail(key, "a signal of the robot alone (the scenario has no \"target\")", got());
        if (!arm && is_arm_signal(signal))
          r.fail(key, "a signal that needs no arm (robot.links is empty)", got());
      }
  }
}

/// The checks across sections: what the spacecraft's parts and the plant's form need.
void check_spacecraft(const Reader& r, const json& root, const Scenario& s) {
  const bool arm = !s.robot.links.empty();
  if (s.robot.magnetorquers && !s.environment.magnetic_field)
    r.fail("robot.magnetorquers",
           "\"environment\": {\"magnetic_field\": true} (magnetorquers need environment.magnetic_field)",
           "magnetorquers without the field");
  if (s.plant.form == PlantForm::VaryingInertia) {
    const json& form = root.at("plant").at("form");
    if (arm) r.fail("plant.form", "\"multibody\" for a robot with an arm (varying_inertia has no arm)", describe(form));
    if (s.target)
      r.fail("plant.form", "\"multibody\" for a scenario with a target (varying_inertia has none)", describe(form));
  }
  if (s.target && !arm) r.fail("target", "no target for a robot without an arm (a target needs an arm)", "a target");
}

std::vector<PhaseSpec> read_phases(const Reader& r, const json& v, const std::string& p,
                                   const std::vector<ControllerSpec>& cs, const RobotSpec& robot) {
  r.array(v, p, true, "phases");
  std::vector<PhaseSpec> phases;
  for (std::size_t i = 0; i < v.size(); ++i) {
    phases.push_back(read_phase(r, v[i], idx(p, i), cs, robot));
    check_unique_name(r, phases, p);
  }

  // Exit targets.
  std::vector<std::string> targets;
  for (const auto& ph : phases) targets.push_back(ph.name);
  targets.push_back("end");
  auto index_of = [&](const std::string& name) -> long {
    for (std::size_t k = 0; k < phases.size(); ++k)
      if (phases[k].name == name) return static_cast<long>(k);
    return -1;
  };
  for (std::size_t i = 0; i < phases.size(); ++i)
    for (std::size_t e = 0; e < phases[i].exits.size(); ++e) {
      const std::string& to = phases[i].exits[e].to;
      if (to != "end" && index_of(to) < 0)
        r.fail(sub(idx(sub(idx(p, i), "exits"), e), "to"), "a phase name or \"end\" (one of " + join(targets) + ")",
               as_json_string(to));
    }

  // Way out: every phase reachable from phases[0] must be able to reach "end".
  const std::size_t n = phases.size();
  std::vector<bool> reachable(n, false), reaches_end(n, false);
  std::vector<std::size_t> stack{0};
  reachable[0] = true;
  while (!stack.empty()) {
    const std::size_t k = stack.back();
    stack.pop_back();
    for (const auto& e : phases[k].exits) {
      const long t = index_of(e.to);
      if (t >= 0 && !reachable[t]) {
        reachable[t] = true;
        stack.push_back(static_cast<std::size_t>(t));
      }
    }
  }
  for (bool changed = true; changed;) {  // fixed point on the reverse graph
    changed = false;
    for (std::size_t k = 0; k < n; ++k) {
      if (reaches_end[k]) continue;
      for (const auto& e : phases[k].exits) {
        const long t = index_of(e.to);
        if (e.to == "end" || (t >= 0 && reaches_end[t])) {
          reaches_end[k] = true;
          changed = true;
          break;
        }
      }
    }
  }
  for (std::size_t k = 0; k < n; ++k)
    if (reachable[k] && !reaches_end[k])
      r.fail(p, "a way from phase \"" + phases[k].name + "\" to \"end\"", "a phase graph with no way out");
  return phases;
}

std::vector<ScheduledAssign> read_schedule(const Reader& r, const json& v, const std::string& p,
                                           const std::vector<ControllerSpec>& cs) {
  r.array(v, p, false, "scheduled assignments");
  std::vector<ScheduledAssign> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    const std::string ip = idx(p, i);
    const json& e = v[i];
    r.object(e, ip, {"step", "channel", "controller"});
    ScheduledAssign s;
    s.step = r.integer(r.required(e, ip, "step"), sub(ip, "step"), 0, std::numeric_limits<long>::max(),
                       "an integer >= 0");
    s.channel = r.one_of(r.required(e, ip, "channel"), sub(ip, "channel"), known_channels());
    s.controller = controller_ref(r, r.required(e, ip, "controller"), sub(ip, "controller"), cs);
    out.push_back(s);
  }
  return out;
}

RuntimeSpec read_runtime(const Reader& r, const json& v, const std::string& p) {
  r.object(v, p, {"step_timeout_s", "start_timeout_s", "liveliness_lease_s", "domain_id", "discovery"});
  RuntimeSpec rt;
  if (const json* t = Reader::optional(v, "step_timeout_s"))
    rt.step_timeout_s = r.positive(*t, sub(p, "step_timeout_s"));
  if (const json* t = Reader::optional(v, "start_timeout_s"))
    rt.start_timeout_s = r.positive(*t, sub(p, "start_timeout_s"));
  if (const json* t = Reader::optional(v, "liveliness_lease_s"))
    rt.liveliness_lease_s = r.positive(*t, sub(p, "liveliness_lease_s"));
  if (const json* d = Reader::optional(v, "domain_id"))
    rt.domain_id = static_cast<int>(r.integer(*d, sub(p, "domain_id"), 0, 230, "an integer in 0..230"));
  if (const json* d = Reader::optional(v, "discovery")) rt.discovery = r.one_of(*d, sub(p, "discovery"), {"run", "domain"});
  return rt;
}

/// dt_s and max_time_s, bounded so that a run has at least one step and t_ns = k * dt_ns
/// (step_time_ns) fits in int64 for every step up to the one past the end.
void read_times(const Reader& r, const json& root, Scenario& s) {
  const json& dt = r.required(root, "", "dt_s");
  s.dt_s = r.positive(dt, "dt_s");
  if (s.dt_s < kMinStepS)
    r.fail("dt_s", "at least " + describe(json(kMinStepS)) + " s (t_ns counts whole nanoseconds)", describe(dt));
  const json* max = Reader::optional(root, "max_time_s");
  if (max) {
    s.max_time_s = r.positive(*max, "max_time_s");
    if (s.max_time_s > kMaxTimeS)
      r.fail("max_time_s", "at most " + describe(json(kMaxTimeS)) + " s (t_ns must fit in int64)", describe(*max));
  }
  // The run ends at the first step with t >= max_time_s - dt_s / 2: none for a shorter run.
  if (s.max_time_s < s.dt_s) {
    const std::string why = " for a run of at least one step";
    if (max) r.fail("max_time_s", "at least dt_s (" + describe(dt) + " s)" + why, describe(*max));
    r.fail("dt_s", "at most max_time_s (" + describe(json(s.max_time_s)) + " s, the default)" + why, describe(dt));
  }
}

// ---------------------------------------------------------------------------------------
// metrics: what summary.json reports (ffsr/metrics.hpp evaluates them)

bool is_flag_column(const std::string& column) {
  const std::string flag = "_saturated";
  const auto at = column.find(flag);
  return at != std::string::npos && (at + flag.size() == column.size() || column[at + flag.size()] == '_');
}

/// `KEY` or `KEY_deg` (converted to radians), at most one of them; nullopt if neither.
std::optional<std::vector<double>> metric_numbers(const Reader& r, const json& v, const std::string& p,
                                                  const std::string& key, std::size_t n, bool positive) {
  const json* plain = Reader::optional(v, key);
  const json* deg = Reader::optional(v, key + "_deg");
  if (plain && deg) r.fail(sub(p, key + "_deg"), "only one of " + key + ", " + key + "_deg", "both");
  const json* given = plain ? plain : deg;
  if (!given) return std::nullopt;
  const std::string gp = sub(p, plain ? key : key + "_deg");
  std::vector<double> out;
  if (given->is_array() && n > 1) {
    out = r.numbers(*given, gp, n, "a number or an array of " + std::to_string(n) + " numbers (one per column)");
    for (std::size_t i = 0; i < n; ++i)
      if (positive) r.positive((*given)[i], idx(gp, i));
  } else {
    out.assign(1, positive ? r.positive(*given, gp) : r.number(*given, gp));
    if (n > 1) out.assign(n, out[0]);
  }
  if (deg)
    for (double& x : out) x *= kRadPerDeg;
  return out;
}

/// The columns a message offers for `got`: all of them if they are few; else those of its
/// first word (`wheel_torque` for "wheel_torq_1"), or the first ones, so that the message stays
/// short (state.csv of a Chapter 5 scenario has over 100 columns).
std::string column_choices(const std::vector<std::string>& columns, const json& got) {
  constexpr std::size_t kMaxList = 400;
  std::string all = join(columns);
  if (all.size() <= kMaxList) return all;
  std::vector<std::string> near;
  if (got.is_string()) {
    const std::string g = got.get<std::string>();
    const std::string word = g.substr(0, g.find('_'));
    for (const auto& c : columns)
      if (!word.empty() && c.rfind(word, 0) == 0) near.push_back(c);
  }
  std::string shown = near.empty() ? "" : join(near);
  if (near.empty() || shown.size() > kMaxList) {
    shown.clear();
    for (const auto& c : near.empty() ? columns : near) {
      if (shown.size() + c.size() > kMaxList) break;
      shown += (shown.empty() ? "" : ", ") + c;
    }
  }
  return shown + ", ... (" + std::to_string(columns.size()) + " in all: the state.csv header, docs/interface.md)";
}

MetricSpec read_metric(const Reader& r, const json& v, const std::string& p, const Scenario& s,
                       const std::vector<std::string>& columns) {
  static const std::vector<std::pair<std::string, MetricSpec::Kind>> kinds = {
      {"settling_time", MetricSpec::Kind::SettlingTime}, {"max", MetricSpec::Kind::Max},
      {"max_abs", MetricSpec::Kind::MaxAbs},             {"max_error", MetricSpec::Kind::MaxError},
      {"time_saturated", MetricSpec::Kind::TimeSaturated}, {"rms", MetricSpec::Kind::Rms},
      {"final", MetricSpec::Kind::Final}};
  const std::vector<std::string> common = {"name", "kind", "column", "phase", "from_s", "to_s"};
  r.object(v, p, {"name", "kind", "column", "columns", "phase", "from_s", "to_s", "goal", "goal_deg", "band", "band_deg", "limit"});
  MetricSpec m;
  m.name = r.identifier(r.required(v, p, "name"), sub(p, "name"));
  std::vector<std::string> names;
  for (const auto& k : kinds) names.push_back(k.first);
  const std::string kind = r.one_of(r.required(v, p, "kind"), sub(p, "kind"), names);
  for (const auto& k : kinds)
    if (k.first == kind) m.kind = k.second;

  // The keys of this kind only: a band on a maximum is a mistake, not a no-op.
  std::vector<std::string> allowed = common;
  using K = MetricSpec::Kind;
  const bool many = m.kind == K::SettlingTime || m.kind == K::TimeSaturated;
  if (many) allowed.push_back("columns");
  if (m.kind == K::SettlingTime) allowed.insert(allowed.end(), {"goal", "goal_deg", "band", "band_deg"});
  if (m.kind == K::MaxError || m.kind == K::Rms || m.kind == K::Final) allowed.insert(allowed.end(), {"goal", "goal_deg"});
  if (m.kind == K::TimeSaturated) allowed.push_back("limit");
  r.object(v, p, allowed);

  m.euler_sequence = s.initial.euler_sequence;
  // A column: state.csv's, a base Euler angle, or CONTROLLER.NAME of a controller's diagnostics
  // (its names are the law's, known when it runs: a name it does not write gives null).
  const auto column = [&](const json& c, const std::string& cp) {
    const std::string name = c.is_string() ? c.get<std::string>() : std::string();
    std::string source;
    const size_t dot = name.find('.');
    if (dot != std::string::npos) {
      source = name.substr(0, dot);
      bool known = false;
      for (const auto& cs : s.controllers) known = known || cs.id == source;
      if (!known || dot + 1 == name.size())
        r.fail(cp, "CONTROLLER.NAME of a controller of the scenario (a diagnostics column)", describe(c));
    } else if (!c.is_string() || (std::find(columns.begin(), columns.end(), name) == columns.end() &&
                                   name != "base_euler_1" && name != "base_euler_2" && name != "base_euler_3")) {
      r.fail(cp, "a state.csv column (one of " + column_choices(columns, c) + "; or base_euler_1..3, or CONTROLLER.NAME)", describe(c));
    }
    if (!m.columns.empty() && source != m.source) r.fail(cp, "a column of the same file as the first (" + (m.source.empty() ? std::string("state.csv") : "diagnostics_" + m.source + ".csv") + ")", describe(c));
    m.source = source;
    return source.empty() ? name : name.substr(dot + 1);
  };
  const json* one = Reader::optional(v, "column");
  const json* several = Reader::optional(v, "columns");
  if (one && several) r.fail(sub(p, "columns"), "only one of column, columns", "both");
  if (!one && !several) r.missing(p, many ? "key \"column\" or \"columns\"" : "key \"column\"");
  if (one) m.columns.push_back(column(*one, sub(p, "column")));
  if (several) {
    const std::string cp = sub(p, "columns");
    r.array(*several, cp, true, "state.csv column names");
    for (std::size_t i = 0; i < several->size(); ++i) m.columns.push_back(column((*several)[i], idx(cp, i)));
  }

  const std::size_t n = m.kind == K::SettlingTime ? m.columns.size() : 1;
  if (auto g = metric_numbers(r, v, p, "goal", n, false)) m.goals = *g;
  if (m.goals.empty() && (m.kind == K::SettlingTime || m.kind == K::MaxError))
    r.missing(p, "key \"goal\" (or \"goal_deg\") for kind " + kind);
  if (m.kind == K::SettlingTime) {
    auto b = metric_numbers(r, v, p, "band", 1, true);
    if (!b) r.missing(p, "key \"band\" (or \"band_deg\") for kind settling_time");
    m.band = b->front();
  }
  if (m.kind == K::TimeSaturated) {
    if (const json* l = Reader::optional(v, "limit")) {
      m.limit = r.positive(*l, sub(p, "limit"));
    } else {
      for (std::size_t i = 0; i < m.columns.size(); ++i)
        if (!is_flag_column(m.columns[i])) {
          std::vector<std::string> flags;
          for (const auto& c : columns)
            if (is_flag_column(c)) flags.push_back(c);
          r.fail(one ? sub(p, "column") : idx(sub(p, "columns"), i),
                 "a saturation flag column (one of " + join(flags) + "), or a \"limit\" for a value column",
                 as_json_string(m.columns[i]));
        }
    }
  }

  if (const json* ph = Reader::optional(v, "phase")) {
    std::vector<std::string> phases;
    for (const auto& x : s.phases) phases.push_back(x.name);
    if (!m.source.empty()) r.fail(sub(p, "phase"), "no phase for a diagnostics column (the file has none; from_s / to_s select rows)", describe(*ph));
    if (!ph->is_string() || !s.find_phase(ph->get<std::string>()))
      r.fail(sub(p, "phase"), "a phase name (one of " + join(phases) + ")", describe(*ph));
    m.phase = ph->get<std::string>();
  }
  if (const json* f = Reader::optional(v, "from_s")) m.from_s = r.non_negative(*f, sub(p, "from_s"));
  if (const json* t = Reader::optional(v, "to_s")) {
    m.to_s = r.non_negative(*t, sub(p, "to_s"));
    if (m.from_s && !(*m.to_s > *m.from_s))
      r.fail(sub(p, "to_s"), "a time after from_s (" + describe(json(*m.from_s)) + " s)", describe(*t));
  }
  return m;
}

std::vector<MetricSpec> read_metrics(const Reader& r, const json& v, const std::string& p, const Scenario& s) {
  r.array(v, p, false, "metrics");
  std::vector<std::string> columns = state_column_names(s);
  columns.erase(std::remove(columns.begin(), columns.end(), "phase"), columns.end());  // text, not a number
  std::vector<MetricSpec> out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    out.push_back(read_metric(r, v[i], idx(p, i), s, columns));
    check_unique_name(r, out, p);
  }
  return out;
}

Scenario read_scenario(const Reader& r, const json& root) {
  r.object(root, "",
           {"name", "dt_s", "max_time_s", "robot", "environment", "initial_state", "target", "plant", "controllers",
            "channels", "phases", "schedule", "runtime", "metrics"});
  Scenario s;
  s.file = r.file();
  s.name = r.run_name(r.required(root, "", "name"), "name");
  read_times(r, root, s);
  s.robot = read_robot(r, r.required(root, "", "robot"), "robot");
  if (const json* e = Reader::optional(root, "environment")) s.environment = read_environment(r, *e, "environment");
  if (const json* i = Reader::optional(root, "initial_state")) {
    s.initial = read_initial(r, *i, "initial_state", s.robot, s.environment);
  } else {
    s.initial.joint_angles_rad.assign(s.robot.links.size(), 0.0);
    s.initial.joint_rates_rad_s.assign(s.robot.links.size(), 0.0);
    s.initial.wheel_speeds_rad_s.assign(s.robot.wheels.size(), 0.0);
  }
  if (const json* t = Reader::optional(root, "target")) s.target = read_target(r, *t, "target");
  if (const json* pl = Reader::optional(root, "plant")) s.plant = read_plant(r, *pl, "plant");
  check_spacecraft(r, root, s);

  const json& cs = r.array(r.required(root, "", "controllers"), "controllers", true, "controllers");
  for (std::size_t i = 0; i < cs.size(); ++i) {
    s.controllers.push_back(read_controller(r, cs[i], idx("controllers", i)));
    check_unique(r, s.controllers, "controllers", "id", "an", [](const ControllerSpec& c) -> const std::string& { return c.id; });
  }
  s.channels = read_channels(r, Reader::optional(root, "channels"), "channels", s.controllers);
  s.phases = read_phases(r, r.required(root, "", "phases"), "phases", s.controllers, s.robot);
  check_signal_use(r, root.at("phases"), s);
  if (const json* sc = Reader::optional(root, "schedule"))
    s.schedule = read_schedule(r, *sc, "schedule", s.controllers);
  if (const json* rt = Reader::optional(root, "runtime")) s.runtime = read_runtime(r, *rt, "runtime");
  if (const json* m = Reader::optional(root, "metrics")) s.metrics = read_metrics(r, *m, "metrics", s);
  return s;
}

}  // namespace

// -----------------------------------------------------------------------------------------
// Public API

const ControllerSpec* Scenario::find_controller(const std::string& id) const {
  for (const auto& c : controllers)
    if (c.id == id) return &c;
  return nullptr;
}

const PhaseSpec* Scenario::find_phase(const std::string& phase_name) const {
  for (const auto& p : phases)
    if (p.name == phase_name) return &p;
  return nullptr;
}

int channel_width(const RobotSpec& robot, const std::string& channel) {
  if (channel == "wheels") return static_cast<int>(robot.wheels.size());
  if (channel == "joints" || channel == kJointForceChannel) return static_cast<int>(robot.links.size());
  if (channel == kMagnetorquerChannel) return robot.magnetorquers ? 3 : 0;
  return -1;
}

std::vector<std::string> known_channels() { return {"joints", "wheels", kJointForceChannel, kMagnetorquerChannel}; }

bool has_spacecraft_block(const Scenario& s) {
  if (s.environment.orbit || !s.robot.appendages.empty() || s.robot.magnetorquers) return true;
  for (const WheelSpec& w : s.robot.wheels)
    if (w.motor) return true;
  return false;
}

void check_controller_types(const Scenario& scenario, const std::vector<std::string>& known_types) {
  for (std::size_t i = 0; i < scenario.controllers.size(); ++i) {
    const std::string& type = scenario.controllers[i].type;
    if (std::find(known_types.begin(), known_types.end(), type) == known_types.end())
      throw_error(scenario.file, idx("controllers", i) + ".type", "one of " + join(known_types), as_json_string(type));
  }
}

Scenario parse_scenario(const std::string& json_text, const std::string& file) {
  CheckingSax sax;
  if (!json::sax_parse(json_text, &sax)) throw_error(file, sax.error_key, sax.error_what, sax.error_got);
  const json root = json::parse(json_text);
  return read_scenario(Reader(file), root);
}

Scenario load_scenario(const std::string& path) {
  errno = 0;
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) throw_error(path, "(file)", "a readable file", std::strerror(errno ? errno : ENOENT));
  std::string text;
  char buf[65536];
  std::size_t got = 0;
  while ((got = std::fread(buf, 1, sizeof buf, f)) > 0) text.append(buf, got);
  const bool failed = std::ferror(f) != 0;
  const int err = errno;
  std::fclose(f);
  if (failed) throw_error(path, "(file)", "a readable file", std::strerror(err ? err : EIO));
  return parse_scenario(text, path);
}

bool is_target_signal(Condition::Signal s) {
  switch (s) {
    case Condition::Signal::EeToGrappleDistance:
    case Condition::Signal::EeToGrappleSpeed:
    case Condition::Signal::ContactForce:
    case Condition::Signal::TargetAttached:
    case Condition::Signal::InsertionDepth:
    case Condition::Signal::TargetRate:
      return true;
    default:
      return false;
  }
}

}  // namespace ffsr
