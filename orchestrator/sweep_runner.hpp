// `ffsr sweep`: runs every variant of a sweep (ffsr/sweep.hpp) as its own `ffsr run`, on local
// cores (--jobs N at a time) or as one Slurm array job, and writes the sweep folder:
//   sweep.json  the plan, the seed, the software version, each session's record (wall times)
//   sweep.csv   one row per variant: its values, end reason, steps, state log sha256, metrics
//   variants/NNNN.json  every variant as a full scenario (validated before anything runs)
//   runs/NNNN/  its results folder; logs/NNNN.log its `ffsr run` output
//   results/NNNN.json  its record, written when it ended (what --resume keeps)
//   plots/      histograms of each metric, scatter of each metric against each varied key
#pragma once

#include <cstdint>
#include <string>

namespace ffsr {

struct SweepOptions {
  std::string file, out;
  int jobs = 0;                 // 0: one per CPU this process may use
  bool resume = false, force = false, multi_process = false, quiet = false, no_plot = false, mcap = false;
  double run_timeout_s = 0;     // 0: none
  bool slurm = false;
  std::string partition;
  int max_parallel = 0;         // Slurm's %K: at most K tasks at once (0: Slurm's choice)
  int block = 0;                // variants per Slurm task (0: as few as keep the array <= 1000 tasks)
  std::string task_prefix;      // prepended to each Slurm task's command (a container runner)
};

int cmd_sweep(const SweepOptions& options);

/// One Slurm array task: runs the variants of line TASK of DIR/slurm/tasks.txt, one after the
/// other, recording each as the local runner does.
int cmd_sweep_task(const std::string& dir, int64_t task);

}  // namespace ffsr
