// The parameters file the harness passes to a method: the flat subset of TOML it writes.
//
//   resolution = 0.1            # integers, floats, true/false, "strings", arrays of numbers
//   remove_resolutions = [2.5, 2.2, 2.0]   (arrays may span lines, with a trailing comma)
//
// `[table]` headers prefix the keys below them (`table.key`); nothing else of TOML is accepted.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <string_view>
#include <vector>

namespace dynbench {

class Params {
 public:
  // Throws FileError naming the file and the line.
  static Params read(const std::filesystem::path& file);
  static Params parse(std::string_view text, const std::filesystem::path& source);

  bool has(const std::string& key) const { return values_.count(key) != 0; }

  // Getters with a default return it when the key is absent; the others throw FileError.
  // A value of another type throws FileError naming the key and its line. An integer is a valid
  // float; a float is not a valid integer.
  std::int64_t get_int(const std::string& key) const;
  std::int64_t get_int(const std::string& key, std::int64_t fallback) const;
  double get_double(const std::string& key) const;
  double get_double(const std::string& key, double fallback) const;
  bool get_bool(const std::string& key) const;
  bool get_bool(const std::string& key, bool fallback) const;
  std::string get_string(const std::string& key) const;
  std::string get_string(const std::string& key, const std::string& fallback) const;
  std::vector<double> get_double_list(const std::string& key) const;
  std::vector<double> get_double_list(const std::string& key, const std::vector<double>& fallback) const;
  std::vector<std::int64_t> get_int_list(const std::string& key) const;
  std::vector<std::int64_t> get_int_list(const std::string& key,
                                         const std::vector<std::int64_t>& fallback) const;

  std::vector<std::string> keys() const;
  // Keys no getter has asked for: most likely misspelt. run_main() warns about them.
  std::vector<std::string> unread_keys() const;
  // Keys a getter with a default asked for that the file lacks, so the method's built-in default
  // decided them. The harness writes every parameter of the method's spec, so under the harness
  // this stays empty (tests/test_parameter_defaults.py); run_main() reports them.
  std::vector<std::string> defaulted_keys() const;

  const std::filesystem::path& source() const noexcept { return source_; }

  // Throws the FileError every method gives for a value its getter accepted but the method
  // cannot use: "<params file>: parameter <key>: <why>".
  [[noreturn]] void reject(const std::string& key, const std::string& why) const;

  struct Value {
    enum class Kind { boolean, integer, floating, string, array };
    Kind kind = Kind::integer;
    bool boolean = false;
    std::int64_t integer = 0;
    double floating = 0.0;
    std::string string;
    std::vector<double> numbers;        // array elements, as doubles
    bool all_integers = true;           // every array element was written as an integer
    std::vector<std::int64_t> integers; // array elements, when all_integers
    int line = 0;
  };

 private:
  const Value* lookup(const std::string& key) const;
  const Value& require(const std::string& key) const;
  [[noreturn]] void wrong_type(const std::string& key, const Value& value, const char* expected) const;

  std::filesystem::path source_;
  std::map<std::string, Value> values_;
  mutable std::set<std::string> read_keys_;
  mutable std::set<std::string> defaulted_keys_;
};

}  // namespace dynbench
