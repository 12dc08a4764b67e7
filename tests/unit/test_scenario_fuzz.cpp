// Fuzz test of the scenario loader: thousands of seeded, deterministic mutations of every
// shipped scenario. Each must either load into a scenario inside the documented limits or
// fail with one ScenarioError whose what() is one short line "FILE: KEY: expected ...". A
// crash, another exception type, or a message of several lines or of pages is a loader bug.
#include "ffsr/protocol.hpp"
#include "ffsr/scenario.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <typeinfo>
#include <vector>

#include <nlohmann/json.hpp>

namespace {

// ordered_json: a mutated file keeps the shipped file's key order, so it looks like a real edit.
using json = nlohmann::ordered_json;
using Pointer = json::json_pointer;

// The suite's quick pass. A longer hunt: FFSR_FUZZ_MUTANTS=100000, and FFSR_FUZZ_SEED=N for
// other mutants.
constexpr int kMutantsPerScenario = 600;
constexpr std::uint64_t kSeed = 12;  // any fixed value keeps every run the same

constexpr std::size_t kMaxMessage = 1000;  // after the file name

// A JSON value cannot hold 1e400, NaN, a duplicate key or a nesting too deep to build: the
// mutated document carries this string instead, and the text gets the raw piece in its place.
const std::string kMarker = "@@fuzz@@";

std::vector<std::string> shipped_scenarios() {
  std::vector<std::string> paths;
  for (const auto& entry : std::filesystem::directory_iterator("configs"))
    if (entry.is_regular_file() && entry.path().extension() == ".json") paths.push_back(entry.path().string());
  std::sort(paths.begin(), paths.end());  // the directory's order is not fixed
  return paths;
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

std::string nested_arrays(std::size_t depth) { return std::string(depth, '[') + "0" + std::string(depth, ']'); }
std::string nested_objects(std::size_t depth) {
  std::string out;
  for (std::size_t i = 0; i < depth; ++i) out += "{\"a\":";
  return out + "0" + std::string(depth, '}');
}

/// FNV-1a: a file's mutants do not change when another scenario is added to configs/.
std::uint64_t seed_of(const std::string& name, std::uint64_t seed) {
  std::uint64_t h = 14695981039346656037ull ^ seed;
  for (unsigned char c : name) h = (h ^ c) * 1099511628211ull;
  return h;
}

/// mt19937_64's output is fixed by the standard (the <random> distributions are not), so the
/// same seed gives the same mutants everywhere.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}
  std::size_t below(std::size_t n) { return n == 0 ? 0 : static_cast<std::size_t>(engine_() % n); }
  bool one_in(std::size_t n) { return below(n) == 0; }
  template <class T>
  const T& pick(const std::vector<T>& items) { return items[below(items.size())]; }
  char byte() { return static_cast<char>(engine_() & 0xff); }

 private:
  std::mt19937_64 engine_;
};

/// Every value in the document, the root included.
void collect(const json& v, const Pointer& at, std::vector<Pointer>& out) {
  out.push_back(at);
  if (v.is_object()) {
    for (const auto& item : v.items()) collect(item.value(), at / item.key(), out);
  } else if (v.is_array()) {
    for (std::size_t i = 0; i < v.size(); ++i) collect(v[i], at / i, out);
  }
}

template <class Keep>
std::vector<Pointer> values_where(const json& doc, Keep keep) {
  std::vector<Pointer> all, kept;
  collect(doc, Pointer(), all);
  for (const auto& p : all)
    if (keep(p, doc[p])) kept.push_back(p);
  return kept;
}

const std::vector<json>& extreme_numbers() {
  static const std::vector<json> values = {
      0, -0.0, -1, 1, 0.5, -1e-300, 5e-324, 1e-10, 4.9e-10, 1e-9, 1.5e-9, 1e9, 1e10, 1e19, 1e308, -1e308,
      230, 231, 2147483647, 2147483648.0, 9007199254740993.0, 9223372036854775808.0, -9223372036854775808.0,
      9.3e18, -9.3e18,
      std::numeric_limits<std::int64_t>::max(), std::numeric_limits<std::int64_t>::min(),
      std::numeric_limits<std::uint64_t>::max(), 20.0, 3.5};
  return values;
}
const std::vector<json>& other_types() {
  static const std::vector<json> values = {nullptr, true, false, 0, 1, "x", "", json::array(), json::object(),
                                           json::array({1, 2, 3}), json::object({{"a", 1}}), json::array({"a"})};
  return values;
}
const std::vector<std::string>& nan_like_strings() {
  static const std::vector<std::string> values = {"NaN", "nan", "Infinity", "-inf", "1e400", "0x10", "1", ""};
  return values;
}
const std::vector<std::string>& odd_strings() {
  static const std::vector<std::string> values = {
      "", ".", "..", "../x", ".hidden", "a/b", "a\nb", "a b", "a\tb", "end", "na\xc3\xaf" "ve",
      std::string("a\0b", 3), "\x7f", std::string(64, 'a'), std::string(65, 'a'), std::string(300, 'z'),
      "reach", "hold", "joints", "wheels", "failover", "hold", "zero", "ZYX", "screw", "spring", "hunt_crossley",
      "ee_distance_m", "target_attached", "Verlet", "joint_pd", "attitude_pd", "x_deg", "%s%n", "\"", "\\"};
  return values;
}
/// Raw text for a value: what a JSON value cannot hold, and plain syntax errors.
const std::vector<std::string>& raw_values() {
  static const std::vector<std::string> values = {
      "1e400", "-1e400", "1e-400", "NaN", "Infinity", "-Infinity", "01", "-", "1.", ".5", "0x10", "+1", "1e",
      "18446744073709551616", "-9223372036854775809", "123456789012345678901234567890", "\"\xff\xfe\"",
      "\"\\ud800\"", "\"\\u0000\"", "\"a\\nb\"", "tru", "nul", "[1,]", "{\"a\"}", "{\"a\":1,}", "//c", "'x'",
      nested_arrays(63), nested_arrays(64), nested_arrays(65), nested_objects(64), nested_arrays(1000),
      nested_objects(5000), nested_arrays(200000), std::string(200000, '['),
      "\"" + std::string(100000, 's') + "\\q\"", std::string(100000, '9') + "e99999"};
  return values;
}

struct Mutant {
  std::string text;
  std::string what;  // how it was made, to reproduce a failure by hand
};

/// The key a value stands under, array indices skipped: /robot/wheels/0/axis/1 -> "axis".
std::string key_of(Pointer p) {
  const auto is_index = [](const std::string& token) {
    return !token.empty() && std::all_of(token.begin(), token.end(), [](unsigned char c) { return std::isdigit(c); });
  };
  while (!p.empty() && is_index(p.back())) p.pop_back();
  return p.empty() ? "" : p.back();
}

/// A value, with every key equally likely (not every value): a file holds hundreds of numbers
/// under robot.links, but only one dt_s and one schedule step.
Pointer pick_by_key(const std::vector<Pointer>& values, Rng& rng) {
  std::map<std::string, std::vector<Pointer>> by_key;
  for (const auto& p : values) by_key[key_of(p)].push_back(p);
  auto group = by_key.begin();
  std::advance(group, static_cast<long>(rng.below(by_key.size())));
  return rng.pick(group->second);
}

enum class Edit { Delete, Retype, Extreme, NanLike, Empty, Resize, String, Copy, Raw, Duplicate, Rename };
constexpr std::size_t kEdits = static_cast<std::size_t>(Edit::Rename) + 1;

/// Another name for a key: its other unit (goal_deg <-> goal_rad, so both are given), another
/// key of the file, a comment key, or a typo.
std::string renamed(const std::string& key, const std::vector<Pointer>& all, Rng& rng) {
  const auto swap_suffix = [&](const std::string& from, const std::string& to) -> std::string {
    const auto at = key.rfind(from);
    return at == std::string::npos ? "" : key.substr(0, at) + to + key.substr(at + from.size());
  };
  switch (rng.below(5)) {
    case 0: {
      for (const auto& [from, to] : std::vector<std::pair<std::string, std::string>>{
               {"_deg", "_rad"}, {"_rad", "_deg"}, {"_rad_s", "_deg_s"}, {"_deg_s", "_rad_s"}})
        if (const std::string other = swap_suffix(from, to); !other.empty()) return other;
      return key + "_deg";
    }
    case 1: return key_of(rng.pick(all));
    case 2: return "_comment";
    case 3: return std::string(100000, 'k');
    default: {
      std::string typo = key.empty() ? "x" : key;
      typo[rng.below(typo.size())] = 'q';
      return typo;
    }
  }
}

/// Changes one value of `doc` (or puts a marker for a raw piece of text); returns what it did.
std::string mutate_value(json& doc, Rng& rng, std::vector<std::pair<std::string, std::string>>& raw) {
  const auto edit = static_cast<Edit>(rng.below(kEdits));
  const std::vector<Pointer> at = values_where(doc, [edit](const Pointer& p, const json& v) {
    switch (edit) {
      case Edit::Extreme:
      case Edit::NanLike: return v.is_number();
      case Edit::Empty:
      case Edit::Resize: return v.is_array();
      case Edit::String: return v.is_string();
      case Edit::Duplicate: return v.is_object() && !v.empty();
      case Edit::Retype: return true;
      default: return !p.empty();  // a value inside the document, not the document itself
    }
  });
  if (at.empty()) return "nothing to edit";  // an earlier edit made the document a scalar
  const Pointer p = pick_by_key(at, rng);
  json& v = doc[p];
  switch (edit) {
    case Edit::Delete: {
      json& parent = doc[p.parent_pointer()];
      if (parent.is_object()) {
        parent.erase(p.back());
      } else {
        parent.erase(static_cast<std::size_t>(std::stoul(p.back())));
      }
      return "delete " + p.to_string();
    }
    case Edit::Retype:
      v = rng.pick(other_types());
      return "retype " + p.to_string() + " = " + v.dump();
    case Edit::Extreme:  // an extreme, negative or huge number
      v = rng.pick(extreme_numbers());
      return "number " + p.to_string() + " = " + v.dump();
    case Edit::NanLike:
      v = rng.pick(nan_like_strings());
      return "nan-like " + p.to_string() + " = " + v.dump();
    case Edit::Empty:
      v = json::array();
      return "empty " + p.to_string();
    case Edit::Resize:  // one longer or one shorter
      if (!v.empty() && rng.one_in(2)) {
        v.erase(v.size() - 1);
        return "shorten " + p.to_string();
      }
      v.push_back(v.empty() ? json(1.0) : json(v[0]));
      return "lengthen " + p.to_string();
    case Edit::String:  // an odd string, or another string of the file (a phase name as a controller id)
      v = rng.one_in(3) ? json(doc[rng.pick(at)]) : json(rng.pick(odd_strings()));
      return "string " + p.to_string() + " = " + v.dump(-1, ' ', false, json::error_handler_t::replace);
    case Edit::Copy: {  // another value anywhere (a vec3 where an object belongs, ...)
      const Pointer from = rng.pick(at);
      doc[p] = json(doc[from]);
      return "copy " + from.to_string() + " to " + p.to_string();
    }
    case Edit::Raw: {
      const std::string marker = kMarker + std::to_string(raw.size());
      v = marker;
      raw.emplace_back(json(marker).dump(), rng.pick(raw_values()));
      return "raw " + p.to_string() + " = " + raw.back().second.substr(0, 40);
    }
    case Edit::Rename: {  // in place: the key order decides which of two keys an error names
      json& parent = doc[p.parent_pointer()];
      if (!parent.is_object()) return "nothing to rename";
      std::vector<Pointer> all;
      collect(doc, Pointer(), all);
      const std::string to = renamed(p.back(), all, rng);
      json object = json::object();
      for (const auto& item : parent.items()) object[item.key() == p.back() ? to : item.key()] = item.value();
      parent = std::move(object);
      return "rename " + p.to_string() + " to " + to;
    }
    case Edit::Duplicate: {
      auto it = v.begin();
      std::advance(it, static_cast<long>(rng.below(v.size())));
      const std::string key = it.key();
      const json value = rng.one_in(2) ? json(it.value()) : json(rng.pick(extreme_numbers()));
      const std::string marker = kMarker + std::to_string(raw.size());
      v[marker] = value;
      raw.emplace_back(json(marker).dump(), json(key).dump());
      return "duplicate " + (p / key).to_string();
    }
  }
  return "";
}

Mutant make_mutant(const json& original, const std::string& original_text, Rng& rng) {
  Mutant m;
  if (rng.one_in(8)) {  // the file as shipped, its bytes flipped or cut short
    m.text = original_text;
    if (rng.one_in(2)) {
      const std::size_t cut = rng.below(m.text.size());
      m.text.resize(cut);
      m.what = "truncate at byte " + std::to_string(cut);
    } else {
      const std::size_t flips = 1 + rng.below(4);
      m.what = "flip bytes";
      for (std::size_t i = 0; i < flips; ++i) {
        const std::size_t at = rng.below(m.text.size());
        m.text[at] = rng.byte();
        m.what += " " + std::to_string(at);
      }
    }
    return m;
  }
  json doc = original;
  std::vector<std::pair<std::string, std::string>> raw;  // marker's JSON text -> its raw piece
  const std::size_t edits = rng.one_in(4) ? 2 + rng.below(3) : 1;
  for (std::size_t i = 0; i < edits; ++i) {
    if (!m.what.empty()) m.what += "; ";
    m.what += mutate_value(doc, rng, raw);
  }
  m.text = doc.dump(rng.one_in(2) ? 2 : -1, ' ', false, json::error_handler_t::replace);
  for (const auto& [marker, piece] : raw) {
    // A later edit may have removed or copied the marker: replace every copy there is.
    for (auto at = m.text.find(marker); at != std::string::npos; at = m.text.find(marker, at + piece.size()))
      m.text.replace(at, marker.size(), piece);
  }
  if (rng.one_in(10)) {
    m.text.resize(rng.below(m.text.size()));
    m.what += "; then truncate";
  }
  return m;
}

/// What is wrong with a scenario that loaded ("" if nothing): it must be inside the limits.
std::string outside_limits(const ffsr::Scenario& s) {
  const bool name_ok = !s.name.empty() && s.name.size() <= ffsr::kMaxNameLength && s.name[0] != '.' &&
                       std::all_of(s.name.begin(), s.name.end(), [](unsigned char c) {
                         return std::isalnum(c) || c == '_' || c == '.' || c == '-';
                       });
  if (!name_ok) return "name " + s.name;
  if (!(s.dt_s >= ffsr::kMinStepS) || !(s.max_time_s >= s.dt_s) || !(s.max_time_s <= ffsr::kMaxTimeS))
    return "dt_s " + std::to_string(s.dt_s) + ", max_time_s " + std::to_string(s.max_time_s);
  // The step past the end, in double: an int64 product that overflowed would be undefined.
  const double past_end_ns = (s.max_time_s / s.dt_s + 2) * std::llround(s.dt_s * 1e9);
  if (!(past_end_ns < 9.2e18)) return "t_ns past the end " + std::to_string(past_end_ns);
  if (ffsr::step_time_ns(1, s.dt_s) < 1) return "dt_ns < 1";
  for (const auto& c : s.controllers)
    if (c.id.empty() || c.id.size() > ffsr::kMaxNameLength) return "controller id " + c.id;
  for (const auto& e : s.schedule)
    if (e.step < 0) return "schedule step " + std::to_string(e.step);
  for (const auto& ph : s.phases)
    for (const auto& e : ph.exits)
      if (e.for_steps < 1) return "for_steps " + std::to_string(e.for_steps);
  if (s.runtime.domain_id < 0 || s.runtime.domain_id > 230) return "domain_id " + std::to_string(s.runtime.domain_id);
  std::vector<ffsr::Vec3> axes;
  for (const auto& w : s.robot.wheels) axes.push_back(w.axis);
  for (const auto& l : s.robot.links) axes.push_back(l.joint_axis);
  if (s.target) axes.push_back(s.target->surface_normal);
  for (const auto& a : axes)
    if (!(std::abs(std::hypot(a[0], a[1], a[2]) - 1) < 1e-12)) return "an axis not of unit length";
  return "";
}

/// "" if loading `text` ends as the loader promises, else what went wrong.
std::string misbehaviour(const std::string& text, const std::string& file, bool& loaded) {
  loaded = false;
  try {
    const ffsr::Scenario s = ffsr::parse_scenario(text, file);
    loaded = true;
    const std::string wrong = outside_limits(s);
    return wrong.empty() ? "" : "loaded outside the limits: " + wrong;
  } catch (const ffsr::ScenarioError& e) {
    const std::string m = e.what();
    if (m.find('\n') != std::string::npos || m.find('\r') != std::string::npos) return "message on several lines: " + m;
    if (m.rfind(file + ": ", 0) != 0 || m.find(": expected ") == std::string::npos)
      return "message not \"FILE: KEY: expected ...\": " + m;
    // Values and tokens in a message are cut short: a line of a screen or two, not the file.
    if (m.size() > file.size() + kMaxMessage) return "message of " + std::to_string(m.size()) + " characters: " + m;
    return "";
  } catch (const std::exception& e) {
    return std::string("threw ") + typeid(e).name() + " instead of a ScenarioError: " + e.what();
  } catch (...) {
    return "threw something that is not a std::exception";
  }
}

}  // namespace

