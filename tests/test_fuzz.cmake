# libFuzzer harnesses (tests/fuzz/), built only with -DISECT_FUZZ=ON (clang).
# tests/fuzz/run.sh configures, builds and runs them; see docs/robustness.md.
option(ISECT_FUZZ "Build the libFuzzer harnesses in tests/fuzz (needs clang)" OFF)
if(ISECT_FUZZ)
  add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/fuzz ${CMAKE_BINARY_DIR}/fuzz)
endif()
