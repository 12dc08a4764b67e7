// DDS Security for the participants of this process: Cyclone's own plugins (shipped with
// Debian's libddsc), configured through the participant QoS properties of the DDS Security
// specification, with the files `ffsr keys init` makes (orchestrator/lib/security_keys.cpp).
#include <limits.h>
#include <stdlib.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "ffsr/wire.hpp"
#include "security_qos.hpp"

namespace ffsr::wire {
namespace {

struct Security {
  std::string dir, identity;
  SecurityFiles files;
};
Security g_security;  // set once by a process's main, before its Domain

std::string absolute_dir(const std::string& dir) {
  char real[PATH_MAX];
  if (!realpath(dir.c_str(), real))
    throw std::runtime_error("--secure " + dir + ": " + std::strerror(errno) + " (make the keys with `ffsr keys init " + dir +
                             " --scenario SCENARIO`)");
  return real;
}

}  // namespace

SecurityFiles security_files(const std::string& keys_dir, const std::string& identity) {
  const std::string id = keys_dir + "/identities/" + identity;
  return SecurityFiles{keys_dir + "/ca.pem",         id + ".pem", id + ".key", keys_dir + "/governance.p7s",
                       keys_dir + "/ca.pem", keys_dir + "/permissions.p7s"};
}

void use_security(const std::string& keys_dir, const std::string& identity) {
  const std::string dir = absolute_dir(keys_dir);
  const SecurityFiles files = security_files(dir, identity);
  for (const std::string* f : {&files.identity_ca, &files.identity_certificate, &files.private_key, &files.governance,
                               &files.permissions})
    if (access(f->c_str(), R_OK) != 0)
      throw std::runtime_error("--secure " + keys_dir + ": " + *f + ": " + std::strerror(errno) +
                               (errno == ENOENT ? " (no identity \"" + identity + "\" here: make the keys with `ffsr keys init " +
                                                      keys_dir + " --scenario SCENARIO` for this scenario)"
                                                : std::string()));
  g_security = Security{dir, identity, files};
}

const std::string& security_dir() { return g_security.dir; }

std::string security_identity_description() {
  return g_security.dir.empty() ? std::string() : "identity " + g_security.identity + " with the keys of " + g_security.dir;
}

bool set_security_qos(dds_qos_t* qos) {
  if (g_security.dir.empty()) return false;
  const SecurityFiles& f = g_security.files;
  const std::pair<const char*, std::string> props[] = {
      {"dds.sec.auth.library.path", "dds_security_auth"},
      {"dds.sec.auth.library.init", "init_authentication"},
      {"dds.sec.auth.library.finalize", "finalize_authentication"},
      {"dds.sec.crypto.library.path", "dds_security_crypto"},
      {"dds.sec.crypto.library.init", "init_crypto"},
      {"dds.sec.crypto.library.finalize", "finalize_crypto"},
      {"dds.sec.access.library.path", "dds_security_ac"},
      {"dds.sec.access.library.init", "init_access_control"},
      {"dds.sec.access.library.finalize", "finalize_access_control"},
      {"dds.sec.auth.identity_ca", "file:" + f.identity_ca},
      {"dds.sec.auth.identity_certificate", "file:" + f.identity_certificate},
      {"dds.sec.auth.private_key", "file:" + f.private_key},
      {"dds.sec.access.governance", "file:" + f.governance},
      {"dds.sec.access.permissions_ca", "file:" + f.permissions_ca},
      {"dds.sec.access.permissions", "file:" + f.permissions},
  };
  for (const auto& [name, value] : props) dds_qset_prop(qos, name, value.c_str());
  return true;
}

}  // namespace ffsr::wire
