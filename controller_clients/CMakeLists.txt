# ffsr_controllers: pure control laws and the controllers' own robot model (no I/O).
file(GLOB FFSR_CONTROLLER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lib/*.cpp)
add_library(ffsr_controllers STATIC ${FFSR_CONTROLLER_SOURCES})
target_include_directories(ffsr_controllers PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ffsr_controllers PUBLIC ffsr_common Eigen3::Eigen)

add_executable(ffsr-controller main.cpp)
target_link_libraries(ffsr-controller PRIVATE ffsr_controllers ffsr_wire)
