#include "security_keys.hpp"

#include <sys/stat.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "ffsr/protocol.hpp"
#include "ffsr/run_folder.hpp"
#include "ffsr/wire.hpp"

namespace ffsr {
namespace {

using namespace wire;

// A permissions subject_name must match the certificate's subject, written without spaces
// (Cyclone 0.10.2 rejects "C=NL, O=..." as invalid: ../shared/design/toolchain.md).
std::string subject_of(const std::string& identity) { return "C=NL,O=ffsr,CN=" + identity; }
std::string openssl_subject(const std::string& identity) { return "/C=NL/O=ffsr/CN=" + identity; }

/// Runs `openssl ARGS` (stdin /dev/null, output to `log`); throws with its last line if it fails.
void openssl(const std::vector<std::string>& args, const std::string& log, const std::string& step) {
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    umask(077);  // every file openssl writes (the keys among them) is the user's alone
    const int in = open("/dev/null", O_RDONLY), out = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0600);
    if (in >= 0) dup2(in, 0);
    if (out >= 0) {
      dup2(out, 1);
      dup2(out, 2);
    }
    std::vector<char*> argv{const_cast<char*>("openssl")};
    for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
    argv.push_back(nullptr);
    execvp("openssl", argv.data());
    std::fprintf(stderr, "exec openssl: %s\n", std::strerror(errno));
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return;
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  throw std::runtime_error("keys init: openssl failed to " + step + ": " +
                           (WIFEXITED(status) && WEXITSTATUS(status) == 127 ? "openssl is not installed (apt-get install openssl)"
                                                                            : last) +
                           " (" + log + ")");
}

std::string iso_utc(std::time_t t) {
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%S", std::gmtime(&t));
  return buf;
}

std::string topics_xml(const std::vector<std::string>& topics, const char* indent) {
  std::string x;
  for (const auto& t : topics) x += std::string(indent) + "<topic>" + t + "</topic>\n";
  return x;
}

// Authentication for every participant, and encryption of discovery, liveliness, every RTPS
// message and every topic's data; every topic under read and write access control.
std::string governance_xml(int domain_id) {
  const std::string d = std::to_string(domain_id);
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
         "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\"\n"
         "     xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd\">\n"
         "  <domain_access_rules>\n"
         "    <domain_rule>\n"
         "      <domains><id>" + d + "</id></domains>\n"
         "      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>\n"
         "      <enable_join_access_control>true</enable_join_access_control>\n"
         "      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>\n"
         "      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>\n"
         "      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>\n"
         "      <topic_access_rules>\n"
         "        <topic_rule>\n"
         "          <topic_expression>*</topic_expression>\n"
         "          <enable_discovery_protection>true</enable_discovery_protection>\n"
         "          <enable_liveliness_protection>true</enable_liveliness_protection>\n"
         "          <enable_read_access_control>true</enable_read_access_control>\n"
         "          <enable_write_access_control>true</enable_write_access_control>\n"
         "          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>\n"
         "          <data_protection_kind>ENCRYPT</data_protection_kind>\n"
         "        </topic_rule>\n"
         "      </topic_access_rules>\n"
         "    </domain_rule>\n"
         "  </domain_access_rules>\n"
         "</dds>\n";
}

// One grant per identity: it may publish and subscribe only its own topics, in any partition
// (a rule without partitions would cover only the default one, and each run has its own).
std::string permissions_xml(const std::vector<TopicGrant>& grants, int domain_id) {
  const std::time_t now = std::time(nullptr);
  const std::string from = iso_utc(now - 24 * 3600), to = iso_utc(now + 10L * 365 * 24 * 3600);
  std::string x =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<dds xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\"\n"
      "     xsi:noNamespaceSchemaLocation=\"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd\">\n"
      "  <permissions>\n";
  for (const auto& g : grants) {
    x += "    <grant name=\"" + g.identity + "\">\n"
         "      <subject_name>" + subject_of(g.identity) + "</subject_name>\n"
         "      <validity><not_before>" + from + "</not_before><not_after>" + to + "</not_after></validity>\n"
         "      <allow_rule>\n"
         "        <domains><id>" + std::to_string(domain_id) + "</id></domains>\n";
    if (!g.publish.empty())
      x += "        <publish>\n          <topics>\n" + topics_xml(g.publish, "            ") +
           "          </topics>\n          <partitions><partition>*</partition></partitions>\n        </publish>\n";
    if (!g.subscribe.empty())
      x += "        <subscribe>\n          <topics>\n" + topics_xml(g.subscribe, "            ") +
           "          </topics>\n          <partitions><partition>*</partition></partitions>\n        </subscribe>\n";
    x += "      </allow_rule>\n"
         "      <default>DENY</default>\n"
         "    </grant>\n";
  }
  return x + "  </permissions>\n</dds>\n";
}

}  // namespace

