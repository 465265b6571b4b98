dynbench_add_gtest(test_dynbench_octomap
  test_batch_update.cpp
  test_float_kernels.cpp
  test_ground_plane.cpp
  test_neighbour_distances.cpp
  test_outlier_filter.cpp
  test_octomap_remover.cpp
  LIBS dynbench_octomap_lib
)
