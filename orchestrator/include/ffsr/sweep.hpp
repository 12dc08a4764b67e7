// A sweep: a base scenario and its variations (grids and seeded random draws over any of its
// keys, addressed by JSON pointer), expanded into one full scenario per variant, and the table of
// their results (docs/scenario.md, "Sweep files"). This is the plan and the record only; running
// the variants is `ffsr sweep`'s (orchestrator/sweep_runner.cpp).
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace ffsr {

/// A sweep file that cannot be run: the message names the file and the entry.
struct SweepError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// "0007": variant i's file and folder name in a sweep of n (4 digits, more for 10000 or more).
std::string sweep_label(int64_t i, int64_t n);

/// One varied quantity: a column of sweep.csv. It sets every key it points to, to its value, or
/// multiplies them by it (`scale`: a number, or each number of an array).
struct SweepEntry {
  enum class Kind { Grid, Uniform, Normal, TruncatedNormal };
  std::string name;   // the column
  std::string where;  // "grid[0]", "random[2]": for messages
  std::vector<std::string> pointers;
  bool scale = false;
  Kind kind = Kind::Grid;
  std::vector<nlohmann::json> values;  // a grid's
  double min = 0, max = 0;             // uniform; truncated normal's bounds
  double mean = 0, sd = 0;             // normal, truncated normal
};

struct SweepPlan {
  std::string file;       // the sweep file, as given
  std::string name;
  std::string base_file;  // the base scenario, as the sweep file names it relative to itself
  nlohmann::json sweep;   // the sweep file as read
  nlohmann::json base;    // the base scenario as read, with the sweep's `set` applied
  uint64_t seed = 0;
  int64_t draws = 1;
  std::vector<SweepEntry> grid, random;

  /// The grid's points times the draws: grid outer (the first entry slowest), draws inner. Draw d
  /// takes the same random values at every grid point (common random numbers: grid points are
  /// compared under the same dispersions).
  int64_t size() const;
  /// The entries in sweep.csv's order: the grid's, then the random ones.
  std::vector<const SweepEntry*> entries() const;
  /// Variant i's value of each entry (entries()' order): a grid value, or a draw.
  std::vector<nlohmann::json> values(int64_t i) const;
  /// Variant i as a full scenario: the base with every entry applied, named NAME_vNNNN.
  nlohmann::json variant(int64_t i) const;
  std::string label(int64_t i) const { return sweep_label(i, size()); }
  /// Fingerprint of what the variants are made of (the sweep file and the base scenario as read),
  /// for --resume to refuse a folder made by another plan.
  std::string fingerprint() const;
};

/// Reads and checks a sweep file (before anything runs): unknown keys, a pointer that is not a
/// key of the base scenario, a draw's parameters, zero variants. Throws SweepError.
SweepPlan load_sweep(const std::string& path);

/// A random draw of entry e (its index among the random entries) for draw d, from the plan's
/// seed: splitmix64 streams and Box-Muller, so a draw is the same on every machine and compiler.
double sweep_draw(const SweepEntry& entry, uint64_t seed, int64_t d, size_t e);

/// sweep.csv: one row per variant, in order: the variant, each entry's value, then from its record
/// (results/NNNN.json; missing: the variant has not run) the end reason and detail, the steps, the
/// state log's sha256, and every metric any variant reports (metric.NAME, sorted). Nothing in it
/// depends on the machine or the schedule: a resumed sweep ends with the same file.
std::string sweep_csv(const SweepPlan& plan, const std::vector<std::optional<nlohmann::json>>& records);

/// The scenario validator's name of a pointer's key ("/robot/links/0/mass_kg" ->
/// "robot.links[0].mass_kg"), to tell which entry set a key that a variant's error names.
std::string pointer_key_name(const std::string& pointer);

}  // namespace ffsr