std::vector<TopicGrant> security_grants(const Scenario& scenario) {
  const std::string state = topic_name<StateMsg>(), command = topic_name<CommandMsg>(), grant = topic_name<GrantMsg>(),
                    announce = topic_name<AnnouncementMsg>(), event = topic_name<EventMsg>(),
                    control = topic_name<ControlRequestMsg>(), reply = topic_name<ControlReplyMsg>(),
                    status = topic_name<RunStatusMsg>();
  // What each process's Writers and Readers are (plant_node.hpp, orchestrator_node.hpp,
  // controller_clients/main.cpp, launcher.cpp, whose ChildNotices write ControlRequests). The orchestrator also reads Grant and RunStatus
  // to hear a second orchestrator of its run id.
  std::vector<TopicGrant> g = {
      {kPlantId, {state, announce, event}, {grant, command, status}},
      {kOrchestratorId, {grant, event, status, reply}, {state, command, announce, control, event, grant, status}},
  };
  for (const auto& c : scenario.controllers) g.push_back({c.id, {command, announce}, {state, status}});
  g.push_back({"launcher", {control}, {announce, status, reply}});  // its notices of children that died or stopped
  g.push_back({"ctl", {control}, {reply}});
  // Everything a telemetry tool may want, never ControlRequest: it carries the run's token.
  g.push_back({"observer", {}, {state, command, grant, announce, event, status, reply}});
  return g;
}

void make_security_keys(const std::string& dir, const Scenario& scenario) {
  if (access((dir + "/ca.pem").c_str(), F_OK) == 0)
    throw std::runtime_error("keys init: " + dir + "/ca.pem exists: not replacing that CA (pick a new folder, or remove it)");
  make_dirs(dir + "/identities", 0700);
  chmod(dir.c_str(), 0700);
  const std::string log = dir + "/openssl.log";
  const std::string ca_key = dir + "/ca.key", ca = dir + "/ca.pem";
  const auto ec_key = [&](const std::string& path, const std::string& who) {
    openssl({"ecparam", "-name", "prime256v1", "-genkey", "-noout", "-out", path}, log, "make the EC P-256 key of " + who);
    chmod(path.c_str(), 0600);
  };
  ec_key(ca_key, "the CA");
  openssl({"req", "-new", "-x509", "-sha256", "-days", "3650", "-key", ca_key, "-out", ca, "-subj", openssl_subject("ffsr_ca")},
          log, "make the CA certificate");
  chmod(ca.c_str(), 0644);
  const std::vector<TopicGrant> grants = security_grants(scenario);
  long serial = 1;
  for (const auto& g : grants) {
    const SecurityFiles f = security_files(dir, g.identity);
    const std::string csr = dir + "/identities/" + g.identity + ".csr";
    ec_key(f.private_key, g.identity);
    openssl({"req", "-new", "-sha256", "-key", f.private_key, "-out", csr, "-subj", openssl_subject(g.identity)}, log,
            "make the certificate request of " + g.identity);
    openssl({"x509", "-req", "-sha256", "-days", "3650", "-in", csr, "-CA", ca, "-CAkey", ca_key, "-set_serial",
             std::to_string(++serial), "-out", f.identity_certificate},
            log, "sign the certificate of " + g.identity);
    unlink(csr.c_str());
    chmod(f.identity_certificate.c_str(), 0644);
  }
  const SecurityFiles f = security_files(dir, kPlantId);
  const auto sign = [&](const std::string& xml_path, const std::string& text, const std::string& p7s) {
    write_file(xml_path, text, 0644);
    openssl({"smime", "-sign", "-text", "-in", xml_path, "-out", p7s, "-signer", ca, "-inkey", ca_key}, log, "sign " + xml_path);
    chmod(p7s.c_str(), 0644);
  };
  sign(dir + "/governance.xml", governance_xml(scenario.runtime.domain_id), f.governance);
  sign(dir + "/permissions.xml", permissions_xml(grants, scenario.runtime.domain_id), f.permissions);
  unlink(log.c_str());  // nothing went wrong
}

}  // namespace ffsr
