# test_self_intersection reads the shared .obj.gz scenes with zlib when it
# is available (the scenes are skipped without it).
find_package(ZLIB)
if(ZLIB_FOUND AND TARGET test_self_intersection)
  target_link_libraries(test_self_intersection PRIVATE ZLIB::ZLIB)
  target_compile_definitions(test_self_intersection PRIVATE ISECT_TEST_HAVE_ZLIB=1)
endif()
