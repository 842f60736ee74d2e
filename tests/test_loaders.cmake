# test_loaders.cmake has two roles.
#
# 1. Included by tests/CMakeLists.txt: test_loaders also compiles the tools'
#    mesh loaders and links zlib, and `isect_info_cli` runs the real `isect`
#    binary end to end (this same file in script mode).
# 2. Run as `cmake -DISECT=<isect binary> -DDIR=<scratch dir> -P test_loaders.cmake`:
#    `isect info` must succeed on good fixtures and fail, naming the file and
#    line, on bad ones.

if(CMAKE_SCRIPT_MODE_FILE)
  file(REMOVE_RECURSE "${DIR}")
  file(MAKE_DIRECTORY "${DIR}")

  function(run_info out_rc out_stdout out_stderr)
    execute_process(COMMAND "${ISECT}" info ${ARGN}
                    RESULT_VARIABLE rc OUTPUT_VARIABLE so ERROR_VARIABLE se)
    set(${out_rc} "${rc}" PARENT_SCOPE)
    set(${out_stdout} "${so}" PARENT_SCOPE)
    set(${out_stderr} "${se}" PARENT_SCOPE)
  endfunction()

  function(expect_ok file)
    run_info(rc so se "${file}")
    if(NOT rc EQUAL 0)
      message(FATAL_ERROR "isect info ${file}: exit ${rc}\n${so}\n${se}")
    endif()
    foreach(re ${ARGN})
      if(NOT so MATCHES "${re}")
        message(FATAL_ERROR "isect info ${file}: output lacks /${re}/:\n${so}")
      endif()
    endforeach()
  endfunction()

  function(expect_fail file where)
    run_info(rc so se "${file}")
    if(rc EQUAL 0)
      message(FATAL_ERROR "isect info ${file} succeeded but should fail:\n${so}")
    endif()
    if(NOT se MATCHES "isect info: error: " OR NOT se MATCHES "${where}")
      message(FATAL_ERROR "isect info ${file}: stderr lacks the error or '${where}':\n${se}")
    endif()
  endfunction()

  # a quad (2 triangles) and a triangle with a repeated corner; vertex 5 unused
  file(WRITE "${DIR}/good.obj" "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 9 9 9\nf 1 2 3 4\nf 1 1 2\n")
  expect_ok("${DIR}/good.obj"
            "vertices: +5 \\(4 used by triangles\\)" "triangles: +3\n"
            "bounds: +\\(0, 0, 0\\) \\.\\. \\(1, 1, 0\\)" "repeated corners: +1 "
            "zero area \\(float\\): +1 " "load time:" "build time:" "accel bytes:" "references: +2 \\(1\\.000 "
            "nodes:" "max depth:" "max leaf size:" "SAH cost:")
  file(WRITE "${DIR}/good.ply"
       "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
       "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
       "0 0 0\n2 0 0\n0 3 -1\n3 0 1 2\n")
  expect_ok("${DIR}/good.ply" "triangles: +1\n" "bounds: +\\(0, 0, -1\\) \\.\\. \\(2, 3, 0\\)")

  file(WRITE "${DIR}/bad.obj" "v 0 0 0\nv 1 0 0\nf 1 2 3\n")
  expect_fail("${DIR}/bad.obj" "bad\\.obj:3: ")
  file(WRITE "${DIR}/bad.ply"
       "ply\nformat ascii 1.0\nelement vertex 99\nproperty float x\nproperty float y\n"
       "property float z\nend_header\n0 0 0\n")
  expect_fail("${DIR}/bad.ply" "bad\\.ply:3: ")
  expect_fail("${DIR}/missing.obj" "missing\\.obj: cannot open")

  run_info(rc so se --help)
  if(NOT rc EQUAL 0 OR NOT so MATCHES "usage: isect info")
    message(FATAL_ERROR "isect info --help: exit ${rc}\n${so}\n${se}")
  endif()
  run_info(rc so se)
  if(rc EQUAL 0 OR NOT se MATCHES "isect info: error: ")
    message(FATAL_ERROR "isect info without a scene: exit ${rc}\n${se}")
  endif()
  run_info(rc so se --bogus "${DIR}/good.obj")
  if(NOT rc EQUAL 2)
    message(FATAL_ERROR "isect info --bogus: exit ${rc}, expected 2\n${se}")
  endif()
  file(REMOVE_RECURSE "${DIR}")
  return()
endif()

find_package(ZLIB REQUIRED)
target_sources(test_loaders PRIVATE ${PROJECT_SOURCE_DIR}/tools/mesh.c
                                    ${PROJECT_SOURCE_DIR}/tools/obj_load.c
                                    ${PROJECT_SOURCE_DIR}/tools/ply_load.c)
target_include_directories(test_loaders PRIVATE ${PROJECT_SOURCE_DIR}/tools)
target_link_libraries(test_loaders PRIVATE ZLIB::ZLIB m)

if(TARGET isect)
  add_test(NAME isect_info_cli
           COMMAND ${CMAKE_COMMAND} -DISECT=$<TARGET_FILE:isect>
                   -DDIR=${CMAKE_CURRENT_BINARY_DIR}/isect_info_cli -P ${CMAKE_CURRENT_LIST_FILE})
  set_tests_properties(isect_info_cli PROPERTIES TIMEOUT 120)
endif()
