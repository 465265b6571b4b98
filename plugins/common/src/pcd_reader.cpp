// Reading PCD data: any field set, of which x, y, z (and intensity, when present) are kept.
#include <cerrno>
#include <charconv>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include "dynbench/file_error.hpp"
#include "dynbench/lzf.hpp"
#include "dynbench/pcd_io.hpp"

namespace dynbench {

namespace fs = std::filesystem;

namespace {

// Calls `visit(T{})` with a value of the C++ type that stores `field`; the loops that read a
// field are instantiated once per type, so there is no per-value dispatch.
template <typename Visit>
void with_field_type(const PcdField& field, Visit&& visit) {
  switch (field.type) {
    case 'F': return field.size == 4 ? visit(float{}) : visit(double{});
    case 'I':
      switch (field.size) {
        case 1: return visit(std::int8_t{});
        case 2: return visit(std::int16_t{});
        case 4: return visit(std::int32_t{});
        default: return visit(std::int64_t{});
      }
    default:
      switch (field.size) {
        case 1: return visit(std::uint8_t{});
        case 2: return visit(std::uint16_t{});
        case 4: return visit(std::uint32_t{});
        default: return visit(std::uint64_t{});
      }
  }
}

// A stored value as float. A finite double beyond float's range is undefined behaviour to cast,
// so it becomes the infinity of its sign (what IEEE rounding gives): a non-finite coordinate,
// which every method treats as such. Integers of any width are in float's range.
template <typename T>
float to_float(T v) {
  if constexpr (std::is_same_v<T, double>) {
    constexpr double kMax = std::numeric_limits<float>::max();
    if (v > kMax) return std::numeric_limits<float>::infinity();
    if (v < -kMax) return -std::numeric_limits<float>::infinity();
  }
  return static_cast<float>(v);
}

// Reads `n` values spaced `stride` bytes apart into `store(i, value)`. memcpy: the values are
// unaligned; PCD is little-endian, like every host this builds for.
template <typename Store>
void read_field(const unsigned char* first, std::size_t stride, std::size_t n, const PcdField& field,
                Store&& store) {
  with_field_type(field, [&](auto type) {
    using T = decltype(type);
    const unsigned char* value = first;
    for (std::size_t i = 0; i < n; ++i, value += stride) {
      T v;
      std::memcpy(&v, value, sizeof v);
      store(i, to_float(v));
    }
  });
}

// The fields a PointCloud is made of, located in the header.
struct WantedFields {
  const PcdField* x;
  const PcdField* y;
  const PcdField* z;
  const PcdField* intensity;  // nullptr when absent
};

WantedFields find_wanted_fields(const PcdHeader& header, const fs::path& file) {
  WantedFields wanted{};
  const PcdField** slots[] = {&wanted.x, &wanted.y, &wanted.z};
  const char* names[] = {"x", "y", "z"};
  for (int i = 0; i < 3; ++i) {
    const PcdField* field = header.find(names[i]);
    if (field == nullptr) throw FileError(file, std::string("no '") + names[i] + "' field");
    if (field->count != 1) {
      throw FileError(file, std::string("field '") + names[i] + "' has COUNT " +
                                std::to_string(field->count) + "; it must be 1");
    }
    *slots[i] = field;
  }
  const PcdField* intensity = header.find("intensity");
  wanted.intensity = intensity != nullptr && intensity->count == 1 ? intensity : nullptr;
  return wanted;
}

std::size_t checked_product(std::size_t a, std::size_t b, const fs::path& file) {
  if (b != 0 && a > std::numeric_limits<std::size_t>::max() / b) {
    throw FileError(file, "bad PCD header: the data size overflows");
  }
  return a * b;
}

// Where field values live in an uncompressed buffer. `binary` stores point records one after
// the other; `binary_compressed` (once decompressed) stores all values of the first field, then
// all of the second, ... (each point's COUNT elements of a field stay together, as PCL writes).
struct FieldLocator {
  bool field_major;
  std::size_t points;
  std::size_t point_step;

