# Benchmarks (never run as tests).  bvh_scaling: BVH build and per-ray cost
# against scene size (issue 3).
find_package(ZLIB REQUIRED)
add_executable(bvh_scaling ${CMAKE_CURRENT_SOURCE_DIR}/bvh_scaling.c)
target_link_libraries(bvh_scaling PRIVATE isect_static ZLIB::ZLIB m)
target_compile_definitions(bvh_scaling PRIVATE _GNU_SOURCE)
set_target_properties(bvh_scaling PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# width_compare: 4-wide (SSE) against 8-wide (AVX) nodes on the same binary
# tree, leaves and leaf test (issue 5's width question).  Needs AVX2 to run.
add_executable(width_compare ${CMAKE_CURRENT_SOURCE_DIR}/width_compare.c
               ${PROJECT_SOURCE_DIR}/tools/mesh.c ${PROJECT_SOURCE_DIR}/tools/obj_load.c
               ${PROJECT_SOURCE_DIR}/tools/ply_load.c)
target_include_directories(width_compare PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tools)
target_link_libraries(width_compare PRIVATE isect_static ZLIB::ZLIB m)
target_compile_definitions(width_compare PRIVATE _GNU_SOURCE)
target_compile_options(width_compare PRIVATE -mavx2)
set_target_properties(width_compare PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# memops_probe: each CPU's load/store speed against its arithmetic latency
# (the shared VMs' slower state, BENCHMARKS.md "Per-ray overhead").
add_executable(memops_probe ${CMAKE_CURRENT_SOURCE_DIR}/memops_probe.c)
set_target_properties(memops_probe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# tree_hash: a hash of the committed wide tree per quality and thread count
# (builder changes that must keep the trees are checked with it).
add_executable(tree_hash ${CMAKE_CURRENT_SOURCE_DIR}/tree_hash.c
               ${PROJECT_SOURCE_DIR}/tools/mesh.c ${PROJECT_SOURCE_DIR}/tools/obj_load.c
               ${PROJECT_SOURCE_DIR}/tools/ply_load.c)
target_include_directories(tree_hash PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tools)
target_link_libraries(tree_hash PRIVATE isect_static ZLIB::ZLIB m)
target_compile_definitions(tree_hash PRIVATE _GNU_SOURCE)
set_target_properties(tree_hash PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
