# A project outside lcollision's tree that uses an installed lcollision (tests/install/run.sh):
# find_package finds every library target, and a program links the geometry core.
cmake_minimum_required(VERSION 3.18)
project(lcollision_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(lcollision 0.1 REQUIRED)
foreach(lib core acap body fcl report nn data response active)
  if(NOT TARGET lcollision::${lib})
    message(FATAL_ERROR "find_package(lcollision) defines no lcollision::${lib}")
  endif()
endforeach()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE lcollision::core)
