cmake_minimum_required(VERSION 3.18)
project(lcollision VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Release builds: -O3, never -march=native (binaries must run on any x86-64).
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g -DNDEBUG")

option(LCOL_BUILD_TESTS "Build the GoogleTest suite" ON)
option(LCOL_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(LCOL_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
if(LCOL_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GMPXX REQUIRED IMPORTED_TARGET gmpxx gmp)
find_package(fcl REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

add_compile_options(-Wall -Wextra -Wno-unused-parameter)
include(GNUInstallDirs)

# --- geometry core: meshes and exact collision (no libtorch, no FCL) ---
add_library(lcol_core
  src/mesh/errors.cpp
  src/mesh/json_file.cpp
  src/mesh/input_file.cpp
  src/mesh/atomic_file.cpp
  src/mesh/output_lock.cpp
  src/mesh/share_dir.cpp
  src/mesh/io.cpp
  src/mesh/family.cpp
  src/mesh/adjacency.cpp
  src/collision/predicates.cpp
  src/collision/tri_tri.cpp
  src/collision/penetration.cpp
  src/collision/self_collision.cpp
  src/collision/clearance.cpp
  src/collision/contacts.cpp
  src/collision/region_distances.cpp
)
target_include_directories(lcol_core PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/src>
                                            $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/lcollision>)
target_link_libraries(lcol_core PUBLIC Eigen3::Eigen TBB::tbb PRIVATE PkgConfig::GMPXX)

# --- pose space: ACAP features and reconstruction (no libtorch) ---
add_library(lcol_acap src/acap/deformation.cpp src/acap/features.cpp)
target_link_libraries(lcol_acap PUBLIC lcol_core)

# --- learning (the only part that links libtorch) ---
find_package(Torch REQUIRED)
add_library(lcol_nn src/nn/affine_decoder.cpp src/nn/embedding.cpp src/nn/pose_space.cpp src/nn/embedding_eval.cpp src/nn/detector.cpp
  src/nn/cascade.cpp src/nn/fingerprint.cpp)
find_package(ZLIB REQUIRED)  # CRC-32 checks of the libtorch archives we load (src/nn/torch_util.h)
target_link_libraries(lcol_nn PUBLIC lcol_acap lcol_core TBB::tbb PRIVATE ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json ZLIB::ZLIB)

# --- stage-2 training data: labelled latent samples in HDF5 (C API; no libtorch headers) ---
enable_language(C)  # FindHDF5 probes with a C compiler
find_package(HDF5 REQUIRED COMPONENTS C)
add_library(lcol_data src/data/samples.cpp src/data/augment.cpp)
target_include_directories(lcol_data PRIVATE ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_compile_definitions(lcol_data PRIVATE ${HDF5_C_DEFINITIONS} ${HDF5_DEFINITIONS})
target_link_libraries(lcol_data PUBLIC lcol_nn lcol_core TBB::tbb PRIVATE ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json)

# --- collision response: nearest classifier-free code, certified by the exact detector ---
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt_cxx)
add_library(lcol_response src/response/resolve.cpp src/response/exact.cpp src/response/keep_detail.cpp
            src/response/sequence.cpp)
target_link_libraries(lcol_response PUBLIC lcol_nn lcol_core PRIVATE PkgConfig::NLOPT)

# --- active learning of the collision boundary (labels, detector, response rays) ---
add_library(lcol_active src/data/active.cpp)
target_link_libraries(lcol_active PUBLIC lcol_data lcol_nn lcol_core PRIVATE lcol_response nlohmann_json::nlohmann_json)

# --- reports: plots and pages (no dependencies beyond the core) ---
add_library(lcol_report src/report/plots.cpp src/report/html_report.cpp src/report/report_assets.cpp)
target_link_libraries(lcol_report PUBLIC lcol_core PRIVATE nlohmann_json::nlohmann_json)

# three.js for the HTML report's 3D views, from the npm registry at build time (the version
# pinned in src/report/web/package-lock.json; never a CDN). `lcollision report` copies it
# into each report folder. Without npm (or network) the build still succeeds and the report
# says that its 3D viewer is unavailable.
set(LCOL_THREE_PREFIX "${CMAKE_BINARY_DIR}/third_party/three")
target_compile_definitions(lcol_report PRIVATE LCOL_THREE_DIR="${LCOL_THREE_PREFIX}/node_modules/three")
find_program(LCOL_NPM npm)
if(LCOL_NPM)
  add_custom_command(
    OUTPUT ${LCOL_THREE_PREFIX}/install.stamp
    COMMAND ${CMAKE_COMMAND} -DNPM=${LCOL_NPM} -DSRC=${CMAKE_SOURCE_DIR}/src/report/web
            -DDEST=${LCOL_THREE_PREFIX} -P ${CMAKE_SOURCE_DIR}/src/report/web/install_three.cmake
    DEPENDS ${CMAKE_SOURCE_DIR}/src/report/web/package.json
            ${CMAKE_SOURCE_DIR}/src/report/web/package-lock.json
            ${CMAKE_SOURCE_DIR}/src/report/web/install_three.cmake
    COMMENT "three.js for the report (npm ci)")
  add_custom_target(lcol_three ALL DEPENDS ${LCOL_THREE_PREFIX}/install.stamp)
else()
  message(STATUS "npm not found: `lcollision report` will have no 3D viewer")
endif()

# --- FCL baselines (paper's Table 3 and the benchmarks) ---
add_library(lcol_fcl src/collision/fcl_baseline.cpp)
target_link_libraries(lcol_fcl PUBLIC lcol_core PRIVATE fcl)

# --- built-in rigged MakeHuman body (skeleton, skinning, BVH limits, sampler, decimation) ---
# No libtorch; CGAL (header-only) is used by src/body/decimate.cpp only.
find_package(CGAL REQUIRED)
add_library(lcol_body
  src/body/skeleton.cpp
  src/body/skinning.cpp
  src/body/bvh.cpp
  src/body/limits.cpp
  src/body/sampler.cpp
  src/body/decimate.cpp
  src/body/body.cpp
)
target_link_libraries(lcol_body PUBLIC lcol_core PRIVATE nlohmann_json::nlohmann_json CGAL::CGAL)
target_compile_definitions(lcol_body PRIVATE LCOL_ASSET_DIR="${CMAKE_SOURCE_DIR}/assets")

# --- command-line tool ---
# lcollision: the geometry commands (no libtorch, starts at once); it runs lcollision-learn,
# built beside it, for the learning commands.
add_executable(lcollision apps/lcollision.cpp apps/cmd_check.cpp apps/cmd_body.cpp apps/cmd_acap.cpp
               apps/cmd_report.cpp apps/cmd_demo.cpp)
target_link_libraries(lcollision PRIVATE lcol_core lcol_body lcol_acap lcol_report CLI11::CLI11
                      nlohmann_json::nlohmann_json TBB::tbb)
add_executable(lcollision-learn apps/lcollision_learn.cpp apps/cmd_embedding.cpp apps/cmd_data.cpp
               apps/cmd_detector.cpp apps/cmd_response.cpp apps/cmd_bench.cpp apps/cmd_active.cpp)
target_link_libraries(lcollision-learn PRIVATE lcol_active lcol_nn lcol_data lcol_response lcol_report lcol_fcl
                      lcol_acap lcol_core CLI11::CLI11 nlohmann_json::nlohmann_json TBB::tbb)
add_dependencies(lcollision lcollision-learn)
if(TARGET lcol_three)
  add_dependencies(lcollision lcol_three)
endif()

if(LCOL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(LCOL_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# --- install: `cmake --install build [--prefix P]` ---
# PREFIX/bin: the two programs (lcollision starts lcollision-learn beside it);
# PREFIX/share/lcollision: the MakeHuman assets and the report's three.js, which the installed
# programs find beside themselves (src/mesh/share_dir.h), so the source and build trees can go;
# PREFIX/lib, PREFIX/include/lcollision (the src/ tree's headers: #include "collision/...") and
# PREFIX/lib/cmake/lcollision: the C++ libraries for find_package(lcollision), as
# lcollision::core, ::acap, ::body, ::fcl, ::report, ::nn, ::data, ::response, ::active.
install(TARGETS lcollision lcollision-learn RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY assets/ DESTINATION ${CMAKE_INSTALL_DATADIR}/lcollision/assets)
set(LCOL_THREE_PKG "${LCOL_THREE_PREFIX}/node_modules/three")
install(FILES "${LCOL_THREE_PKG}/build/three.min.js" DESTINATION ${CMAKE_INSTALL_DATADIR}/lcollision/three/build OPTIONAL)
install(FILES "${LCOL_THREE_PKG}/examples/js/controls/OrbitControls.js"
        DESTINATION ${CMAKE_INSTALL_DATADIR}/lcollision/three/examples/js/controls OPTIONAL)
install(FILES "${LCOL_THREE_PKG}/LICENSE" DESTINATION ${CMAKE_INSTALL_DATADIR}/lcollision/three OPTIONAL)
set(LCOL_LIBRARIES core acap body fcl report nn data response active)
foreach(lib ${LCOL_LIBRARIES})
  set_target_properties(lcol_${lib} PROPERTIES EXPORT_NAME ${lib})
endforeach()
list(TRANSFORM LCOL_LIBRARIES PREPEND lcol_ OUTPUT_VARIABLE LCOL_LIBRARY_TARGETS)
install(TARGETS ${LCOL_LIBRARY_TARGETS} EXPORT lcollisionTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY src/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/lcollision FILES_MATCHING PATTERN "*.h")
install(EXPORT lcollisionTargets NAMESPACE lcollision:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/lcollision)
include(CMakePackageConfigHelpers)
write_basic_package_version_file("${CMAKE_BINARY_DIR}/lcollisionConfigVersion.cmake"
                                 COMPATIBILITY SameMinorVersion)
install(FILES cmake/lcollisionConfig.cmake "${CMAKE_BINARY_DIR}/lcollisionConfigVersion.cmake"
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/lcollision)

# --- Python bindings (pybind11, for Debian's /usr/bin/python3; see python/) ---
option(LCOL_BUILD_PYTHON "Build the Python module lcollision (needs pybind11-dev, python3-dev)" ON)
if(LCOL_BUILD_PYTHON)
  add_subdirectory(python)
endif()
