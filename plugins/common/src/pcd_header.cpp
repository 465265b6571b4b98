#include "dynbench/pcd_header.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <limits>
#include <optional>
#include <string>

#include "dynbench/file_error.hpp"

namespace dynbench {

namespace fs = std::filesystem;

const PcdField* PcdHeader::find(std::string_view name) const noexcept {
  for (const PcdField& field : fields) {
    if (field.name == name) return &field;
  }
  return nullptr;
}

namespace {

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    const std::size_t start = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

std::string upper(std::string_view word) {
  std::string result(word);
  for (char& c : result) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return result;
}

// A header word shown in an error: cut short and with unprintable bytes replaced, because a
// "header" that is really binary garbage should still give a readable one-line message.
std::string printable(std::string_view word) {
  std::string shown;
  for (char c : word.substr(0, 32)) {
    shown += std::isprint(static_cast<unsigned char>(c)) ? c : '?';
  }
  return word.size() > 32 ? shown + "..." : shown;
}

class HeaderParser {
 public:
  HeaderParser(std::string_view bytes, const fs::path& file) : bytes_(bytes), file_(file) {}

  PcdHeader parse() {
    std::size_t pos = 0;
    while (pos < bytes_.size()) {
      std::size_t end = bytes_.find('\n', pos);
      const std::size_t next = end == std::string_view::npos ? bytes_.size() : end + 1;
      if (end == std::string_view::npos) end = bytes_.size();
      ++line_number_;
      std::string_view line = bytes_.substr(pos, end - pos);
      pos = next;
      const std::vector<std::string_view> words = split_words(line);
      if (words.empty() || words[0].front() == '#') continue;
      if (read_line(upper(words[0]), words)) {
        header_.data_offset = pos;
        return finish();
      }
    }
    fail("no DATA line");
  }

 private:
  // Returns true on the DATA line, the header's last.
  bool read_line(const std::string& key, const std::vector<std::string_view>& words) {
    const std::vector<std::string_view> values(words.begin() + 1, words.end());
    if (key == "VERSION") {
      header_.version = values.empty() ? "" : std::string(values[0]);
    } else if (key == "FIELDS" || key == "COLUMNS") {  // COLUMNS: the v0.5 name
      if (values.empty()) fail("FIELDS is empty");
      names_.assign(values.begin(), values.end());
    } else if (key == "SIZE") {
      sizes_.clear();
      for (auto v : values) sizes_.push_back(to_size(key, v));
    } else if (key == "TYPE") {
      types_.clear();
      for (auto v : values) {
        if (v.size() != 1 || std::string_view("FIU").find(v[0]) == std::string_view::npos) {
          fail("TYPE '" + printable(v) + "' is not F, I or U");
        }
        types_.push_back(v[0]);
      }
    } else if (key == "COUNT") {
      counts_.clear();
      for (auto v : values) counts_.push_back(to_size(key, v));
    } else if (key == "WIDTH") {
      width_ = to_size(key, single(key, values));
    } else if (key == "HEIGHT") {
      header_.height = to_size(key, single(key, values));
    } else if (key == "POINTS") {
      points_ = to_size(key, single(key, values));
    } else if (key == "VIEWPOINT") {
      if (values.size() != 7) fail("VIEWPOINT needs 7 numbers (tx ty tz qw qx qy qz)");
      double v[7];
      for (int i = 0; i < 7; ++i) v[i] = to_double(key, values[i]);
      header_.viewpoint.translation = Eigen::Vector3d(v[0], v[1], v[2]);
      header_.viewpoint.rotation = Eigen::Quaterniond(v[3], v[4], v[5], v[6]);
    } else if (key == "DATA") {
      const std::string kind = upper(single(key, values));
      // "binaryscompressed": a misspelling some old writers used for binary_compressed.
      if (kind == "ASCII") {
        header_.data = PcdDataKind::ascii;
      } else if (kind == "BINARY") {
        header_.data = PcdDataKind::binary;
      } else if (kind == "BINARY_COMPRESSED" || kind == "BINARYSCOMPRESSED") {
        header_.data = PcdDataKind::binary_compressed;
      } else {
        fail("DATA '" + printable(values[0]) + "' is not ascii, binary or binary_compressed");
      }
      return true;
    } else {
      fail("unknown header line '" + printable(words[0]) + "'");
    }
    return false;
  }

