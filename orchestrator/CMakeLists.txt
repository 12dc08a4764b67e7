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

# The launcher's child processes (spawn, reap, wait): a library of its own so that the unit
# tests can start and kill children the way `ffsr run` and `ffsr sweep` do.
add_library(ffsr_process STATIC process.cpp)
target_include_directories(ffsr_process PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ffsr_process PUBLIC ffsr_common)

add_executable(ffsr launcher.cpp in_process.cpp security_keys.cpp sweep_runner.cpp)
target_include_directories(ffsr PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ffsr PRIVATE ffsr_process ffsr_orch ffsr_controllers ffsr_plant ffsr_wire)

# Live telemetry, pure observers of a running run (docs/interface.md, "Live telemetry").
add_library(ffsr_observe STATIC observer.cpp)
target_include_directories(ffsr_observe PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ffsr_observe PUBLIC ffsr_orch ffsr_wire)
# The Foxglove WebSocket bridge: websocketpp (libwebsocketpp-dev) over standalone asio (libasio-dev).
find_path(WEBSOCKETPP_INCLUDE_DIR websocketpp/server.hpp REQUIRED)
find_path(ASIO_INCLUDE_DIR asio.hpp REQUIRED)
find_package(Threads REQUIRED)
add_executable(ffsr-bridge bridge.cpp)
target_include_directories(ffsr-bridge PRIVATE ${WEBSOCKETPP_INCLUDE_DIR} ${ASIO_INCLUDE_DIR})
target_compile_definitions(ffsr-bridge PRIVATE ASIO_STANDALONE _WEBSOCKETPP_CPP11_STL_)
target_link_libraries(ffsr-bridge PRIVATE ffsr_observe Threads::Threads)
add_executable(ffsr-echo echo_main.cpp)
target_link_libraries(ffsr-echo PRIVATE ffsr_observe)