  std::size_t base(const PcdField& field) const {
    return field_major ? points * field.offset : field.offset;
  }
  std::size_t stride(const PcdField& field) const {
    return field_major ? field.bytes() : point_step;
  }
};

// Called only once the data is known to hold `points` points, so that a header that lies about
// POINTS gives a "truncated" error rather than a huge allocation.
void allocate(PointCloud& cloud, std::size_t points, const WantedFields& wanted) {
  cloud.points.resize(points);
  if (wanted.intensity != nullptr) cloud.intensity.resize(points);
}

void decode_buffer(const unsigned char* data, const FieldLocator& locator,
                   const WantedFields& wanted, PointCloud& cloud) {
  const std::size_t n = locator.points;
  const PcdField* axes[] = {wanted.x, wanted.y, wanted.z};
  for (int axis = 0; axis < 3; ++axis) {
    const PcdField& field = *axes[axis];
    read_field(data + locator.base(field), locator.stride(field), n, field,
               [&](std::size_t i, float v) { cloud.points[i][axis] = v; });
  }
  if (wanted.intensity != nullptr) {
    const PcdField& field = *wanted.intensity;
    read_field(data + locator.base(field), locator.stride(field), n, field,
               [&](std::size_t i, float v) { cloud.intensity[i] = v; });
  }
}

void read_binary(std::string_view data, const PcdHeader& header, const WantedFields& wanted,
                 PointCloud& cloud, const fs::path& file) {
  const std::size_t needed = checked_product(header.points, header.point_step, file);
  if (data.size() < needed) {
    throw FileError(file, "truncated: binary data holds " + std::to_string(data.size()) +
                              " bytes, the header needs " + std::to_string(needed));
  }
  allocate(cloud, header.points, wanted);
  decode_buffer(reinterpret_cast<const unsigned char*>(data.data()),
                FieldLocator{false, header.points, header.point_step}, wanted, cloud);
}

std::uint32_t read_u32(const char* bytes) {
  std::uint32_t value;
  std::memcpy(&value, bytes, sizeof value);
  return value;
}

void read_binary_compressed(std::string_view data, const PcdHeader& header,
                            const WantedFields& wanted, PointCloud& cloud, const fs::path& file) {
  if (header.points == 0) return;  // writers put no size words after an empty cloud's header
  if (data.size() < 8) {
    throw FileError(file, "truncated: binary_compressed data has no size words");
  }
  const std::size_t compressed_size = read_u32(data.data());
  const std::size_t uncompressed_size = read_u32(data.data() + 4);
  const std::size_t expected = checked_product(header.points, header.point_step, file);
  if (uncompressed_size != expected) {
    throw FileError(file, "binary_compressed data: uncompressed size " +
                              std::to_string(uncompressed_size) + " is not POINTS x point size = " +
                              std::to_string(expected));
  }
  if (data.size() - 8 < compressed_size) {
    throw FileError(file, "truncated: binary_compressed data holds " +
                              std::to_string(data.size() - 8) + " compressed bytes, the header says " +
                              std::to_string(compressed_size));
  }
  allocate(cloud, header.points, wanted);
  std::vector<std::uint8_t> buffer(uncompressed_size);
  std::size_t written = 0;
  try {
    written = lzf_decompress(reinterpret_cast<const std::uint8_t*>(data.data() + 8),
                             compressed_size, buffer.data(), buffer.size());
  } catch (const LzfError& error) {
    throw FileError(file, std::string("binary_compressed data: ") + error.what());
  }
  if (written != uncompressed_size) {
    throw FileError(file, "binary_compressed data: corrupt LZF stream: it decompresses to " +
                              std::to_string(written) + " bytes, not " +
                              std::to_string(uncompressed_size));
  }
  decode_buffer(buffer.data(), FieldLocator{true, header.points, header.point_step}, wanted, cloud);
}

void read_ascii(std::string_view data, const PcdHeader& header, const WantedFields& wanted,
                PointCloud& cloud, const fs::path& file) {
  // Column of each wanted field: fields with COUNT > 1 take several columns.
  std::size_t columns = 0;
  std::size_t column_of[4] = {0, 0, 0, 0};
  const PcdField* wanted_fields[] = {wanted.x, wanted.y, wanted.z, wanted.intensity};
  for (const PcdField& field : header.fields) {
    for (int k = 0; k < 4; ++k) {
      if (wanted_fields[k] == &field) column_of[k] = columns;
    }
    columns += field.count;
  }
  const int kept = wanted.intensity != nullptr ? 4 : 3;
  // Every point takes at least two bytes (a digit and a separator) per column.
  if (header.points > data.size() / (2 * columns) + 1) {
    throw FileError(file, "truncated: ascii data of " + std::to_string(data.size()) +
                              " bytes cannot hold the " + std::to_string(header.points) +
                              " points the header says");
  }
  allocate(cloud, header.points, wanted);

  std::size_t pos = 0;
  std::size_t point = 0;
  std::vector<std::string_view> words;
  words.reserve(columns);
  while (point < header.points && pos < data.size()) {
    std::size_t end = data.find('\n', pos);
    if (end == std::string_view::npos) end = data.size();
    const std::string_view line = data.substr(pos, end - pos);
    pos = end + 1;
    words.clear();
    for (std::size_t i = 0; i < line.size();) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      const std::size_t start = i;
      while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
      if (i > start) words.push_back(line.substr(start, i - start));
    }
    if (words.empty()) continue;
    if (words.size() != columns) {
      throw FileError(file, "ascii point " + std::to_string(point) + ": " +
                                std::to_string(words.size()) + " values, the header has " +
                                std::to_string(columns) + " columns");
    }
    for (int k = 0; k < kept; ++k) {
      const std::string_view word = words[column_of[k]];
      double value = 0.0;
      const auto [stop, error] = std::from_chars(word.data(), word.data() + word.size(), value);
      if (error != std::errc() || stop != word.data() + word.size()) {
        throw FileError(file, "ascii point " + std::to_string(point) + ": '" +
                                  std::string(word.substr(0, 32)) + "' is not a number");
      }
      if (k < 3) {
        cloud.points[point][k] = to_float(value);
      } else {
        cloud.intensity[point] = to_float(value);
      }
    }
    ++point;
  }
  if (point < header.points) {
    throw FileError(file, "truncated: ascii data holds " + std::to_string(point) +
                              " points, the header says " + std::to_string(header.points));
  }
}

}  // namespace

