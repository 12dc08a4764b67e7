#include "ffsr/run_folder.hpp"
#include "ffsr/wire.hpp"

#include <fcntl.h>
#include <pwd.h>
#include <stdlib.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace ffsr {
namespace {

std::string absolute(const std::string& path) {
  char real[4096];
  return realpath(path.c_str(), real) ? std::string(real) : path;
}

bool is_dir(const std::string& path) {
  struct stat st;
  return stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::string read_line(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  return line;
}

}  // namespace

void write_file(const std::string& path, const std::string& text, unsigned mode) {
  const std::string tmp = path + ".tmp" + std::to_string(getpid());
  const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, static_cast<mode_t>(mode));
  if (fd < 0) throw std::runtime_error("cannot write " + tmp + ": " + std::strerror(errno));
  const bool ok = fchmod(fd, static_cast<mode_t>(mode)) == 0 && write(fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  const int err = errno;
  close(fd);
  if (!ok || rename(tmp.c_str(), path.c_str()) != 0) {
    unlink(tmp.c_str());
    throw std::runtime_error("cannot write " + path + ": " + std::strerror(ok ? errno : err));
  }
}

void make_dirs(const std::string& path, unsigned mode) {
  std::string partial;
  for (size_t i = 0; i <= path.size(); ++i) {
    if ((i == path.size() || path[i] == '/') && !partial.empty() && mkdir(partial.c_str(), mode) != 0 && errno != EEXIST)
      throw std::runtime_error("cannot create " + partial + ": " + std::strerror(errno));
    if (i < path.size()) partial += path[i];
  }
}

void write_run_json(const std::string& out_dir, const std::string& run_id, int domain_id, const std::string& scenario_path,
                    const std::string& secure_dir, const std::string& discovery) {
  const char* uri = std::getenv("CYCLONEDDS_URI");
  nlohmann::json run = {{"run_id", run_id}, {"domain_id", domain_id}, {"out", absolute(out_dir)},
                        {"scenario", scenario_path}, {"cyclonedds_uri", uri ? uri : ""}, {"secure", secure_dir},
                        {"discovery", discovery}};
  if (discovery == "run") run["discovery_tag"] = wire::discovery_tag(run_id);  // what a tool of this run sets
  write_file(out_dir + "/run.json", run.dump(2) + "\n", 0644);
}

std::string create_control_token(const std::string& out_dir) {
  unsigned char bytes[16];
  std::ifstream random("/dev/urandom", std::ios::binary);
  if (!random.read(reinterpret_cast<char*>(bytes), sizeof bytes)) throw std::runtime_error("cannot read /dev/urandom");
  static const char* digits = "0123456789abcdef";
  std::string token;
  for (unsigned char b : bytes) {
    token += digits[b >> 4];
    token += digits[b & 15];
  }
  write_file(out_dir + "/control_token", token + "\n", 0600);
  return token;
}

std::string read_control_token(const std::string& out_dir) {
  const std::string path = out_dir + "/control_token";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read the run's control token " + path + ": " + std::strerror(errno));
  std::string token;
  in >> token;
  return token;
}

std::string user_state_dir() {
  std::string dir;
  if (const char* xdg = std::getenv("XDG_RUNTIME_DIR"); xdg && *xdg && is_dir(xdg)) {
    dir = std::string(xdg) + "/ffsr";
  } else {
    const char* home = std::getenv("HOME");
    const passwd* pw = home ? nullptr : getpwuid(getuid());
    dir = std::string(home ? home : pw ? pw->pw_dir : "/tmp") + "/.local/state/ffsr";
  }
  make_dirs(dir + "/runs", 0700);
  return dir;
}

void remember_run(const std::string& run_id, const std::string& out_dir) {
  write_file(user_state_dir() + "/runs/" + run_id, absolute(out_dir) + "\n", 0600);
}

void set_current_run(const std::string& run_id) { write_file(user_state_dir() + "/current_run", run_id + "\n", 0600); }

std::string find_run_folder(const std::string& run) {
  if (!run.empty() && is_dir(run)) return run;
  const std::string state = user_state_dir();
  const std::string id = run.empty() ? read_line(state + "/current_run") : run;
  if (id.empty()) throw std::runtime_error("no run given: use --run RUN_ID (or start one with ffsr run)");
  const std::string folder = read_line(state + "/runs/" + id);
  if (folder.empty())
    throw std::runtime_error("run " + id + " was not started by this user here (nothing in " + state +
                             "/runs/); give its results folder: --run DIR");
  return folder;
}

}  // namespace ffsr
