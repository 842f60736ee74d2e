# Benchmarks (never run as tests).  bvh_scaling: BVH build and per-ray cost
# against scene size (issue 3).
find_package(ZLIB REQUIRED)
add_executable(bvh_scaling ${CMAKE_CURRENT_SOURCE_DIR}/bvh_scaling.c)
target_link_libraries(bvh_scaling PRIVATE isect_static ZLIB::ZLIB m)
target_compile_definitions(bvh_scaling PRIVATE _GNU_SOURCE)
set_target_properties(bvh_scaling PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
