// A run's DDS participant, as its scenario's `runtime` section sets it up: the domain, the
// liveliness lease and who it discovers. The plant, the orchestrator and every controller join
// a run this one way (the launcher, whose participant is a std::optional, passes the same four).
#pragma once

#include <string>

#include "ffsr/scenario.hpp"
#include "ffsr/wire.hpp"

namespace ffsr {

/// The participant `participant_id` of run `run_id` (C++17: returned in place, never moved).
inline wire::Domain run_domain(const RuntimeSpec& runtime, const std::string& run_id, const std::string& participant_id) {
  return wire::Domain(runtime.domain_id, run_id, participant_id, runtime.liveliness_lease_s,
                      wire::discovery_from_name(runtime.discovery));
}

}  // namespace ffsr
