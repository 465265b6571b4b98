find_package(OpenMP REQUIRED)

add_library(dynbench_beautymap_lib STATIC beautymap.cpp)
target_include_directories(dynbench_beautymap_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dynbench_beautymap_lib PUBLIC dynbench::common OpenMP::OpenMP_CXX)
# The bins are the published NumPy build's: no fused multiply-adds, so every product and sum
# rounds where NumPy's does.
target_compile_options(dynbench_beautymap_lib PRIVATE -ffp-contract=off)

add_executable(dynbench_beautymap main.cpp)
target_link_libraries(dynbench_beautymap PRIVATE dynbench_beautymap_lib)
dynbench_install_binary(dynbench_beautymap)

if(DYNBENCH_NATIVE_TESTS)
  dynbench_add_gtest(test_dynbench_beautymap tests/test_beautymap.cpp LIBS dynbench_beautymap_lib)
endif()
