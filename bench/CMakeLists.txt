# Benchmarks (never run as tests).
find_package(ZLIB REQUIRED)
# a bench program NAME.c that reads meshes with the tool's loaders and sees
# the library's internal headers
function(isect_mesh_tool name)
  add_executable(${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.c
                 ${PROJECT_SOURCE_DIR}/tools/mesh.c ${PROJECT_SOURCE_DIR}/tools/obj_load.c
                 ${PROJECT_SOURCE_DIR}/tools/ply_load.c)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/tools)
  target_link_libraries(${name} PRIVATE isect_static ZLIB::ZLIB m)
  target_compile_definitions(${name} PRIVATE _GNU_SOURCE)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
endfunction()
# bvh_scaling: BVH build and per-ray cost against scene size (issue 3).
add_executable(bvh_scaling ${CMAKE_CURRENT_SOURCE_DIR}/bvh_scaling.c)
target_link_libraries(bvh_scaling PRIVATE isect_static ZLIB::ZLIB m)
target_compile_definitions(bvh_scaling PRIVATE _GNU_SOURCE)
set_target_properties(bvh_scaling PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# width_compare: 4-wide (SSE) against 8-wide (AVX) nodes on the same binary
# tree, leaves and leaf test (issue 5's width question).  Needs AVX2 to run.
isect_mesh_tool(width_compare)
target_compile_options(width_compare PRIVATE -mavx2)
# memops_probe: each CPU's load/store speed against its arithmetic latency
# (the shared VMs' slower state, BENCHMARKS.md "Per-ray overhead").
add_executable(memops_probe ${CMAKE_CURRENT_SOURCE_DIR}/memops_probe.c)
set_target_properties(memops_probe PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# tree_hash: a hash of the committed wide tree per quality and thread count
# (builder changes that must keep the trees are checked with it; --builtin:
# the tool's built-in scene).
isect_mesh_tool(tree_hash)
target_sources(tree_hash PRIVATE ${PROJECT_SOURCE_DIR}/tools/default_scene.c)
# rebuild_times: per-frame rebuilds of a moving mesh (a new scene each frame
# or isect_scene_rebuild), and Embree's rtcCommitScene after a buffer update
# when Embree 3 is found.
isect_mesh_tool(rebuild_times)
find_path(EMBREE3_INCLUDE_DIR embree3/rtcore.h)
find_library(EMBREE3_LIBRARY embree3)
if(EMBREE3_INCLUDE_DIR AND EMBREE3_LIBRARY)
  target_compile_definitions(rebuild_times PRIVATE ISECT_HAVE_EMBREE=1)
  target_include_directories(rebuild_times PRIVATE ${EMBREE3_INCLUDE_DIR})
  target_link_libraries(rebuild_times PRIVATE ${EMBREE3_LIBRARY})
endif()
# refit_quality: the queries on a refitted tree against a rebuilt one as a
# mesh bends further and further from the pose it was built at.
isect_mesh_tool(refit_quality)
