#include "dufomap.hpp"

int main(int argc, char** argv) { return dynbench::run_main(argc, argv, dynbench::dufomap::run_method); }
