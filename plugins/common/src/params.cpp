// Typed access to parsed parameters (the parser is in params_parser.cpp).
#include "dynbench/file_error.hpp"
#include "dynbench/params.hpp"

namespace dynbench {

namespace {

const char* kind_name(Params::Value::Kind kind) {
  switch (kind) {
    case Params::Value::Kind::boolean: return "a boolean";
    case Params::Value::Kind::integer: return "an integer";
    case Params::Value::Kind::floating: return "a float";
    case Params::Value::Kind::string: return "a string";
    case Params::Value::Kind::array: return "an array";
  }
  return "a value";
}

}  // namespace

const Params::Value* Params::lookup(const std::string& key) const {
  const auto it = values_.find(key);
  if (it == values_.end()) return nullptr;
  read_keys_.insert(key);
  return &it->second;
}

const Params::Value& Params::require(const std::string& key) const {
  const Value* value = lookup(key);
  if (value == nullptr) throw FileError(source_, "missing parameter '" + key + "'");
  return *value;
}

void Params::wrong_type(const std::string& key, const Value& value, const char* expected) const {
  throw FileError(source_, "line " + std::to_string(value.line) + ": '" + key + "' must be " +
                               expected + ", not " + kind_name(value.kind));
}

std::int64_t Params::get_int(const std::string& key) const {
  const Value& value = require(key);
  if (value.kind != Value::Kind::integer) wrong_type(key, value, "an integer");
  return value.integer;
}

std::int64_t Params::get_int(const std::string& key, std::int64_t fallback) const {
  if (has(key)) return get_int(key);
  defaulted_keys_.insert(key);
  return fallback;
}

double Params::get_double(const std::string& key) const {
  const Value& value = require(key);
  if (value.kind != Value::Kind::floating && value.kind != Value::Kind::integer) {
    wrong_type(key, value, "a number");
  }
  return value.floating;
}

double Params::get_double(const std::string& key, double fallback) const {
  if (has(key)) return get_double(key);
  defaulted_keys_.insert(key);
  return fallback;
}

bool Params::get_bool(const std::string& key) const {
  const Value& value = require(key);
  if (value.kind != Value::Kind::boolean) wrong_type(key, value, "true or false");
  return value.boolean;
}

bool Params::get_bool(const std::string& key, bool fallback) const {
  if (has(key)) return get_bool(key);
  defaulted_keys_.insert(key);
  return fallback;
}

void Params::reject(const std::string& key, const std::string& why) const {
  throw FileError(source_, "parameter " + key + ": " + why);
}

std::string Params::get_string(const std::string& key) const {
  const Value& value = require(key);
  if (value.kind != Value::Kind::string) wrong_type(key, value, "a string");
  return value.string;
}

std::string Params::get_string(const std::string& key, const std::string& fallback) const {
  if (has(key)) return get_string(key);
  defaulted_keys_.insert(key);
  return fallback;
}

std::vector<double> Params::get_double_list(const std::string& key) const {
  const Value& value = require(key);
  if (value.kind != Value::Kind::array) wrong_type(key, value, "an array of numbers");
  return value.numbers;
}

std::vector<double> Params::get_double_list(const std::string& key,
                                            const std::vector<double>& fallback) const {
  if (has(key)) return get_double_list(key);
  defaulted_keys_.insert(key);
  return fallback;
}

std::vector<std::int64_t> Params::get_int_list(const std::string& key) const {
  const Value& value = require(key);
  if (value.kind != Value::Kind::array || !value.all_integers) {
    wrong_type(key, value, "an array of integers");
  }
  return value.integers;
}

std::vector<std::int64_t> Params::get_int_list(const std::string& key,
                                               const std::vector<std::int64_t>& fallback) const {
  if (has(key)) return get_int_list(key);
  defaulted_keys_.insert(key);
  return fallback;
}

std::vector<std::string> Params::keys() const {
  std::vector<std::string> result;
  for (const auto& entry : values_) result.push_back(entry.first);
  return result;
}

std::vector<std::string> Params::defaulted_keys() const {
  return {defaulted_keys_.begin(), defaulted_keys_.end()};
}

std::vector<std::string> Params::unread_keys() const {
  std::vector<std::string> result;
  for (const auto& entry : values_) {
    if (read_keys_.count(entry.first) == 0) result.push_back(entry.first);
  }
  return result;
}

}  // namespace dynbench
