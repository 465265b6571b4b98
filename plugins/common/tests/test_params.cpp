#include <gtest/gtest.h>

#include <string>

#include "dynbench/file_error.hpp"
#include "dynbench/params.hpp"

namespace {

using dynbench::FileError;
using dynbench::Params;

// What adapters/params.py writes (tomli_w), plus comments and the other value forms.
const char* kParamsText = R"(# written by dynbench
resolution = 0.1
max_range = 80
use_revert = false
name = "removert \"v2\" \u00e9"
path = 'C:\raw'
remove_resolutions = [
    2.5,
    2.2,
    2.0,
]
rings = [20, 30]   # inline comment
big = 1_000_000
tiny = -1e-05
empty = []

[ground]
iterations = 3
)";

TEST(Params, ParsesTheHarnessSubset) {
  const Params params = Params::parse(kParamsText, "params.toml");
  EXPECT_DOUBLE_EQ(params.get_double("resolution"), 0.1);
  EXPECT_EQ(params.get_int("max_range"), 80);
  EXPECT_DOUBLE_EQ(params.get_double("max_range"), 80.0);  // an integer is a valid float
  EXPECT_FALSE(params.get_bool("use_revert"));
  EXPECT_EQ(params.get_string("name"), "removert \"v2\" \xc3\xa9");
  EXPECT_EQ(params.get_string("path"), "C:\\raw");
  EXPECT_EQ(params.get_double_list("remove_resolutions"), (std::vector<double>{2.5, 2.2, 2.0}));
  EXPECT_EQ(params.get_int_list("rings"), (std::vector<std::int64_t>{20, 30}));
  EXPECT_EQ(params.get_double_list("rings"), (std::vector<double>{20, 30}));
  EXPECT_EQ(params.get_int("big"), 1000000);
  EXPECT_DOUBLE_EQ(params.get_double("tiny"), -1e-5);
  EXPECT_TRUE(params.get_double_list("empty").empty());
  EXPECT_EQ(params.get_int("ground.iterations"), 3);
}

TEST(Params, DefaultsAndUnreadKeys) {
  const Params params = Params::parse("a = 1\nb = 2\n", "params.toml");
  EXPECT_EQ(params.get_int("a", 7), 1);
  EXPECT_EQ(params.get_int("missing", 7), 7);
  EXPECT_DOUBLE_EQ(params.get_double("missing", 0.5), 0.5);
  EXPECT_TRUE(params.get_bool("missing", true));
  EXPECT_EQ(params.get_string("missing", "x"), "x");
  EXPECT_EQ(params.unread_keys(), (std::vector<std::string>{"b"}));
  // "a" was given, so only the absent keys asked for with a fallback count as defaulted.
  EXPECT_EQ(params.defaulted_keys(), (std::vector<std::string>{"missing"}));
  EXPECT_EQ(params.get_double_list("other", {1.0}), (std::vector<double>{1.0}));
  EXPECT_EQ(params.defaulted_keys(), (std::vector<std::string>{"missing", "other"}));
}

TEST(Params, EmptyFileIsValid) {
  EXPECT_TRUE(Params::parse("", "p").keys().empty());
  EXPECT_TRUE(Params::parse("# nothing\n\n", "p").keys().empty());
}

std::string error_of(const std::string& text) {
  try {
    Params::parse(text, "params.toml");
  } catch (const FileError& error) {
    EXPECT_EQ(error.file(), "params.toml");
    return error.problem();
  }
  ADD_FAILURE() << "no FileError for: " << text;
  return "";
}

TEST(Params, SyntaxErrorsNameTheLine) {
  EXPECT_EQ(error_of("a = 1\nb 2\n"), "line 2: expected '=' after the key");
  EXPECT_EQ(error_of("a = 1\n\na = 2\n"), "line 3: duplicate key 'a' (first set on line 1)");
  EXPECT_EQ(error_of("a = [1,\n 2,\n"), "line 1: array is never closed");
  EXPECT_EQ(error_of("x = 0\na = [1, 2"), "line 2: array is never closed");
  EXPECT_EQ(error_of("a = [1, 2\nb = 3\n"), "line 2: expected ',' or ']' in the array");
  EXPECT_EQ(error_of("x = 1\na = [1, \"two\"]\n"), "line 2: arrays may hold only numbers");
  EXPECT_EQ(error_of("a = \"open\n"), "line 1: string is never closed");
  EXPECT_EQ(error_of("a = 1 2\n"), "line 1: unexpected '2' after the value");
  EXPECT_EQ(error_of("a = yes\n"), "line 1: 'yes' is not a number, boolean, string or array");
  EXPECT_EQ(error_of("a = 1.2.3\n"), "line 1: '1.2.3' is not a number, boolean, string or array");
  EXPECT_EQ(error_of("a = 99999999999999999999\n"),
            "line 1: integer '99999999999999999999' is out of range");
  EXPECT_EQ(error_of("a.b = 1\n"), "line 1: dotted keys are not supported");
  EXPECT_EQ(error_of("a = {b = 1}\n"), "line 1: inline tables are not supported");
  EXPECT_EQ(error_of("= 1\n"), "line 1: expected a key");
}

TEST(Params, TypeErrorsNameTheKeyAndLine) {
  const Params params = Params::parse("a = 1.5\nb = \"x\"\nc = [1.5]\n", "params.toml");
  try {
    params.get_int("a");
    FAIL();
  } catch (const FileError& error) {
    EXPECT_EQ(error.problem(), "line 1: 'a' must be an integer, not a float");
  }
  EXPECT_THROW(params.get_double("b"), FileError);
  EXPECT_THROW(params.get_bool("b", false), FileError);  // present with the wrong type: no default
  EXPECT_THROW(params.get_int_list("c"), FileError);
  try {
    params.get_double("missing");
    FAIL();
  } catch (const FileError& error) {
    EXPECT_EQ(error.problem(), "missing parameter 'missing'");
  }
}

TEST(Params, ReadNamesAMissingFile) {
  try {
    Params::read("/nonexistent/params.toml");
    FAIL();
  } catch (const FileError& error) {
    EXPECT_EQ(error.problem(), "no such params file");
  }
}

}  // namespace
