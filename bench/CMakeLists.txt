find_package(benchmark REQUIRED)
set(LCOL_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Folder with scape/ and vlasic-samba/")

# Exact self-collision: ours against FCL as the paper used it and FCL's self-traversal.
add_executable(bench_self_collision bench_self_collision.cpp)
target_link_libraries(bench_self_collision PRIVATE lcol_core lcol_fcl benchmark::benchmark)
target_compile_definitions(bench_self_collision PRIVATE LCOL_SHARED_DATA="${LCOL_SHARED_DATA}")

# ACAP reconstruction: factorisation and per-pose decode.
add_executable(bench_acap bench_acap.cpp)
target_link_libraries(bench_acap PRIVATE lcol_acap benchmark::benchmark)
target_compile_definitions(bench_acap PRIVATE LCOL_SHARED_DATA="${LCOL_SHARED_DATA}")