PcdFile parse_pcd(std::string_view file_bytes, const fs::path& file) {
  PcdFile result;
  result.header = parse_pcd_header(file_bytes, file);
  const PcdHeader& header = result.header;
  const WantedFields wanted = find_wanted_fields(header, file);
  const std::string_view data = file_bytes.substr(header.data_offset);

  switch (header.data) {
    case PcdDataKind::ascii: read_ascii(data, header, wanted, result.cloud, file); break;
    case PcdDataKind::binary: read_binary(data, header, wanted, result.cloud, file); break;
    case PcdDataKind::binary_compressed:
      read_binary_compressed(data, header, wanted, result.cloud, file);
      break;
  }
  return result;
}

PcdFile read_pcd(const fs::path& file) {
  std::error_code error;
  if (!fs::is_regular_file(file, error)) {
    throw FileError(file, fs::exists(file, error) ? "not a regular file" : "no such file");
  }
  std::ifstream stream(file, std::ios::binary | std::ios::ate);
  if (!stream) throw FileError(file, std::string("cannot open: ") + std::strerror(errno));
  // One read of the whole file: byte-wise stream iteration costs more than the parsing.
  std::string bytes(static_cast<std::size_t>(stream.tellg()), '\0');
  stream.seekg(0);
  if (!stream.read(bytes.data(), static_cast<std::streamsize>(bytes.size()))) {
    throw FileError(file, std::string("cannot read: ") + std::strerror(errno));
  }
  return parse_pcd(bytes, file);
}

}  // namespace dynbench
