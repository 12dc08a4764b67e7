# Writes OUT (a C++ header defining FFSR_VERSION) from `git describe --always --dirty` of SRC,
# and rewrites it only when the version changed, so that a build recompiles one file per commit.
# Run at every build by the ffsr_version target (CMakeLists.txt).
# A build without .git (the container image) takes the version from $FFSR_VERSION.
execute_process(COMMAND git -C "${SRC}" describe --always --dirty --tags
                OUTPUT_VARIABLE version OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE failed)
if(failed OR version STREQUAL "")
  set(version "$ENV{FFSR_VERSION}")
endif()
if(version STREQUAL "")
  set(version "unknown")
endif()
set(text "#pragma once\n#define FFSR_VERSION \"${version}\"\n")
if(EXISTS "${OUT}")
  file(READ "${OUT}" old)
endif()
if(NOT old STREQUAL text)
  file(WRITE "${OUT}" "${text}")
endif()
