# test_sbvh reads Crytek Sponza from the shared gzipped OBJ scenes with zlib.
find_package(ZLIB REQUIRED)
target_link_libraries(test_sbvh PRIVATE ZLIB::ZLIB)
