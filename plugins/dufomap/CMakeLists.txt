# DUFOMap: the algorithm in a library, a thin main. No UFOMap: the map it needs is a sparse bit set.
find_package(OpenMP REQUIRED COMPONENTS CXX)

add_library(dynbench_dufomap_lib STATIC
  dufomap.cpp
  free_ray_tracer.cpp
  void_extraction.cpp
  voxel_bits.cpp
)
target_include_directories(dynbench_dufomap_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The ray caster reproduces the published build's float arithmetic, which a fused multiply-add
# (a build with -march=native, by default) would change.
target_compile_options(dynbench_dufomap_lib PUBLIC $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
target_link_libraries(dynbench_dufomap_lib PUBLIC dynbench::common OpenMP::OpenMP_CXX)

add_executable(dynbench_dufomap main.cpp)
target_link_libraries(dynbench_dufomap PRIVATE dynbench_dufomap_lib)
dynbench_install_binary(dynbench_dufomap)

if(DYNBENCH_NATIVE_TESTS)
  dynbench_add_gtest(test_dynbench_dufomap tests/test_dufomap.cpp LIBS dynbench_dufomap_lib)
endif()
