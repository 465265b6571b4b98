dynbench_add_gtest(test_dynbench_octomap
  test_batch_update.cpp
  test_float_kernels.cpp
  test_ground_plane.cpp
  test_neighbour_distances.cpp
  test_outlier_filter.cpp
  test_octomap_remover.cpp
  LIBS dynbench_octomap_lib
)

# The k-NN benchmark (docs/methods/octomap.md): not a ctest test; tests/test_native_common.py
# runs it once as a check that its three k-NN agree.
find_package(nanoflann REQUIRED)
add_executable(bench_neighbour_distances bench_neighbour_distances.cpp)
target_link_libraries(bench_neighbour_distances PRIVATE dynbench_octomap_lib nanoflann::nanoflann)
set_target_properties(bench_neighbour_distances PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
