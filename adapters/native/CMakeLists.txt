# The harness's process launcher (the native twin of adapters/launcher.py): no library, no
# dependency but the C++ standard library and Linux.
add_executable(dynbench_launcher launcher.cpp)
target_compile_options(dynbench_launcher PRIVATE -Wall -Wextra $<$<BOOL:${DYNBENCH_WERROR}>:-Werror>)
dynbench_install_binary(dynbench_launcher)
