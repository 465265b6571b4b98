#include "beautymap.hpp"

int main(int argc, char** argv) {
  return dynbench::run_main(argc, argv, dynbench::beautymap::run_method);
}
