# idlc emits C with the type descriptors as INTERFACE sources: wrap them once in a
# static library so that no two consumers compile their own copy.
idlc_generate(TARGET ffsr_idl_gen FILES ${CMAKE_CURRENT_SOURCE_DIR}/ffsr.idl WARNINGS no-implicit-extensibility)
add_library(ffsr_idl STATIC ${CMAKE_CURRENT_SOURCE_DIR}/idl_anchor.c)
target_link_libraries(ffsr_idl PRIVATE ffsr_idl_gen PUBLIC CycloneDDS::ddsc)
target_include_directories(ffsr_idl PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
set_target_properties(ffsr_idl PROPERTIES POSITION_INDEPENDENT_CODE ON)

# The IDL text itself, for run.mcap's omgidl schema (ffsr::wire::idl_text()): ffsr_idl_text.h
# holds it as a raw string literal, remade whenever ffsr.idl changes.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/ffsr.idl)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/ffsr.idl FFSR_IDL_TEXT)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/ffsr_idl_text.h
     CONTENT "// Generated from idl/ffsr.idl by idl/CMakeLists.txt.\n#pragma once\nstatic const char kFfsrIdlText[] = R\"ffsr_idl(@FFSR_IDL_TEXT@)ffsr_idl\";\n"
     @ONLY)
