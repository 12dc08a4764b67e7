// A run's folder as `ffsr ctl` finds it: run.json (run id, domain, DDS configuration), the
// control token that only the run's own user can read, and the per-user list of runs started.
#pragma once

#include <string>

#include <nlohmann/json_fwd.hpp>

namespace ffsr {

/// Creates `path` and its parents (each with `mode`); throws naming the one that failed.
void make_dirs(const std::string& path, unsigned mode = 0755);

/// Writes `text` whole to a temporary file with `mode`, then renames it to `path`: a reader never
/// sees half of it. Throws naming the file.
void write_file(const std::string& path, const std::string& text, unsigned mode);

/// run.json in `out_dir`: what `ffsr ctl` needs to reach the run (with the keys folder of a
/// `--secure` run, "" otherwise, and its runtime.discovery, "run" or "domain"), the software
/// version, and the DDS configuration of $CYCLONEDDS_URI copied into the folder as dds.xml (a
/// single file or inline XML; anything else is recorded as the URI). No path of the machine
/// that ran it is written but the keys folder of a --secure run (keys are never copied).
void write_run_json(const std::string& out_dir, const std::string& run_id, int domain_id, const std::string& scenario_path,
                    const std::string& secure_dir, const std::string& discovery);
/// The CYCLONEDDS_URI a tool of the run in `folder` (with its parsed run.json) uses: its dds.xml,
/// or the URI recorded, or the default localhost configuration.
std::string run_dds_uri(const std::string& folder, const nlohmann::json& run);

/// True if `path` does not exist or is an empty folder.
bool folder_is_empty(const std::string& path);
/// Removes everything inside the folder `path` (not the folder itself); throws naming what failed.
void clear_folder(const std::string& path);
/// Copies the file `from` to `to` (written whole, then renamed); throws naming the file.
void copy_file(const std::string& from, const std::string& to);

/// A new unguessable token (128 bits from /dev/urandom, in hex), written to
/// `out_dir`/control_token with mode 0600: only the user who started the run can read it, and
/// the orchestrator obeys only requests that carry it.
std::string create_control_token(const std::string& out_dir);
/// Throws naming the file and why (e.g. another user's run: permission denied).
std::string read_control_token(const std::string& out_dir);

/// This user's own state folder: $XDG_RUNTIME_DIR/ffsr, else ~/.local/state/ffsr (mode 0700).
std::string user_state_dir();
/// Remembers that `run_id`'s results are in `out_dir` (for `ffsr ctl --run RUN_ID`).
void remember_run(const std::string& run_id, const std::string& out_dir);
/// The run `ffsr ctl` acts on by default, for this user only.
void set_current_run(const std::string& run_id);
/// The results folder of `run` (a run id this user started, or a results folder); without one,
/// of this user's current run. Throws saying what is missing.
std::string find_run_folder(const std::string& run);

}  // namespace ffsr
