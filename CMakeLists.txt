# The native part of dynbench: reference methods as C++17 programs. A standalone CMake project;
# the pip package (scikit-build-core) is one consumer of it, `cmake -S . -B build/cmake` another.
cmake_minimum_required(VERSION 3.18)
project(dynbench_native LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  # Benchmarked code: a plain `cmake -B` build must not silently be an unoptimised one.
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(DYNBENCH_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)

# The unit tests are for developers: on in a plain CMake build, never in the wheel.
if(DEFINED SKBUILD)
  set(_dynbench_testing_default OFF)
else()
  set(_dynbench_testing_default ON)
endif()
option(BUILD_TESTING "Build the native unit tests (GoogleTest; Debian: libgtest-dev)"
       ${_dynbench_testing_default})
set(DYNBENCH_NATIVE_TESTS OFF)
if(BUILD_TESTING)
  find_package(GTest)
  if(GTest_FOUND)
    enable_testing()
    include(GoogleTest)
    set(DYNBENCH_NATIVE_TESTS ON)
  else()
    message(WARNING "GoogleTest not found: the native unit tests are not built "
                    "(Debian: apt install libgtest-dev)")
  endif()
endif()

# Every binary in one folder, so DYNBENCH_BIN_DIR=<build>/bin points the harness at a CMake build.
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

add_subdirectory(plugins)
add_subdirectory(adapters/native)  # the harness's launcher (uses dynbench_install_binary)
add_subdirectory(harness/kernels)  # the scoring kernels the Python harness loads (uses dynbench_add_gtest)

# Which commit the package was built from, for the records (harness/batch.py: environment()).
# Configure runs on every pip install, so this is the commit of that install; "dirty" when tracked
# files differed from it. Outside a git checkout (an sdist) the commit is empty.
if(DEFINED SKBUILD)
  set(DYNBENCH_COMMIT "")
  set(DYNBENCH_DIRTY "false")
  find_package(Git QUIET)
  if(GIT_FOUND)
    execute_process(COMMAND ${GIT_EXECUTABLE} rev-parse HEAD WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
                    OUTPUT_VARIABLE DYNBENCH_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET
                    RESULT_VARIABLE _rev_parse)
    if(NOT _rev_parse EQUAL 0)
      set(DYNBENCH_COMMIT "")
    else()
      execute_process(COMMAND ${GIT_EXECUTABLE} status --porcelain --untracked-files=no
                      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE _changes ERROR_QUIET)
      if(NOT _changes STREQUAL "")
        set(DYNBENCH_DIRTY "true")
      endif()
    endif()
  endif()
  file(WRITE ${PROJECT_BINARY_DIR}/build_info.json
       "{\"commit\": \"${DYNBENCH_COMMIT}\", \"dirty\": ${DYNBENCH_DIRTY}}\n")
  install(FILES ${PROJECT_BINARY_DIR}/build_info.json DESTINATION dynbench)
endif()
