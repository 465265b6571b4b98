#include "dynbench/run_main.hpp"

#include <exception>
#include <iostream>
#include <string>
#include <system_error>

#include "dynbench/file_error.hpp"

namespace dynbench {

namespace fs = std::filesystem;

namespace {

// The harness shows the last line of stderr, so an error must fit on one.
std::string one_line(std::string text) {
  for (char& c : text) {
    if (c == '\n' || c == '\r') c = ' ';
  }
  return text;
}

void print_usage(std::ostream& out, const std::string& program) {
  out << "usage: " << program << " SEQ_DIR PARAMS_FILE OUT_DIR\n"
      << "  SEQ_DIR      a sequence folder: pcd/*.pcd scans (and raw_map.pcd for offline methods)\n"
      << "  PARAMS_FILE  the method's parameters, flat TOML (key = value)\n"
      << "  OUT_DIR      where cleaned_map.pcd, labels.bin and timings.csv are written\n";
}

RunArgs check_args(char** argv) {
  RunArgs args{argv[1], argv[2], argv[3]};
  std::error_code error;
  if (!fs::is_directory(args.sequence_dir, error)) {
    throw FileError(args.sequence_dir, fs::exists(args.sequence_dir, error)
                                           ? "not a folder"
                                           : "no such sequence folder");
  }
  fs::create_directories(args.output_dir, error);
  if (error || !fs::is_directory(args.output_dir)) {
    throw FileError(args.output_dir, "cannot create the output folder" +
                                         (error ? ": " + error.message() : std::string()));
  }
  return args;
}

}  // namespace

int run_main(int argc, char** argv, const MethodBody& body) {
  const std::string program = argc > 0 ? fs::path(argv[0]).filename().string() : "dynbench_method";
  if (argc == 2 && (std::string(argv[1]) == "--help" || std::string(argv[1]) == "-h")) {
    print_usage(std::cout, program);
    return 0;
  }
  if (argc != 4) {
    print_usage(std::cerr, program);
    return 2;
  }
  try {
    const RunArgs args = check_args(argv);
    const Params params = Params::read(args.params_file);
    body(args, params);
    for (const std::string& key : params.unread_keys()) {
      std::cerr << "warning: " << args.params_file.string() << ": unused parameter '" << key
                << "'\n";
    }
    for (const std::string& key : params.defaulted_keys()) {
      std::cerr << "note: " << args.params_file.string() << ": parameter '" << key
                << "' not given: the built-in default was used\n";
    }
    return 0;
  } catch (const FileError& error) {
    std::cerr << "error: " << one_line(error.file().string()) << ": " << one_line(error.problem())
              << std::endl;
  } catch (const std::bad_alloc&) {
    std::cerr << "error: " << program << ": out of memory" << std::endl;
  } catch (const std::exception& error) {
    std::cerr << "error: " << program << ": " << one_line(error.what()) << std::endl;
  }
  return 1;
}

}  // namespace dynbench
