include(GoogleTest)
# Every tests/unit/test_*.cpp is one GoogleTest executable linked with every library.
file(GLOB FFSR_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/test_*.cpp)
foreach(src ${FFSR_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  # zstd too: test_results_io decompresses run.mcap's chunks.
  target_link_libraries(${name} PRIVATE ffsr_plant ffsr_controllers ffsr_orch ffsr_process ffsr_wire ffsr_common ${ZSTD_LIBRARY} GTest::gtest_main)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
endforeach()

# Every tests/integration/test_*.py runs real processes over real DDS.
find_program(PYTHON3 python3 REQUIRED)
file(GLOB FFSR_INTEGRATION_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/integration/test_*.py)
foreach(src ${FFSR_INTEGRATION_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_test(NAME integration.${name} COMMAND ${PYTHON3} ${src} --bin ${CMAKE_BINARY_DIR}/bin
           WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
  set_tests_properties(integration.${name} PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
endforeach()
# A cold container test makes a Debian base with debootstrap and builds the image: minutes.
if(TEST integration.test_containers)
  set_tests_properties(integration.test_containers PROPERTIES TIMEOUT 1500)
endif()

# An attacker the integration tests use, built from the IDL alone: the idlc types and ddsc, none
# of the project's own code.
add_executable(ffsr-rogue tools/ffsr_rogue.cpp)
target_link_libraries(ffsr-rogue PRIVATE ffsr_idl CycloneDDS::ddsc)

# The cost of one write of the step traffic with no reader (scripts/benchmark.py).
add_executable(ffsr-wire-bench tools/ffsr_wire_bench.cpp)
target_link_libraries(ffsr-wire-bench PRIVATE ffsr_plant ffsr_controllers ffsr_common ffsr_wire)

# A telemetry client built against another DDS vendor (Fast DDS, types from fastddsgen): the
# interoperability test. scripts/setup.sh installs both; without them the test fails loudly.
find_package(fastrtps QUIET)
find_program(FASTDDSGEN fastddsgen)
if(fastrtps_FOUND AND FASTDDSGEN)
  set(FASTDDS_GEN ${CMAKE_CURRENT_BINARY_DIR}/fastdds_gen)
  add_custom_command(
    OUTPUT ${FASTDDS_GEN}/ffsr.cxx ${FASTDDS_GEN}/ffsrPubSubTypes.cxx
    COMMAND ${CMAKE_COMMAND} -E make_directory ${FASTDDS_GEN}
    COMMAND ${FASTDDSGEN} -cs -replace -d ${FASTDDS_GEN} ${CMAKE_SOURCE_DIR}/idl/ffsr.idl
    DEPENDS ${CMAKE_SOURCE_DIR}/idl/ffsr.idl
    COMMENT "fastddsgen idl/ffsr.idl")
  add_executable(ffsr-fastdds-listener interop/fastdds_state_listener.cpp ${FASTDDS_GEN}/ffsr.cxx
                                       ${FASTDDS_GEN}/ffsrPubSubTypes.cxx)
  target_include_directories(ffsr-fastdds-listener PRIVATE ${FASTDDS_GEN})
  target_link_libraries(ffsr-fastdds-listener PRIVATE fastrtps fastcdr)
  target_compile_options(ffsr-fastdds-listener PRIVATE -w)
endif()

# The set-up: every executable of scripts/tools.txt is there after `setup.sh --tests`, and the
# README's run command passes on a bare Debian 12 (a clean clone of HEAD in a container made
# by debootstrap; minutes: it installs the run's packages and builds the project there).
add_test(NAME setup.check_tools COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/check_tools.sh test)
add_test(NAME setup.fresh_machine COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/fresh_machine_check.sh
         --out ${CMAKE_BINARY_DIR}/fresh_machine WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(setup.fresh_machine PROPERTIES TIMEOUT 1800 RUN_SERIAL TRUE)

# The benchmark's smoke check: scripts/benchmark.py --quick runs every row's kind once (its
# numbers are not checked: the machine is shared) and fails if a run does not complete or the
# replayed, in-process and shadow runs do not give the same state log. About a minute.
add_test(NAME bench.benchmark_quick COMMAND ${PYTHON3} ${CMAKE_SOURCE_DIR}/scripts/benchmark.py --quick --bin ${CMAKE_BINARY_DIR}/bin
         --out ${CMAKE_BINARY_DIR}/benchmark_quick.md WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(bench.benchmark_quick PROPERTIES TIMEOUT 600 RUN_SERIAL TRUE)
