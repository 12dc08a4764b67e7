// DDS Security for the participants of this process: Cyclone's own plugins (shipped with
// Debian's libddsc), configured through the participant QoS properties of the DDS Security
// specification, with the files `ffsr keys init` makes (orchestrator/lib/security_keys.cpp).
#include <limits.h>
#include <stdlib.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>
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

/// The DER bytes of the first PEM block of `path` whose label ends with `label` (e.g.
/// "CERTIFICATE", "PRIVATE KEY"); "" if there is none.
std::string pem_der(const std::string& path, const std::string& label) {
  std::ifstream in(path);
  std::string line, b64;
  bool inside = false;
  while (std::getline(in, line)) {
    if (!inside && line.rfind("-----BEGIN ", 0) == 0 && line.find(label + "-----") != std::string::npos) inside = true;
    else if (inside && line.rfind("-----END ", 0) == 0) break;
    else if (inside) b64 += line;
  }
  static const std::string digits = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string der;
  unsigned bits = 0, value = 0;
  for (char c : b64) {
    const size_t d = digits.find(c);
    if (d == std::string::npos) continue;  // '=' padding, '\r'
    value = (value << 6) | static_cast<unsigned>(d);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      der += static_cast<char>((value >> bits) & 0xff);
    }
  }
  return der;
}

/// The uncompressed P-256 public point in DER: the BIT STRING 03 42 00 04 X Y that both a
/// certificate's subject public key and an EC private key (which carries its public key) hold.
std::string p256_point(const std::string& der) {
  const std::string head("\x03\x42\x00\x04", 4);
  const size_t at = der.find(head);
  return at == std::string::npos || at + 3 + 65 > der.size() ? std::string() : der.substr(at + 3, 65);
}

/// A certificate and key that are not a pair only fail at the first handshake, in silence
/// (every peer then never matches): say so at once, naming both files.
void check_key_pair(const std::string& keys_dir, const SecurityFiles& f) {
  const std::string cert = pem_der(f.identity_certificate, "CERTIFICATE"), key = pem_der(f.private_key, "PRIVATE KEY");
  if (cert.empty()) throw std::runtime_error("--secure " + keys_dir + ": " + f.identity_certificate + ": not a PEM certificate");
  if (key.empty()) throw std::runtime_error("--secure " + keys_dir + ": " + f.private_key + ": not a PEM private key");
  const std::string cert_point = p256_point(cert), key_point = p256_point(key);
  if (!cert_point.empty() && !key_point.empty() && cert_point != key_point)
    throw std::runtime_error("--secure " + keys_dir + ": " + f.private_key + " is not the key of " + f.identity_certificate);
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
  check_key_pair(keys_dir, files);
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
