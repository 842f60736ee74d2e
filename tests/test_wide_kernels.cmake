# test_wide_kernels reads a shared gzipped OBJ with zlib.
find_package(ZLIB REQUIRED)
target_link_libraries(test_wide_kernels PRIVATE ZLIB::ZLIB)
