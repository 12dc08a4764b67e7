file(GLOB FFSR_ORCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lib/*.cpp)
add_library(ffsr_orch STATIC ${FFSR_ORCH_SOURCES})
target_include_directories(ffsr_orch PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# zstd compresses run.mcap's chunks (libzstd-dev, which ships no CMake package).
find_path(ZSTD_INCLUDE_DIR zstd.h REQUIRED)
find_library(ZSTD_LIBRARY zstd REQUIRED)
target_include_directories(ffsr_orch PRIVATE ${ZSTD_INCLUDE_DIR})
target_link_libraries(ffsr_orch PUBLIC ffsr_common PRIVATE ${ZSTD_LIBRARY})

add_executable(ffsr-orchestrator main.cpp orchestrator_node.cpp)
target_include_directories(ffsr-orchestrator PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ffsr-orchestrator PRIVATE ffsr_orch ffsr_wire)

add_executable(ffsr launcher.cpp in_process.cpp security_keys.cpp)
target_include_directories(ffsr PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ffsr PRIVATE ffsr_orch ffsr_controllers ffsr_plant ffsr_wire)
