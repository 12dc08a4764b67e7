// The software version, from the header the build generates (scripts/version.cmake).
#include "ffsr/cli.hpp"
#include "ffsr_version.h"

namespace ffsr {

const char* software_version() { return FFSR_VERSION; }

}  // namespace ffsr
