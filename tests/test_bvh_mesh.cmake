# test_bvh_mesh reads the shared gzipped OBJ meshes with zlib.
find_package(ZLIB REQUIRED)
target_link_libraries(test_bvh_mesh PRIVATE ZLIB::ZLIB)
