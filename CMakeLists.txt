cmake_minimum_required(VERSION 3.16)
project(isect VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 11)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

set(ISECT_SANITIZE "" CACHE STRING "Build with -fsanitize=<list> (e.g. address,undefined)")
option(ISECT_BUILD_TOOLS "Build the isect command-line tool" ON)
option(ISECT_BUILD_TESTS "Build the tests" ON)

# Every kernel must compute the same bits: no FMA contraction behind our back.
add_compile_options(-Wall -Wextra -ffp-contract=off)
if(ISECT_SANITIZE)
  add_compile_options(-fsanitize=${ISECT_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${ISECT_SANITIZE})
endif()

find_package(Threads REQUIRED)

# ---- the library: every file in src/ -----------------------------------
file(GLOB ISECT_LIB_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.c)
add_library(isect_objects OBJECT ${ISECT_LIB_SOURCES})
# The SIMD kernels are compiled for their instruction set; wide_select.c
# calls them only on a CPU that has it.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|i.86")
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/wide_avx2.c PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma")
  # (without FMA: the refit's float area filter counts its roundings)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/refit_avx2.c PROPERTIES COMPILE_OPTIONS "-mavx2")
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/wide_avx512.c PROPERTIES
    COMPILE_OPTIONS "-mavx512f;-mavx512vl;-mavx512dq;-mavx512bw;-mfma")
endif()
# Development only (bench/kernel_ab.sh): a second copy of the SIMD kernel,
# compiled from the file named here for AVX-512 (ISECT_KERNEL_B_ISA=avx2: for
# AVX2) and registered as the kernel "avx512b" ("avx2b"), so that `isect
# bench --b-env ISECT_KERNEL=avx512b` compares two versions of the kernel in
# one process on the same tree and rays.
set(ISECT_KERNEL_B "" CACHE FILEPATH "development: a wide_simd.inc variant built as kernel 'avx512b' or 'avx2b'")
set(ISECT_KERNEL_B_ISA "avx512" CACHE STRING "development: the instruction set of ISECT_KERNEL_B (avx512 or avx2)")
if(ISECT_KERNEL_B AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|i.86")
  target_sources(isect_objects PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/bench/kernel_b.c)
  if(ISECT_KERNEL_B_ISA STREQUAL "avx2")
    set(isect_kernel_b_flags "-mavx2;-mfma")
    target_compile_definitions(isect_objects PRIVATE ISECT_KERNEL_B_AVX2)
  else()
    set(isect_kernel_b_flags "-mavx512f;-mavx512vl;-mavx512dq;-mavx512bw;-mfma")
  endif()
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/bench/kernel_b.c PROPERTIES
    COMPILE_OPTIONS "${isect_kernel_b_flags}"
    COMPILE_DEFINITIONS "ISECT_KERNEL_B_FILE=\"${ISECT_KERNEL_B}\"")
  target_include_directories(isect_objects PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_compile_definitions(isect_objects PRIVATE ISECT_HAVE_KERNEL_B)
endif()
target_include_directories(isect_objects PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_options(isect_objects PRIVATE -fvisibility=hidden)
target_compile_definitions(isect_objects PRIVATE _GNU_SOURCE)

add_library(isect_static STATIC $<TARGET_OBJECTS:isect_objects>)
set_target_properties(isect_static PROPERTIES OUTPUT_NAME isect)
target_include_directories(isect_static PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(isect_static PUBLIC Threads::Threads m)

add_library(isect_shared SHARED $<TARGET_OBJECTS:isect_objects>)
set_target_properties(isect_shared PROPERTIES OUTPUT_NAME isect VERSION ${PROJECT_VERSION} SOVERSION 0)
target_include_directories(isect_shared PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(isect_shared PRIVATE Threads::Threads m)

set(CMAKE_ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set_target_properties(isect_static isect_shared PROPERTIES
  ARCHIVE_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

if(ISECT_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
# bench/: benchmark programs (never run as tests)
if(ISECT_BUILD_TOOLS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
if(ISECT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

install(TARGETS isect_static isect_shared ARCHIVE DESTINATION lib LIBRARY DESTINATION lib)
install(FILES include/isect.h DESTINATION include)
