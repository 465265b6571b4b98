dynbench_add_gtest(test_dynbench_common
  test_lzf.cpp
  test_pcd_io.cpp
  test_params.cpp
  test_outputs.cpp
  test_prior_map.cpp
  LIBS dynbench::common
)
