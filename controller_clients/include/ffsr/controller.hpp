// Control laws as pure classes: no I/O, no middleware, testable on their own (Drake-style:
// a controller declares the channels it drives; its law is a function of the published
// state it is given plus its own internal state). The generic client process wraps one.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "ffsr/plant_state.hpp"
#include "ffsr/scenario.hpp"

namespace ffsr {

namespace wire {
struct CommandMsg;
}

/// What a controller sees at step k: the published state and nothing else.
struct ControllerInput {
  long step = 0;
  double time_s = 0;
  std::string phase;
  const PlantSnapshot* plant = nullptr;
};

/// Torques per channel, in the channel's order (joints: joint 1..n in N m; wheels: motor
/// torque on wheel 1..m about its spin axis in N m, the base feels the opposite).
struct ControllerOutput {
  std::vector<std::pair<std::string, std::vector<double>>> channels;
  /// Named internal signals for the record (gains, sliding variables, phases, ...), each
  /// named "name {unit}"; recorded in diagnostics_<controller>.csv.
  std::vector<std::pair<std::string, double>> diagnostics;
  void set(const std::string& channel, std::vector<double> values);
  /// set(), copying `n` values into storage the output already has for the channel (this
  /// step's, or last step's kept by recycle()).
  void set_values(const std::string& channel, const double* values, size_t n);
  /// diagnostics = the `names` with `values`, reusing the names already held (this step's, or
  /// last step's kept by recycle()) when they are the same list.
  void set_diagnostics(const std::vector<std::string>& names, const double* values);
  /// Empties the output for the next step as a fresh one would be, but keeps its channels and
  /// diagnostics aside for set_values and set_diagnostics to reuse (what they do not reuse is
  /// dropped at the next recycle): a caller that steps a law with one output calls it before
  /// each compute, and a law that writes the same channels and names every step allocates nothing
  /// for them.
  void recycle();

 private:
  std::vector<std::pair<std::string, std::vector<double>>> spare_channels_;
  std::vector<std::pair<std::string, double>> spare_diagnostics_;
};

/// Writes `out` into `cmd` as the Command of controller `writer_id` for step `step` (at `t_ns`)
/// of run `run_id`, epoch 0: its channels and diagnostics, not compute_ns. A caller that keeps
/// one command from step to step allocates nothing here once the command has had the law's
/// channels and names (its strings and vectors keep their storage).
void fill_command(wire::CommandMsg& cmd, const std::string& run_id, const std::string& writer_id, int64_t step, int64_t t_ns,
                  const ControllerOutput& out);

class Controller {
 public:
  virtual ~Controller() = default;
  /// The channels this controller computes commands for, e.g. {"wheels", "joints"}.
  virtual std::vector<std::string> channels() const = 0;
  /// One step of the law. Called once per step, in step order, while the controller is
  /// active or in shadow.
  virtual void compute(const ControllerInput& in, ControllerOutput& out) = 0;
};

/// Reads a controller's numeric parameter, with a default; throws ScenarioError naming
/// `controllers[i].params.KEY` if it has the wrong size.
class ParamReader {
 public:
  ParamReader(const Scenario& scenario, const ControllerSpec& spec);
  std::vector<double> vector(const std::string& key, size_t size, std::vector<double> fallback) const;
  std::vector<double> vector(const std::string& key, size_t size) const;  // required
  double scalar(const std::string& key, double fallback) const;
  std::string text(const std::string& key, const std::string& fallback) const;
  /// Throws if the spec has a parameter not in `known` (catches typos).
  void only(const std::vector<std::string>& known) const;
  [[noreturn]] void fail(const std::string& key, const std::string& expected, const std::string& got) const;

 private:
  const Scenario& scenario_;
  const ControllerSpec& spec_;
  std::string prefix_;
};

/// Clips values[i] to +-limits[i] (a limit of 0: unlimited), for a law that must not ask for
/// more than the plant gives; returns how many it cut, for the law's `torques_clipped {1}`
/// diagnostic (the plant's saturation flags cannot say who cut).
int clip_to_limits(double* values, const std::vector<double>& limits);

/// Every controller type the factory can build.
std::vector<std::string> known_controller_types();
/// Builds the controller `spec` of `scenario`; throws ScenarioError on bad parameters.
std::unique_ptr<Controller> make_controller(const Scenario& scenario, const ControllerSpec& spec);
/// Validates every controller of the scenario (types and parameters) without running any.
void check_controllers(const Scenario& scenario);

}  // namespace ffsr
