find_package(GTest REQUIRED)
include(GoogleTest)
# CGAL's exact kernel is the independent reference of the collision tests (tests only).
find_package(CGAL REQUIRED)

# Real data lives beside the project (never copied into it).
set(LCOL_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Folder with scape/ and vlasic-samba/")
set(LCOL_TEST_DATA "${CMAKE_CURRENT_SOURCE_DIR}/data")

# One test executable per pipeline stage (tests/<stage>/*.cpp).
function(lcol_stage_tests stage)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${stage}/*.cpp)
  if(NOT srcs)
    return()
  endif()
  add_executable(test_${stage} ${srcs})
  target_link_libraries(test_${stage} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_compile_definitions(test_${stage} PRIVATE
    LCOL_SHARED_DATA="${LCOL_SHARED_DATA}" LCOL_TEST_DATA="${LCOL_TEST_DATA}")
  gtest_discover_tests(test_${stage} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${stage})
endfunction()

lcol_stage_tests(mesh lcol_core)
lcol_stage_tests(report lcol_report lcol_core)
if(TARGET test_report)  # also runs `report` through the CLI and opens the page in headless Chromium
  find_package(ZLIB REQUIRED)  # decodes the screenshot PNG
  target_compile_definitions(test_report PRIVATE LCOL_CLI="$<TARGET_FILE:lcollision>"
                             LCOL_TEST_OUT="${CMAKE_CURRENT_BINARY_DIR}")
  target_link_libraries(test_report PRIVATE nlohmann_json::nlohmann_json ZLIB::ZLIB)
  add_dependencies(test_report lcollision)
endif()
lcol_stage_tests(acap lcol_acap lcol_core)
lcol_stage_tests(nn lcol_nn lcol_acap lcol_core)
lcol_stage_tests(detector lcol_nn lcol_core)
lcol_stage_tests(collision lcol_core lcol_fcl CGAL::CGAL)
lcol_stage_tests(body lcol_body lcol_core)
lcol_stage_tests(dataset lcol_data lcol_nn lcol_acap lcol_core)
if(TARGET test_dataset)  # also runs augment/merge/decode through the CLI
  target_compile_definitions(test_dataset PRIVATE LCOL_CLI="$<TARGET_FILE:lcollision>")
  target_link_libraries(test_dataset PRIVATE lcol_active)  # active learning (test_active.cpp)
  # Damaged contact attributes and datasets are written with the HDF5 C API (test_samples.cpp).
  target_include_directories(test_dataset PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
  target_compile_definitions(test_dataset PRIVATE ${HDF5_C_DEFINITIONS} ${HDF5_DEFINITIONS})
  target_link_libraries(test_dataset PRIVATE ${HDF5_C_LIBRARIES})
  add_dependencies(test_dataset lcollision)
endif()

lcol_stage_tests(response lcol_response lcol_nn lcol_core)
if(TARGET test_response)  # also runs `resolve` through the CLI
  target_compile_definitions(test_response PRIVATE LCOL_CLI="$<TARGET_FILE:lcollision>")
  target_link_libraries(test_response PRIVATE nlohmann_json::nlohmann_json)
  add_dependencies(test_response lcollision)
endif()

# The command-line tool as a user runs it.
add_executable(test_apps apps/test_cli_check.cpp apps/test_cli_malformed.cpp apps/test_cli_threads.cpp)
target_link_libraries(test_apps PRIVATE nlohmann_json::nlohmann_json CLI11::CLI11 GTest::gtest GTest::gtest_main)
target_include_directories(test_apps PRIVATE ${PROJECT_SOURCE_DIR}/apps ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(test_apps PRIVATE LCOL_CLI="$<TARGET_FILE:lcollision>"
  LCOL_SHARED_DATA="${LCOL_SHARED_DATA}" LCOL_TEST_DATA="${LCOL_TEST_DATA}")
add_dependencies(test_apps lcollision)
gtest_discover_tests(test_apps DISCOVERY_TIMEOUT 60 PROPERTIES LABELS apps)

# The main job end to end: `lcollision demo --quick` on the built-in body (a few minutes),
# its outputs, resuming, and refusing other settings in the same folder.
add_test(NAME demo.quick
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/demo_quick.sh $<TARGET_FILE:lcollision>
                 ${CMAKE_CURRENT_BINARY_DIR}/demo_quick)
set_tests_properties(demo.quick PROPERTIES LABELS demo TIMEOUT 1500)
# The same stages on a family given as a folder (`demo --family`; about 15 s).
add_test(NAME demo.family
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/apps/demo_family.sh $<TARGET_FILE:lcollision>
                 ${CMAKE_CURRENT_BINARY_DIR}/demo_family)
set_tests_properties(demo.family PROPERTIES LABELS demo TIMEOUT 900)

# `cmake --install` into a temporary prefix, used without the source and build trees
# (tests/install/run.sh; about 30 s: the copy and a small project built against it).
add_test(NAME install.prefix
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install/run.sh ${CMAKE_BINARY_DIR}
                 ${CMAKE_CURRENT_BINARY_DIR}/install_prefix)
set_tests_properties(install.prefix PROPERTIES LABELS install TIMEOUT 600)
