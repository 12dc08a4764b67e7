add_library(ffsr_plant STATIC plant_model.cpp environment.cpp varying_inertia.cpp)
target_include_directories(ffsr_plant PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(ffsr_plant PUBLIC ffsr_common PRIVATE SimTKsimbody SimTKmath SimTKcommon)

add_executable(ffsr-plant main.cpp plant_node.cpp)
target_link_libraries(ffsr-plant PRIVATE ffsr_plant ffsr_wire)
