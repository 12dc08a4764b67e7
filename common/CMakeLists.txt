# ffsr_common: scenario loading, recording, hashing; no middleware.
file(GLOB FFSR_COMMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ffsr_common STATIC ${FFSR_COMMON_SOURCES})
target_include_directories(ffsr_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# OpenSSL's libcrypto: SHA-256 of the state logs (libssl-dev).
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
target_link_libraries(ffsr_common PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen spdlog::spdlog PRIVATE OpenSSL::Crypto)
target_include_directories(ffsr_common PRIVATE ${FFSR_GENERATED_DIR})
add_dependencies(ffsr_common ffsr_version)

# ffsr_wire: the one layer that includes dds/dds.h.
file(GLOB FFSR_WIRE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/wire/*.cpp)
add_library(ffsr_wire STATIC ${FFSR_WIRE_SOURCES})
target_include_directories(ffsr_wire PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ffsr_wire PUBLIC ffsr_common PRIVATE ffsr_idl CycloneDDS::ddsc)
target_compile_definitions(ffsr_wire PRIVATE FFSR_DEFAULT_DDS_CONFIG="${CMAKE_SOURCE_DIR}/configs/dds/localhost.xml")
