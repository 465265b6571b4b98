# dynbench_kernels: the harness's compiled scoring kernels (the 0.05 m transfer of a cleaned map
# onto the ground truth), a shared library the Python harness loads with ctypes
# (dynbench.harness.kernels). C++ standard library and threads only.
find_package(Threads REQUIRED)
include(GNUInstallDirs)

add_library(dynbench_kernels_core STATIC transfer.cpp voxel_grid.cpp)
target_include_directories(dynbench_kernels_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dynbench_kernels_core PUBLIC Threads::Threads)
set_target_properties(dynbench_kernels_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
# The scoring rule is float32 arithmetic as written: a fused multiply-add (the default contraction
# on aarch64 and with -march flags that enable FMA) would round differently on other machines.
target_compile_options(dynbench_kernels_core PRIVATE -Wall -Wextra -ffp-contract=off
                       $<$<BOOL:${DYNBENCH_WERROR}>:-Werror>)

add_library(dynbench_kernels SHARED c_api.cpp)
target_link_libraries(dynbench_kernels PRIVATE dynbench_kernels_core)
target_compile_options(dynbench_kernels PRIVATE -Wall -Wextra $<$<BOOL:${DYNBENCH_WERROR}>:-Werror>)
set_target_properties(dynbench_kernels PROPERTIES CXX_VISIBILITY_PRESET hidden LIBRARY_OUTPUT_DIRECTORY
                      ${PROJECT_BINARY_DIR}/lib)
if(DEFINED SKBUILD)
  install(TARGETS dynbench_kernels LIBRARY DESTINATION dynbench/lib)
else()
  install(TARGETS dynbench_kernels LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})
endif()

if(DYNBENCH_NATIVE_TESTS)
  dynbench_add_gtest(test_dynbench_kernels tests/test_transfer.cpp tests/test_voxel_grid.cpp LIBS dynbench_kernels_core)
endif()
