# Every tests/test_*.c is one test program (linked with the static library,
# with src/ on the include path for the internal oracles) and one ctest test.
# tests/test_*.cmake files may add tests that need more (e.g. the tools).
file(GLOB ISECT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.c)
# testutil_obj.c reads the shared gzipped OBJ scenes with zlib.
find_package(ZLIB REQUIRED)
add_library(isect_testutil STATIC ${CMAKE_CURRENT_SOURCE_DIR}/testutil.c ${CMAKE_CURRENT_SOURCE_DIR}/testutil_obj.c)
target_include_directories(isect_testutil PUBLIC ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(isect_testutil PUBLIC isect_static ZLIB::ZLIB)
foreach(src ${ISECT_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE isect_testutil)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "ISECT_SHARED_DIR=${PROJECT_SOURCE_DIR}/../shared" TIMEOUT 600 SKIP_RETURN_CODE 77)
endforeach()
file(GLOB ISECT_TEST_CMAKE CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cmake)
foreach(f ${ISECT_TEST_CMAKE})
  include(${f})
endforeach()
