# libFuzzer targets for the mesh readers (a project of its own: clang, no libtorch).
#   cmake -S fuzz -B build-fuzz -G Ninja -DCMAKE_CXX_COMPILER=clang++-14 && cmake --build build-fuzz
# scripts/fuzz.sh does this and runs every target for a bounded time.
cmake_minimum_required(VERSION 3.18)
project(lcollision_fuzz LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "libFuzzer needs clang (e.g. -DCMAKE_CXX_COMPILER=clang++-14)")
endif()
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
# Assertions on (Eigen's bounds checks included): -O1 -g, no NDEBUG.
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O1 -g")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(TBB REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GMPXX REQUIRED IMPORTED_TARGET gmpxx gmp)

set(src ${CMAKE_CURRENT_SOURCE_DIR}/../src)
set(sanitize -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined
             -fno-omit-frame-pointer)

# The readers (and what a family and `check` use), instrumented for coverage.
add_library(lcol_fuzz_mesh STATIC ${src}/mesh/errors.cpp ${src}/mesh/input_file.cpp ${src}/mesh/io.cpp
            ${src}/mesh/family.cpp ${src}/mesh/adjacency.cpp)
add_library(lcol_fuzz_collision STATIC ${src}/collision/predicates.cpp
            ${src}/collision/tri_tri.cpp ${src}/collision/penetration.cpp
            ${src}/collision/self_collision.cpp)
add_library(lcol_fuzz_acap STATIC ${src}/acap/deformation.cpp ${src}/acap/features.cpp)
foreach(lib lcol_fuzz_mesh lcol_fuzz_collision lcol_fuzz_acap)
  # The libraries get coverage and sanitizers, but no libFuzzer main (fuzzer-no-link).
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link,address,undefined
                         -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_include_directories(${lib} PUBLIC ${src})
  target_link_libraries(${lib} PUBLIC Eigen3::Eigen TBB::tbb)
endforeach()
target_link_libraries(lcol_fuzz_collision PUBLIC lcol_fuzz_mesh PRIVATE PkgConfig::GMPXX)
target_link_libraries(lcol_fuzz_acap PUBLIC lcol_fuzz_mesh)

function(lcol_fuzzer name source)
  add_executable(${name} ${source})
  target_compile_options(${name} PRIVATE ${sanitize})
  target_link_options(${name} PRIVATE ${sanitize})
  target_link_libraries(${name} PRIVATE ${ARGN})
endfunction()

lcol_fuzzer(fuzz_obj fuzz_obj.cpp lcol_fuzz_mesh)
lcol_fuzzer(fuzz_off fuzz_off.cpp lcol_fuzz_mesh)
lcol_fuzzer(fuzz_ply_ascii fuzz_ply.cpp lcol_fuzz_mesh)
lcol_fuzzer(fuzz_ply_binary fuzz_ply.cpp lcol_fuzz_mesh)
lcol_fuzzer(fuzz_family fuzz_family.cpp lcol_fuzz_mesh)
lcol_fuzzer(fuzz_check fuzz_check.cpp lcol_fuzz_collision)
lcol_fuzzer(fuzz_acap fuzz_acap.cpp lcol_fuzz_acap)
