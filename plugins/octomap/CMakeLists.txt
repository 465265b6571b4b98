# Octomap, Octomap w G, Octomap w GF: one library (the algorithm), three thin mains.
find_package(octomap REQUIRED)
find_package(OpenMP REQUIRED COMPONENTS CXX)
# oneTBB's scalable allocator, for the binaries only: an octree is tens of millions of 16-byte
# nodes and 64-byte child arrays, and glibc's malloc rounds those up to 32 and 80 bytes (its
# chunk header and alignment), a third of the method's peak memory.
find_package(TBB REQUIRED COMPONENTS tbbmalloc_proxy)

add_library(dynbench_octomap_lib STATIC
  batch_update.cpp
  float_kernels.cpp
  ground_plane.cpp
  neighbour_distances.cpp
  outlier_filter.cpp
  octomap_method.cpp
)
target_include_directories(dynbench_octomap_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
# The k-NN's portable and AVX2 kernels agree to the bit only if neither fuses a multiply and an
# add (a build with -march=native would, by default).
target_compile_options(dynbench_octomap_lib PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-ffp-contract=off>)
# octomap's headers as system headers: their warnings are not ours to fix.
target_include_directories(dynbench_octomap_lib SYSTEM PUBLIC ${OCTOMAP_INCLUDE_DIRS})
target_link_libraries(dynbench_octomap_lib PUBLIC dynbench::common ${OCTOMAP_LIBRARIES}
                      OpenMP::OpenMP_CXX)

foreach(binary dynbench_octomap dynbench_octomap_g dynbench_octomap_gf)
  string(REPLACE "dynbench_" "main_" source ${binary})
  add_executable(${binary} ${source}.cpp)
  target_link_libraries(${binary} PRIVATE dynbench_octomap_lib)
  # The proxy replaces malloc by being loaded, not by any symbol we call: keep the linker from
  # dropping it as unneeded.
  target_link_libraries(${binary} PRIVATE "-Wl,--push-state,--no-as-needed" TBB::tbbmalloc_proxy
                        "-Wl,--pop-state")
  dynbench_install_binary(${binary})
endforeach()

if(DYNBENCH_NATIVE_TESTS)
  add_subdirectory(tests)
endif()