TEST(ScenarioFuzz, EveryMutantOfEveryShippedScenarioLoadsOrFailsOnOneLine) {
  const std::vector<std::string> scenarios = shipped_scenarios();
  ASSERT_GE(scenarios.size(), 10u) << "run from the project root";
  const char* more = std::getenv("FFSR_FUZZ_MUTANTS");
  const char* other_seed = std::getenv("FFSR_FUZZ_SEED");
  const int mutants = more ? std::atoi(more) : kMutantsPerScenario;
  const std::uint64_t seed = other_seed ? std::strtoull(other_seed, nullptr, 10) : kSeed;
  int loaded_count = 0, rejected_count = 0, reported = 0;
  for (std::size_t f = 0; f < scenarios.size(); ++f) {
    const std::string original_text = read_text(scenarios[f]);
    const json original = json::parse(original_text);
    bool loaded = false;
    ASSERT_EQ(misbehaviour(original_text, scenarios[f], loaded), "") << scenarios[f];
    ASSERT_TRUE(loaded) << scenarios[f] << " as shipped";
    Rng rng(seed_of(scenarios[f], seed));
    for (int i = 0; i < mutants; ++i) {
      const Mutant m = make_mutant(original, original_text, rng);
      const std::string wrong = misbehaviour(m.text, scenarios[f], loaded);
      (loaded ? loaded_count : rejected_count) += 1;
      if (!wrong.empty() && ++reported <= 20)
        ADD_FAILURE() << scenarios[f] << " mutant " << i << " (" << m.what.substr(0, 300) << "): " << wrong.substr(0, 500);
    }
  }
  EXPECT_EQ(reported, 0) << "mutants that misbehaved (the first 20 are shown)";
  // Both outcomes must occur, or the mutations test nothing.
  EXPECT_GT(loaded_count, 100);
  EXPECT_GT(rejected_count, 100);
  std::cout << loaded_count << " mutants loaded, " << rejected_count << " rejected\n";
}
