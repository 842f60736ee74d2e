# The fuzz harnesses: each links an instrumented copy of the library (and,
# for the loader harnesses, of the tool's mesh loaders) and libFuzzer, with
# AddressSanitizer and UndefinedBehaviorSanitizer.  Included from
# tests/test_fuzz.cmake when ISECT_FUZZ is ON.
if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "ISECT_FUZZ=ON needs clang (configure with CC=clang)")
endif()
set(ISECT_FUZZ_SAN address,undefined)
set(ISECT_FUZZ_FLAGS -g -fno-omit-frame-pointer -fno-sanitize-recover=all)

# the library, instrumented for coverage
add_library(isect_fuzzlib STATIC ${ISECT_LIB_SOURCES})
target_include_directories(isect_fuzzlib PUBLIC ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src)
target_compile_definitions(isect_fuzzlib PRIVATE _GNU_SOURCE)
target_compile_options(isect_fuzzlib PRIVATE -fvisibility=hidden -fsanitize=fuzzer-no-link,${ISECT_FUZZ_SAN} ${ISECT_FUZZ_FLAGS})
target_link_libraries(isect_fuzzlib PUBLIC Threads::Threads m)
# per-file options (the SIMD kernels' -mavx2, ...) are properties of the
# top directory's source files: copy them to this directory's view
foreach(src ${ISECT_LIB_SOURCES})
  get_source_file_property(opts ${src} DIRECTORY ${PROJECT_SOURCE_DIR} COMPILE_OPTIONS)
  if(opts)
    set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "${opts}")
  endif()
endforeach()

# the tool's loaders
find_package(ZLIB REQUIRED)
add_library(isect_fuzzmesh STATIC ${PROJECT_SOURCE_DIR}/tools/mesh.c
  ${PROJECT_SOURCE_DIR}/tools/obj_load.c ${PROJECT_SOURCE_DIR}/tools/ply_load.c)
target_include_directories(isect_fuzzmesh PUBLIC ${PROJECT_SOURCE_DIR}/tools)
target_compile_definitions(isect_fuzzmesh PRIVATE _GNU_SOURCE)
target_compile_options(isect_fuzzmesh PRIVATE -fsanitize=fuzzer-no-link,${ISECT_FUZZ_SAN} ${ISECT_FUZZ_FLAGS})
target_link_libraries(isect_fuzzmesh PUBLIC ZLIB::ZLIB m)

foreach(name fuzz_obj fuzz_ply fuzz_rays fuzz_scene)
  add_executable(${name} ${CMAKE_CURRENT_SOURCE_DIR}/${name}.c)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer,${ISECT_FUZZ_SAN} ${ISECT_FUZZ_FLAGS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,${ISECT_FUZZ_SAN})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
  if(name MATCHES "obj|ply")
    target_link_libraries(${name} PRIVATE isect_fuzzmesh)
  else()
    target_link_libraries(${name} PRIVATE isect_fuzzlib)
  endif()
  # regression: every committed crasher of this harness runs once under ctest
  file(GLOB crashers ${CMAKE_CURRENT_SOURCE_DIR}/crashers/${name}-*)
  if(crashers)
    add_test(NAME ${name}_crashers COMMAND ${name} ${crashers})
  endif()
endforeach()