  PcdHeader finish() {
    if (names_.empty()) fail("no FIELDS line");
    const std::size_t n = names_.size();
    if (sizes_.size() != n) fail("SIZE has " + std::to_string(sizes_.size()) + " entries for " + std::to_string(n) + " FIELDS");
    if (types_.size() != n) fail("TYPE has " + std::to_string(types_.size()) + " entries for " + std::to_string(n) + " FIELDS");
    if (counts_.empty()) counts_.assign(n, 1);  // COUNT is optional; it defaults to 1
    if (counts_.size() != n) fail("COUNT has " + std::to_string(counts_.size()) + " entries for " + std::to_string(n) + " FIELDS");
    if (!width_) fail("no WIDTH line");

    std::size_t offset = 0;
    for (std::size_t i = 0; i < n; ++i) {
      PcdField field{std::string(names_[i]), types_[i], sizes_[i], counts_[i], offset};
      const bool valid_size = field.type == 'F' ? (field.size == 4 || field.size == 8)
                                                : (field.size == 1 || field.size == 2 ||
                                                   field.size == 4 || field.size == 8);
      if (!valid_size) {
        fail("field '" + printable(field.name) + "' has TYPE " + field.type + " with SIZE " +
             std::to_string(field.size));
      }
      if (field.count == 0) fail("field '" + printable(field.name) + "' has COUNT 0");
      // A crafted COUNT must not wrap the record size around: every reader indexes with it.
      constexpr std::size_t kMax = std::numeric_limits<std::size_t>::max();
      if (field.count > kMax / field.size) {
        fail("field '" + printable(field.name) + "': SIZE x COUNT overflows");
      }
      if (field.bytes() > kMax - offset) fail("the point record size (the sum of SIZE x COUNT) overflows");
      offset += field.bytes();
      header_.fields.push_back(std::move(field));
    }
    header_.point_step = offset;
    header_.width = *width_;
    if (header_.height != 0 && header_.width > std::numeric_limits<std::size_t>::max() / header_.height) {
      fail("WIDTH x HEIGHT overflows");
    }
    const std::size_t expected = header_.width * header_.height;
    header_.points = points_.value_or(expected);
    if (header_.points != expected) {
      fail("POINTS " + std::to_string(header_.points) + " is not WIDTH x HEIGHT = " +
           std::to_string(expected));
    }
    return header_;
  }

  std::string_view single(const std::string& key, const std::vector<std::string_view>& values) {
    if (values.size() != 1) fail(key + " needs exactly one value");
    return values[0];
  }

  std::size_t to_size(const std::string& key, std::string_view word) {
    std::size_t value = 0;
    const auto [end, error] = std::from_chars(word.data(), word.data() + word.size(), value);
    if (error != std::errc() || end != word.data() + word.size()) {
      fail(key + " '" + printable(word) + "' is not a non-negative integer");
    }
    return value;
  }

  double to_double(const std::string& key, std::string_view word) {
    double value = 0.0;
    const auto [end, error] = std::from_chars(word.data(), word.data() + word.size(), value);
    if (error != std::errc() || end != word.data() + word.size()) {
      fail(key + " '" + printable(word) + "' is not a number");
    }
    return value;
  }

  [[noreturn]] void fail(const std::string& problem) const {
    throw FileError(file_, "bad PCD header (line " + std::to_string(line_number_) + "): " + problem);
  }

  std::string_view bytes_;
  const fs::path& file_;
  int line_number_ = 0;
  PcdHeader header_;
  std::vector<std::string_view> names_;
  std::vector<std::size_t> sizes_;
  std::vector<char> types_;
  std::vector<std::size_t> counts_;
  std::optional<std::size_t> width_;
  std::optional<std::size_t> points_;
};

}  // namespace

PcdHeader parse_pcd_header(std::string_view file_bytes, const fs::path& file) {
  return HeaderParser(file_bytes, file).parse();
}

}  // namespace dynbench
