# Tests of the isect program (tools/): they run $<TARGET_FILE:isect> through
# the shell scripts tests/tool_*.sh, with two small helpers built here.
if(TARGET isect)
  find_package(PNG REQUIRED)
  add_executable(tool_pngcheck ${CMAKE_CURRENT_SOURCE_DIR}/tool_pngcheck.c)
  target_link_libraries(tool_pngcheck PRIVATE PNG::PNG)
  add_executable(tool_tracecheck ${CMAKE_CURRENT_SOURCE_DIR}/tool_tracecheck.c)
  target_link_libraries(tool_tracecheck PRIVATE isect_static m)
  set_target_properties(tool_pngcheck tool_tracecheck PROPERTIES
    RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

  add_test(NAME tool_cli
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/tool_cli.sh $<TARGET_FILE:isect>)
  add_test(NAME tool_render
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/tool_render.sh $<TARGET_FILE:isect>
            $<TARGET_FILE:tool_pngcheck>)
  add_test(NAME tool_trace
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/tool_trace.sh $<TARGET_FILE:isect>
            $<TARGET_FILE:tool_tracecheck>)
  add_test(NAME tool_bench
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/tool_bench.sh $<TARGET_FILE:isect>)
  add_test(NAME tool_readme
    COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/tool_readme.sh ${PROJECT_SOURCE_DIR}/README.md
            ${CMAKE_CURRENT_SOURCE_DIR}/test_readme_example.c)
  set_tests_properties(tool_cli tool_render tool_trace tool_bench tool_readme PROPERTIES TIMEOUT 600)
endif()
