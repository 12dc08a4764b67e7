#include "ffsr/sweep.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "ffsr/sha256.hpp"

namespace ffsr {

using nlohmann::json;

namespace {

std::string compact(const json& v) { return v.dump(); }

std::string folder_of(const std::string& path) {
  const size_t slash = path.rfind('/');
  return slash == std::string::npos ? "" : path.substr(0, slash + 1);
}

json read_json(const std::string& path, const std::string& what) {
  std::ifstream in(path);
  if (!in) throw SweepError(what + " " + path + ": cannot be read");
  try {
    return json::parse(in);
  } catch (const json::parse_error& e) {
    throw SweepError(what + " " + path + ": not JSON: " + e.what());
  }
}

/// Checks of one sweep file, each failing with the file and the entry's key.
class Checker {
 public:
  explicit Checker(std::string file) : file_(std::move(file)) {}
  [[noreturn]] void fail(const std::string& key, const std::string& expected, const std::string& got) const {
    throw SweepError("sweep " + file_ + ": " + key + ": expected " + expected + ", got " + got);
  }
  void keys(const json& v, const std::string& key, const std::set<std::string>& allowed) const {
    if (!v.is_object()) fail(key, "an object", compact(v));
    for (const auto& [k, _] : v.items())
      if (!allowed.count(k)) {
        std::string names;
        for (const auto& a : allowed) names += (names.empty() ? "" : ", ") + a;
        fail(key.empty() ? k : key + "." + k, "a known key (one of " + names + ")", "an unknown key");
      }
  }
  double number(const json& v, const std::string& key) const {
    if (!v.is_number() || !std::isfinite(v.get<double>())) fail(key, "a finite number", compact(v));
    return v.get<double>();
  }

