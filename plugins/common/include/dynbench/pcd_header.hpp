// The text header of a PCD file (v0.5 - v0.7), parsed and checked.
#pragma once

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "dynbench/point_cloud.hpp"

namespace dynbench {

enum class PcdDataKind { ascii, binary, binary_compressed };

struct PcdField {
  std::string name;
  char type = 'F';         // 'F' float, 'I' signed, 'U' unsigned
  std::size_t size = 4;    // bytes per element
  std::size_t count = 1;   // elements per point
  std::size_t offset = 0;  // byte offset within one point record (binary layout)

  // parse_pcd_header() has checked that this and the record's sum of them do not overflow.
  std::size_t bytes() const noexcept { return size * count; }
};

struct PcdHeader {
  std::string version;
  std::vector<PcdField> fields;
  std::size_t width = 0;
  std::size_t height = 1;
  std::size_t points = 0;
  Viewpoint viewpoint;
  PcdDataKind data = PcdDataKind::binary;
  std::size_t point_step = 0;   // bytes per point record: the sum of the fields' bytes()
  std::size_t data_offset = 0;  // where the data starts, in bytes from the start of the file

  // The field called `name`, or nullptr.
  const PcdField* find(std::string_view name) const noexcept;
};

// Parses the header at the start of `file_bytes`; `file` names the file in errors (FileError).
PcdHeader parse_pcd_header(std::string_view file_bytes, const std::filesystem::path& file);

}  // namespace dynbench
