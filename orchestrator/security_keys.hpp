// `ffsr keys init DIR --scenario S`: the DDS Security files of one scenario's participants
// (docs/deployment.md, "Security"), made with the openssl command line.
#pragma once

#include <string>
#include <vector>

#include "ffsr/scenario.hpp"

namespace ffsr {

/// What one identity may write and read (topic names of docs/interface.md).
struct TopicGrant {
  std::string identity;
  std::vector<std::string> publish, subscribe;
};

/// The identities of a run of `scenario`, and their rights: plant, orchestrator, each
/// controller, the launcher's status reader (`launcher`), `ffsr ctl` (`ctl`), and a read-only
/// `observer` for telemetry tools.
std::vector<TopicGrant> security_grants(const Scenario& scenario);

/// Makes in `dir` (new or empty of keys): a CA (EC P-256), a certificate and key per identity
/// (keys mode 0600), and governance and permissions documents signed by the CA. Throws
/// std::runtime_error naming the openssl step that failed, or the file it will not overwrite.
void make_security_keys(const std::string& dir, const Scenario& scenario);

}  // namespace ffsr
