// Inside the wire layer only: the DDS Security properties of use_security() on a participant QoS.
#pragma once

#include <dds/dds.h>

#include <string>

namespace ffsr::wire {

/// Sets the security plugins and the identity's files on `qos`; false (nothing set) for a plain run.
bool set_security_qos(dds_qos_t* qos);
/// "identity X with the files of DIR", for messages ("" for a plain run).
std::string security_identity_description();

}  // namespace ffsr::wire
