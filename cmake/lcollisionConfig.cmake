# find_package(lcollision): the installed C++ libraries as lcollision::core (meshes, exact
# self-collision; no libtorch), ::acap, ::body, ::fcl, ::report, and the learning parts
# ::nn, ::data, ::response, ::active (libtorch). The libraries are static, so their own
# dependencies are found here too (the same Debian packages the build used).
include(CMakeFindDependencyMacro)
find_dependency(Eigen3 3.3 NO_MODULE)
find_dependency(TBB)
find_dependency(PkgConfig)
pkg_check_modules(GMPXX REQUIRED IMPORTED_TARGET gmpxx gmp)
pkg_check_modules(NLOPT REQUIRED IMPORTED_TARGET nlopt_cxx)
find_dependency(fcl)
find_dependency(nlohmann_json 3)
find_dependency(ZLIB)
find_dependency(CGAL)
find_dependency(Torch)
include("${CMAKE_CURRENT_LIST_DIR}/lcollisionTargets.cmake")
