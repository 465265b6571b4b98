# Native reference methods; each one a library (the algorithm) with a thin main (run_main).
add_compile_options(-Wall -Wextra)
if(DYNBENCH_WERROR)
  add_compile_options(-Werror)
endif()

include(GNUInstallDirs)

# Installs a method binary where the harness finds it: dynbench/bin in the wheel (see
# dynbench.harness.native.native_bin_dir), the usual bin/ folder in a plain CMake install.
function(dynbench_install_binary target)
  if(DEFINED SKBUILD)
    install(TARGETS ${target} RUNTIME DESTINATION dynbench/bin)
  else()
    install(TARGETS ${target} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endif()
endfunction()

# A GoogleTest executable registered with ctest:
#   dynbench_add_gtest(<name> <sources>... LIBS <libraries>...)
function(dynbench_add_gtest name)
  cmake_parse_arguments(ARG "" "" "LIBS" ${ARGN})
  add_executable(${name} ${ARG_UNPARSED_ARGUMENTS})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} GTest::gtest_main)
  # Out of bin/, which holds only what the harness may run.
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/tests)
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST)
endfunction()

add_subdirectory(common)
add_subdirectory(keep_all)
add_subdirectory(octomap)
add_subdirectory(erasor)
add_subdirectory(removert)
add_subdirectory(dufomap)
add_subdirectory(beautymap)