 private:
  std::string file_;
};

/// What a pointer reaches in the base scenario, or why it reaches nothing.
const json* resolve(const json& base, const std::string& pointer, std::string* why) {
  json::json_pointer p;
  try {
    p = json::json_pointer(pointer);
  } catch (const json::exception& e) {
    *why = "not a JSON pointer (\"/key/0/key\")";
    return nullptr;
  }
  const json* at = &base;
  std::string walked;
  // Walk token by token so the message names the first key that is not there.
  std::vector<std::string> tokens;
  for (json::json_pointer q = p; !q.empty(); q.pop_back()) tokens.insert(tokens.begin(), q.back());
  for (const std::string& t : tokens) {
    if (at->is_object()) {
      if (!at->contains(t)) {
        *why = "no key \"" + t + "\" at " + (walked.empty() ? "the top" : walked);
        return nullptr;
      }
      at = &(*at)[t];
    } else if (at->is_array()) {
      const bool digits = !t.empty() && std::all_of(t.begin(), t.end(), [](char c) { return c >= '0' && c <= '9'; });
      if (!digits || std::stoul(t) >= at->size()) {
        *why = walked + " has " + std::to_string(at->size()) + " elements (no [" + t + "])";
        return nullptr;
      }
      at = &(*at)[std::stoul(t)];
    } else {
      *why = walked + " is " + compact(*at) + ", which has no \"" + t + "\"";
      return nullptr;
    }
    walked += "/" + t;
  }
  return at;
}

bool numbers_only(const json& v) {
  if (v.is_number()) return true;
  if (!v.is_array() || v.empty()) return false;
  return std::all_of(v.begin(), v.end(), [](const json& x) { return x.is_number(); });
}

json scaled(const json& v, double factor) {
  if (v.is_number()) return v.get<double>() * factor;
  json out = json::array();
  for (const json& x : v) out.push_back(x.get<double>() * factor);
  return out;
}

// splitmix64 (Steele, Lea, Flood 2014): a stream per (seed, draw, entry).
uint64_t splitmix(uint64_t& s) {
  uint64_t z = (s += 0x9E3779B97F4A7C15ULL);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

struct Stream {
  uint64_t s;
  double uniform() { return static_cast<double>(splitmix(s) >> 11) * 0x1.0p-53; }  // [0, 1)
  double normal() {  // Box-Muller, the cosine half
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
};

double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

}  // namespace

int64_t SweepPlan::size() const {
  int64_t n = draws;
  for (const auto& g : grid) n *= static_cast<int64_t>(g.values.size());
  return n;
}

std::vector<const SweepEntry*> SweepPlan::entries() const {
  std::vector<const SweepEntry*> e;
  for (const auto& g : grid) e.push_back(&g);
  for (const auto& r : random) e.push_back(&r);
  return e;
}

std::vector<json> SweepPlan::values(int64_t i) const {
  std::vector<json> v;
  int64_t point = i / draws;
  const int64_t d = i % draws;
  std::vector<json> g(grid.size());
  for (size_t k = grid.size(); k-- > 0;) {  // the last grid entry varies fastest
    const auto n = static_cast<int64_t>(grid[k].values.size());
    g[k] = grid[k].values[static_cast<size_t>(point % n)];
    point /= n;
  }
  v.insert(v.end(), g.begin(), g.end());
  for (size_t e = 0; e < random.size(); ++e) v.push_back(sweep_draw(random[e], seed, d, e));
  return v;
}

double sweep_draw(const SweepEntry& entry, uint64_t seed, int64_t d, size_t e) {
  Stream st{seed ^ (static_cast<uint64_t>(d) + 1) * 0xD1B54A32D192ED03ULL ^ (static_cast<uint64_t>(e) + 1) * 0x8CB92BA72F3D8DD7ULL};
  splitmix(st.s);
  switch (entry.kind) {
    case SweepEntry::Kind::Uniform: return entry.min + (entry.max - entry.min) * st.uniform();
    case SweepEntry::Kind::Normal: return entry.mean + entry.sd * st.normal();
    case SweepEntry::Kind::TruncatedNormal:
      // Rejection: load_sweep refuses bounds holding less than 1e-4 of the distribution, so this
      // ends (a million tries fail with probability below 1e-43).
      for (int tries = 0; tries < 1000000; ++tries) {
        const double x = entry.mean + entry.sd * st.normal();
        if (x >= entry.min && x <= entry.max) return x;
      }
      throw SweepError(entry.where + ": no draw within [min, max] in a million tries");
    default: throw SweepError(entry.where + ": not a random entry");
  }
}

json SweepPlan::variant(int64_t i) const {
  json s = base;
  const auto vals = values(i);
  const auto es = entries();
  for (size_t k = 0; k < es.size(); ++k)
    for (const std::string& p : es[k]->pointers) {
      json& at = s[json::json_pointer(p)];
      at = es[k]->scale ? scaled(at, vals[k].get<double>()) : vals[k];
    }
  s["name"] = base.value("name", std::string("scenario")) + "_v" + label(i);
  return s;
}

std::string sweep_label(int64_t i, int64_t n) {
  int width = 4;
  for (n -= 1; n >= 10000; n /= 10) ++width;
  char buf[32];
  std::snprintf(buf, sizeof buf, "%0*lld", width, static_cast<long long>(i));
  return buf;
}

std::string SweepPlan::fingerprint() const {
  Sha256 h;
  h.update(sweep.dump());
  h.update("\n");
  h.update(base.dump());
  return h.hex_digest();
}

SweepPlan load_sweep(const std::string& path) {
  SweepPlan plan;
  plan.file = path;
  plan.sweep = read_json(path, "sweep");
  const Checker c(path);
  const json& root = plan.sweep;
  c.keys(root, "", {"name", "description", "base", "set", "seed", "draws", "grid", "random"});
  if (!root.contains("base") || !root["base"].is_string()) c.fail("base", "the base scenario's file (relative to the sweep file)", root.contains("base") ? compact(root["base"]) : "nothing");
  plan.base_file = root["base"].get<std::string>();
  const std::string base_path = plan.base_file.rfind('/', 0) == 0 ? plan.base_file : folder_of(path) + plan.base_file;
  plan.base = read_json(base_path, "sweep " + path + ": base");
  if (!plan.base.is_object()) c.fail("base", "a scenario (a JSON object)", compact(plan.base));
  // `set`: fixed values every variant takes, applied to the base before the entries (a key
  // may be new if its parent object exists: a controller parameter the base leaves at its default).
  if (root.contains("set")) {
    if (!root["set"].is_object()) c.fail("set", "an object of JSON pointer: value", compact(root["set"]));
    for (const auto& [p, value] : root["set"].items()) {
      const std::string key = "set[\"" + p + "\"]";
      if (p == "/name") c.fail(key, "a key other than /name", "\"/name\"");
      json::json_pointer ptr;
      try {
        ptr = json::json_pointer(p);
      } catch (const json::exception&) {
        c.fail(key, "a JSON pointer (\"/key/0/key\")", "\"" + p + "\"");
      }
      if (ptr.empty()) c.fail(key, "a key, not the whole scenario", "\"\"");
      std::string why;
      const json* parent = resolve(plan.base, ptr.parent_pointer().to_string(), &why);
      if (!parent) c.fail(key, "a key whose parent is in the base scenario " + plan.base_file, "\"" + p + "\" (" + why + ")");
      if (parent->is_array()) {
        if (!resolve(plan.base, p, &why)) c.fail(key, "an element the base's list has", "\"" + p + "\" (" + why + ")");
      } else if (!parent->is_object()) {
        c.fail(key, "a key of an object", "\"" + p + "\" (its parent is " + compact(*parent) + ")");
      }
      plan.base[ptr] = value;
    }
  }
  plan.name = root.value("name", std::string());
  if (plan.name.empty() || !std::all_of(plan.name.begin(), plan.name.end(), [](char ch) { return std::isalnum(static_cast<unsigned char>(ch)) || ch == '_'; }))
    c.fail("name", "a name of [A-Za-z0-9_]+", root.contains("name") ? compact(root["name"]) : "nothing");
  if (root.contains("seed")) {
    if (!root["seed"].is_number_unsigned()) c.fail("seed", "a whole number >= 0", compact(root["seed"]));
    plan.seed = root["seed"].get<uint64_t>();
  }

  std::set<std::string> names, pointers;
  auto read_entry = [&](const json& v, const std::string& where, bool random) {
    SweepEntry e;
    e.where = where;
    const std::set<std::string> allowed = random
                                              ? std::set<std::string>{"name", "pointer", "pointers", "scale", "uniform", "normal", "truncated_normal"}
                                              : std::set<std::string>{"name", "pointer", "pointers", "scale", "values"};
    c.keys(v, where, allowed);
    if (v.contains("pointer") == v.contains("pointers")) c.fail(where, "one of \"pointer\" (a key) or \"pointers\" (keys set together)", v.contains("pointer") ? "both" : "neither");
    if (v.contains("pointer")) {
      if (!v["pointer"].is_string()) c.fail(where + ".pointer", "a JSON pointer string", compact(v["pointer"]));
      e.pointers.push_back(v["pointer"].get<std::string>());
    } else {
      if (!v["pointers"].is_array() || v["pointers"].empty()) c.fail(where + ".pointers", "a non-empty list of JSON pointers", compact(v["pointers"]));
      for (const json& p : v["pointers"]) {
        if (!p.is_string()) c.fail(where + ".pointers", "JSON pointer strings", compact(p));
        e.pointers.push_back(p.get<std::string>());
      }
    }
    if (v.contains("scale")) {
      if (!v["scale"].is_boolean()) c.fail(where + ".scale", "true or false", compact(v["scale"]));
      e.scale = v["scale"].get<bool>();
    }
    for (size_t k = 0; k < e.pointers.size(); ++k) {
      const std::string key = v.contains("pointer") ? where + ".pointer" : where + ".pointers[" + std::to_string(k) + "]";
      const std::string& p = e.pointers[k];
      if (p == "/name") c.fail(key, "a key other than /name (each variant is named after the base)", "\"/name\"");
      std::string why;
      const json* at = resolve(plan.base, p, &why);
      if (!at) c.fail(key, "a key of the base scenario " + plan.base_file, "\"" + p + "\" (" + why + ")");
      if ((random || e.scale) && !(e.scale ? numbers_only(*at) : at->is_number()))
        c.fail(key, std::string("a key whose value is ") + (e.scale ? "a number or a list of numbers (scale multiplies them)" : "a number (a draw sets it)"),
               "\"" + p + "\", which is " + compact(*at));
      for (const std::string& q : pointers)
        if (q == p || p.rfind(q + "/", 0) == 0 || q.rfind(p + "/", 0) == 0)
          c.fail(key, "a key no other entry sets", "\"" + p + "\", which overlaps \"" + q + "\"");
      pointers.insert(p);
    }
    e.name = v.value("name", std::string());
    if (e.name.empty() && e.pointers.size() == 1) e.name = e.pointers.front();
    if (e.name.empty()) c.fail(where + ".name", "a column name (an entry of several pointers needs one)", "nothing");
    if (e.name.find_first_of(",\"\n\r") != std::string::npos) c.fail(where + ".name", "a column name without commas, quotes or line breaks", compact(e.name));
    if (!names.insert(e.name).second) c.fail(where + ".name", "a name no other entry has", compact(e.name));

    if (!random) {
      if (!v.contains("values") || !v["values"].is_array()) c.fail(where + ".values", "a list of values", v.contains("values") ? compact(v["values"]) : "nothing");
      if (v["values"].empty()) c.fail(where + ".values", "at least one value (an empty grid makes zero variants)", "[]");
      for (size_t k = 0; k < v["values"].size(); ++k) {
        const json& x = v["values"][k];
        if (e.scale && !x.is_number()) c.fail(where + ".values[" + std::to_string(k) + "]", "a number (a scale factor)", compact(x));
        e.values.push_back(x);
      }
      return e;
    }
    int dists = 0;
    for (const char* k : {"uniform", "normal", "truncated_normal"}) dists += v.contains(k) ? 1 : 0;
    if (dists != 1) c.fail(where, "exactly one distribution: uniform, normal or truncated_normal", std::to_string(dists));
    if (v.contains("uniform")) {
      e.kind = SweepEntry::Kind::Uniform;
      const json& u = v["uniform"];
      c.keys(u, where + ".uniform", {"min", "max"});
      if (!u.contains("min") || !u.contains("max")) c.fail(where + ".uniform", "\"min\" and \"max\"", compact(u));
      e.min = c.number(u["min"], where + ".uniform.min");
      e.max = c.number(u["max"], where + ".uniform.max");
      if (!(e.max > e.min)) c.fail(where + ".uniform.max", "a number > min (" + compact(u["min"]) + ")", compact(u["max"]));
    } else {
      const bool truncated = v.contains("truncated_normal");
      e.kind = truncated ? SweepEntry::Kind::TruncatedNormal : SweepEntry::Kind::Normal;
      const std::string k = truncated ? "truncated_normal" : "normal";
      const json& n = v[k];
      c.keys(n, where + "." + k, truncated ? std::set<std::string>{"mean", "sd", "min", "max"} : std::set<std::string>{"mean", "sd"});
      if (!n.contains("mean") || !n.contains("sd")) c.fail(where + "." + k, "\"mean\" and \"sd\"", compact(n));
      e.mean = c.number(n["mean"], where + "." + k + ".mean");
      e.sd = c.number(n["sd"], where + "." + k + ".sd");
      if (!(e.sd > 0)) c.fail(where + "." + k + ".sd", "a standard deviation > 0", compact(n["sd"]));
      if (truncated) {
        if (!n.contains("min") || !n.contains("max")) c.fail(where + "." + k, "\"min\" and \"max\" (the truncation)", compact(n));
        e.min = c.number(n["min"], where + "." + k + ".min");
        e.max = c.number(n["max"], where + "." + k + ".max");
        if (!(e.max > e.min)) c.fail(where + "." + k + ".max", "a number > min (" + compact(n["min"]) + ")", compact(n["max"]));
        const double mass = normal_cdf((e.max - e.mean) / e.sd) - normal_cdf((e.min - e.mean) / e.sd);
        if (mass < 1e-4) c.fail(where + "." + k, "bounds holding at least 1e-4 of the normal distribution", "bounds holding " + std::to_string(mass));
      }
    }
    return e;
  };

  for (const char* list : {"grid", "random"}) {
    if (!root.contains(list)) continue;
    if (!root[list].is_array()) c.fail(list, "a list of entries", compact(root[list]));
    for (size_t k = 0; k < root[list].size(); ++k) {
      const std::string where = std::string(list) + "[" + std::to_string(k) + "]";
      (list == std::string("grid") ? plan.grid : plan.random).push_back(read_entry(root[list][k], where, list == std::string("random")));
    }
  }
  if (root.contains("draws")) {
    if (!root["draws"].is_number_integer() || root["draws"].get<int64_t>() < 1)
      c.fail("draws", "a whole number >= 1 (zero draws make zero variants)", compact(root["draws"]));
    plan.draws = root["draws"].get<int64_t>();
    if (plan.random.empty() && plan.draws != 1) c.fail("draws", "1 or nothing for a sweep without random entries (every draw would be the same)", compact(root["draws"]));
  } else if (!plan.random.empty()) {
    c.fail("draws", "the number of random draws (random entries need it)", "nothing");
  }
  if (plan.grid.empty() && plan.random.empty()) c.fail("(root)", "a \"grid\" or \"random\" entry (a sweep of nothing has zero variants)", "neither");
  if (plan.size() > 10000000) c.fail("(root)", "at most 10^7 variants", std::to_string(plan.size()));
  return plan;
}

std::string pointer_key_name(const std::string& pointer) {
  std::string out;
  json::json_pointer p;
  try {
    p = json::json_pointer(pointer);
  } catch (const json::exception&) {
    return pointer;
  }
  std::vector<std::string> tokens;
  for (json::json_pointer q = p; !q.empty(); q.pop_back()) tokens.insert(tokens.begin(), q.back());
  for (const std::string& t : tokens) {
    const bool digits = !t.empty() && std::all_of(t.begin(), t.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
    out += digits ? "[" + t + "]" : (out.empty() ? "" : ".") + t;
  }
  return out;
}

namespace {

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n\r") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

std::string csv_value(const json& v) {
  if (v.is_null()) return "";
  if (v.is_number_float()) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", v.get<double>());
    return buf;
  }
  if (v.is_string()) return csv_field(v.get<std::string>());
  return csv_field(v.dump());
}

}  // namespace

std::string sweep_csv(const SweepPlan& plan, const std::vector<std::optional<json>>& records) {
  std::set<std::string> metrics;
  for (const auto& r : records)
    if (r && r->contains("metrics") && (*r)["metrics"].is_object())
      for (const auto& [k, _] : (*r)["metrics"].items()) metrics.insert(k);
  std::ostringstream out;
  out << "variant";
  for (const SweepEntry* e : plan.entries()) out << "," << csv_field(e->name);
  out << ",end_reason,end_detail,steps,state_log_sha256";
  for (const auto& m : metrics) out << "," << csv_field("metric." + m);
  out << "\n";
  for (int64_t i = 0; i < plan.size(); ++i) {
    out << i;
    for (const json& v : plan.values(i)) out << "," << csv_value(v);
    const auto& r = records.at(static_cast<size_t>(i));
    if (!r) {
      out << ",missing,the variant has not run,,";
      for (size_t k = 0; k < metrics.size(); ++k) out << ",";
      out << "\n";
      continue;
    }
    std::string detail = r->value("end_detail", std::string());  // one line: a message's line breaks as spaces
    detail.erase(std::unique(detail.begin(), detail.end(), [](char a, char b) { return std::isspace(static_cast<unsigned char>(a)) && std::isspace(static_cast<unsigned char>(b)); }), detail.end());
    std::replace_if(detail.begin(), detail.end(), [](char ch) { return std::isspace(static_cast<unsigned char>(ch)); }, ' ');
    while (!detail.empty() && detail.back() == ' ') detail.pop_back();
    out << "," << csv_value(r->value("end_reason", json())) << "," << csv_field(detail) << ","
        << csv_value(r->value("steps", json())) << "," << csv_value(r->value("state_log_sha256", json()));
    const json m = r->value("metrics", json::object());
    for (const auto& name : metrics) out << "," << csv_value(m.is_object() && m.contains(name) ? m[name] : json());
    out << "\n";
  }
  return out.str();
}

}  // namespace ffsr
