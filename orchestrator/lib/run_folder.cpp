#include "ffsr/run_folder.hpp"
#include "ffsr/cli.hpp"
#include "ffsr/wire.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <ftw.h>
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
#include <vector>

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
  const char* env = std::getenv("CYCLONEDDS_URI");
  const std::string uri = env ? env : "";
  // The scenario as given (a relative path names it in the project; of an absolute one only its
  // name is kept); the copy beside run.json is what was run.
  const std::string scenario = !scenario_path.empty() && scenario_path[0] == '/' ? scenario_path.substr(scenario_path.rfind('/') + 1)
                                                                                 : scenario_path;
  nlohmann::json run = {{"run_id", run_id},        {"domain_id", domain_id}, {"version", software_version()},
                        {"scenario", scenario},     {"scenario_copy", "scenario.json"},
                        {"secure", secure_dir},    {"discovery", discovery}};
  if (uri.rfind("file://", 0) == 0 && uri.find(',') == std::string::npos && access(uri.substr(7).c_str(), R_OK) == 0) {
    copy_file(uri.substr(7), out_dir + "/dds.xml");
    run["dds_config"] = "dds.xml";
  } else if (!uri.empty() && uri.find('<') != std::string::npos && uri.find_first_not_of(" \t\n") == uri.find('<')) {
    write_file(out_dir + "/dds.xml", uri + "\n", 0644);  // inline XML
    run["dds_config"] = "dds.xml";
  } else {
    run["cyclonedds_uri"] = uri;
  }
  if (discovery == "run") run["discovery_tag"] = wire::discovery_tag(run_id);  // what a tool of this run sets
  write_file(out_dir + "/run.json", run.dump(2) + "\n", 0644);
}

std::string run_dds_uri(const std::string& folder, const nlohmann::json& run) {
  const std::string config = run.value("dds_config", "");
  if (!config.empty() && access((folder + "/" + config).c_str(), R_OK) == 0) return "file://" + absolute(folder + "/" + config);
  const std::string uri = run.value("cyclonedds_uri", "");
  return uri.empty() ? "file://" + wire::default_dds_config_path() : uri;
}

bool folder_is_empty(const std::string& path) {
  DIR* d = opendir(path.c_str());
  if (!d) return errno == ENOENT;
  bool empty = true;
  while (dirent* e = readdir(d))
    if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0) {
      empty = false;
      break;
    }
  closedir(d);
  return empty;
}

void clear_folder(const std::string& path) {
  auto remove_one = [](const char* p, const struct stat*, int, struct FTW*) -> int { return ::remove(p); };
  DIR* d = opendir(path.c_str());
  if (!d) throw std::runtime_error("cannot open " + path + ": " + std::strerror(errno));
  std::vector<std::string> entries;
  while (dirent* e = readdir(d))
    if (std::strcmp(e->d_name, ".") != 0 && std::strcmp(e->d_name, "..") != 0) entries.push_back(path + "/" + e->d_name);
  closedir(d);
  for (const std::string& e : entries)
    if (nftw(e.c_str(), remove_one, 16, FTW_DEPTH | FTW_PHYS) != 0) throw std::runtime_error("cannot remove " + e + ": " + std::strerror(errno));
}

void copy_file(const std::string& from, const std::string& to) {
  std::ifstream in(from, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + from + ": " + std::strerror(errno));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  write_file(to, text, 0644);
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
