#include <gtest/gtest.h>

#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

#include "dynbench/file_error.hpp"
#include "dynbench/pcd_io.hpp"
#include "dynbench/sequence.hpp"
#include "temp_dir.hpp"

namespace {

using namespace dynbench;

// Three points with fields around x y z that the reader must skip correctly: a padding field,
// an unsigned short, a COUNT-2 double field.
const char* kFields =
    "FIELDS ring x _ y z intensity normal\n"
    "SIZE 2 4 1 4 4 4 8\n"
    "TYPE U F U F F F F\n"
    "COUNT 1 1 3 1 1 1 2\n";
constexpr std::size_t kPointStep = 2 + 4 + 3 + 4 + 4 + 4 + 16;

struct Row {
  std::uint16_t ring;
  float x;
  float y;
  float z;
  float intensity;
  double normal[2];
};

const std::vector<Row> kRows = {
    {7, 1.5f, -2.25f, 0.125f, 10.0f, {0.5, -0.5}},
    {8, 100.0f, 200.5f, -3.0f, 0.0f, {1.0, 2.0}},
    {9, -0.0625f, 4.0f, 1e-3f, 255.0f, {3.0, 4.0}},
};

std::string header(const std::string& data_kind, std::size_t points = kRows.size()) {
  return "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\n" + std::string(kFields) +
         "WIDTH " + std::to_string(points) + "\nHEIGHT 1\nVIEWPOINT 1 2 3 0 0 0 1\nPOINTS " +
         std::to_string(points) + "\nDATA " + data_kind + "\n";
}

template <typename T>
void append(std::string& out, const T& value) {
  out.append(reinterpret_cast<const char*>(&value), sizeof value);
}

// The point records one after another, as `DATA binary` stores them.
std::string records() {
  std::string out;
  for (const Row& r : kRows) {
    append(out, r.ring);
    append(out, r.x);
    out.append(3, '\x55');
    append(out, r.y);
    append(out, r.z);
    append(out, r.intensity);
    append(out, r.normal);
  }
  return out;
}

// Field by field, as `DATA binary_compressed` stores them once decompressed.
std::string field_major() {
  std::string out;
  for (const Row& r : kRows) append(out, r.ring);
  for (const Row& r : kRows) append(out, r.x);
  for (std::size_t i = 0; i < kRows.size(); ++i) out.append(3, '\x55');
  for (const Row& r : kRows) append(out, r.y);
  for (const Row& r : kRows) append(out, r.z);
  for (const Row& r : kRows) append(out, r.intensity);
  for (const Row& r : kRows) append(out, r.normal);
  return out;
}

// A valid LZF stream made of literal runs only (at most 32 bytes each).
std::string lzf_literals(const std::string& bytes) {
  std::string out;
  for (std::size_t i = 0; i < bytes.size(); i += 32) {
    const std::size_t n = std::min<std::size_t>(32, bytes.size() - i);
    out += static_cast<char>(n - 1);
    out += bytes.substr(i, n);
  }
  return out;
}

std::string compressed_data(const std::string& stream, std::uint32_t uncompressed) {
  std::string out;
  append(out, static_cast<std::uint32_t>(stream.size()));
  append(out, uncompressed);
  return out + stream;
}

void expect_rows(const PcdFile& pcd) {
  ASSERT_EQ(pcd.cloud.size(), kRows.size());
  ASSERT_TRUE(pcd.cloud.has_intensity());
  for (std::size_t i = 0; i < kRows.size(); ++i) {
    EXPECT_EQ(pcd.cloud.points[i], Eigen::Vector3f(kRows[i].x, kRows[i].y, kRows[i].z)) << i;
    EXPECT_EQ(pcd.cloud.intensity[i], kRows[i].intensity) << i;
  }
  EXPECT_EQ(pcd.header.point_step, kPointStep);
  EXPECT_EQ(pcd.header.viewpoint.translation, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(pcd.header.viewpoint.rotation.coeffs(), Eigen::Vector4d(0, 0, 1, 0));  // x y z w
}

std::string error_of(const std::string& bytes) {
  try {
    parse_pcd(bytes, "scan.pcd");
  } catch (const FileError& error) {
    EXPECT_EQ(error.file(), "scan.pcd");
    return error.problem();
  }
  ADD_FAILURE() << "no FileError";
  return "";
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(PcdRead, Binary) { expect_rows(parse_pcd(header("binary") + records(), "scan.pcd")); }

TEST(PcdRead, BinaryCompressed) {
  const std::string data = field_major();
  expect_rows(parse_pcd(header("binary_compressed") +
                            compressed_data(lzf_literals(data), data.size()),
                        "scan.pcd"));
}

TEST(PcdRead, Ascii) {
  std::string text = header("ascii");
  for (const Row& r : kRows) {
    char line[256];
    std::snprintf(line, sizeof line, "%u %.9g 1 2 3 %.9g %.9g %.9g %.17g %.17g\n", static_cast<unsigned>(r.ring), r.x,
                  r.y, r.z, r.intensity, r.normal[0], r.normal[1]);
    text += line;
  }
  expect_rows(parse_pcd(text, "scan.pcd"));
}

TEST(PcdRead, DoubleCoordinatesAndNoIntensity) {
  std::string text =
      "VERSION .7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n";
  for (double v : {0.5, -1.25, 3.0}) append(text, v);
  const PcdFile pcd = parse_pcd(text, "scan.pcd");
  ASSERT_EQ(pcd.cloud.size(), 1u);
  EXPECT_FALSE(pcd.cloud.has_intensity());
  EXPECT_EQ(pcd.cloud.points[0], Eigen::Vector3f(0.5f, -1.25f, 3.0f));
  EXPECT_EQ(pcd.header.viewpoint.rotation.w(), 1.0);  // default VIEWPOINT: identity
}

TEST(PcdRead, EmptyCloud) {
  EXPECT_EQ(parse_pcd(header("binary_compressed", 0), "scan.pcd").cloud.size(), 0u);
  EXPECT_EQ(parse_pcd(header("ascii", 0), "scan.pcd").cloud.size(), 0u);
}

TEST(PcdRead, TruncatedBinary) {
  std::string data = records();
  data.pop_back();
  EXPECT_PRED2(contains, error_of(header("binary") + data), "truncated");
}

TEST(PcdRead, TruncatedAscii) {
  EXPECT_PRED2(contains, error_of(header("ascii") + "7 1 1 2 3 1 1 1 0 0\n"), "truncated");
}

TEST(PcdRead, TruncatedCompressed) {
  const std::string data = field_major();
  std::string bytes = header("binary_compressed") + compressed_data(lzf_literals(data), data.size());
  bytes.resize(bytes.size() - 5);
  EXPECT_PRED2(contains, error_of(bytes), "truncated");
  EXPECT_PRED2(contains, error_of(header("binary_compressed") + "abc"), "truncated");
}

TEST(PcdRead, CorruptLzf) {
  const std::string data = field_major();
  std::string stream = lzf_literals(data);
  stream[0] = '\x3f';  // now a back-reference to before the start of the output
  EXPECT_PRED2(contains, error_of(header("binary_compressed") + compressed_data(stream, data.size())),
               "corrupt LZF");
  // A stream that ends early decompresses to fewer bytes than the header says.
  EXPECT_PRED2(contains,
               error_of(header("binary_compressed") +
                        compressed_data(lzf_literals(data.substr(0, 40)), data.size())),
               "corrupt LZF");
}

TEST(PcdRead, WrongUncompressedSize) {
  const std::string data = field_major();
  EXPECT_PRED2(contains,
               error_of(header("binary_compressed") + compressed_data(lzf_literals(data), 12)),
               "uncompressed size");
}

TEST(PcdRead, BadHeaders) {
  EXPECT_PRED2(contains, error_of("VERSION 0.7\nFIELDS x y z\n"), "no DATA line");
  EXPECT_PRED2(contains, error_of("\x89PNG\r\n"), "unknown header line");
  EXPECT_PRED2(contains,
               error_of("FIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA binary\n"),
               "SIZE has 2 entries");
  EXPECT_PRED2(contains,
               error_of("FIELDS x y z\nSIZE 4 4 4\nTYPE F F Q\nWIDTH 1\nDATA binary\n"),
               "TYPE 'Q'");
  EXPECT_PRED2(contains,
               error_of("FIELDS x y z\nSIZE 4 4 3\nTYPE F F F\nWIDTH 1\nDATA binary\n"),
               "SIZE 3");
  EXPECT_PRED2(contains,
               error_of("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 2\nPOINTS 3\nDATA binary\n"),
               "POINTS 3");
  EXPECT_PRED2(contains,
               error_of("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 1\nDATA lz4\n"), "DATA 'lz4'");
  EXPECT_PRED2(contains,
               error_of("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH abc\nDATA binary\n"),
               "WIDTH 'abc'");
}

TEST(PcdRead, CraftedCountsCannotWrapTheRecordSize) {
  // 8 x 2^61 is 2^64: a record size of 0 once wrapped.
  EXPECT_PRED2(contains,
               error_of("FIELDS x y z pad\nSIZE 4 4 4 8\nTYPE F F F F\nCOUNT 1 1 1 2305843009213693952\n"
                        "WIDTH 1\nDATA binary\n" + std::string(12, '\0')),
               "field 'pad': SIZE x COUNT overflows");
  // 12 + (2^64 - 3) wraps to 9, and in ascii the column count to 0 (a division by zero).
  const std::string wraps = "FIELDS x y z pad\nSIZE 4 4 4 1\nTYPE F F F U\nCOUNT 1 1 1 18446744073709551613\n"
                            "WIDTH 1\nDATA ";
  EXPECT_PRED2(contains, error_of(wraps + "ascii\n1 2 3\n"), "the point record size");
  EXPECT_PRED2(contains, error_of(wraps + "binary\n" + std::string(12, '\0')), "overflows");
}

TEST(PcdRead, AsciiValuesBeyondFloatBecomeInfinities) {
  const PcdFile file = parse_pcd("FIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nWIDTH 1\nDATA ascii\n1e300 -1e300 2\n", "a.pcd");
  EXPECT_EQ(file.cloud.points[0].x(), std::numeric_limits<float>::infinity());
  EXPECT_EQ(file.cloud.points[0].y(), -std::numeric_limits<float>::infinity());
  EXPECT_EQ(file.cloud.points[0].z(), 2.0f);
}

TEST(PcdRead, BinaryDoublesBeyondFloatBecomeInfinities) {
  double values[3] = {1e300, -1e300, 0.5};
  std::string data(reinterpret_cast<const char*>(values), sizeof values);
  const PcdFile file = parse_pcd("FIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nWIDTH 1\nDATA binary\n" + data, "b.pcd");
  EXPECT_EQ(file.cloud.points[0].x(), std::numeric_limits<float>::infinity());
  EXPECT_EQ(file.cloud.points[0].y(), -std::numeric_limits<float>::infinity());
  EXPECT_EQ(file.cloud.points[0].z(), 0.5f);
}

TEST(PcdRead, NoXyz) {
  EXPECT_PRED2(contains, error_of("FIELDS x y\nSIZE 4 4\nTYPE F F\nWIDTH 0\nDATA binary\n"),
               "no 'z' field");
}

TEST(PcdRead, LyingHeaderIsTruncatedNotOutOfMemory) {
  EXPECT_PRED2(contains,
               error_of("FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 100000000000\nDATA ascii\n1 2 3\n"),
               "truncated");
}

TEST(PcdFileIo, WriteThenReadRoundTrips) {
  TempDir dir;
  PointCloud cloud;
  cloud.points = {{1.f, 2.f, 3.f}, {-4.5f, 5.25f, 1e-7f}};
  cloud.intensity = {0.5f, 9.f};
  Viewpoint viewpoint;
  viewpoint.translation = {0.1, -2.0, 1.73};
  viewpoint.rotation = Eigen::Quaterniond(0.9238795325112867, 0, 0, 0.3826834323650898);
  write_pcd(dir.path() / "out.pcd", cloud, viewpoint);

  const PcdFile back = read_pcd(dir.path() / "out.pcd");
  EXPECT_EQ(back.header.data, PcdDataKind::binary);
  EXPECT_EQ(back.cloud.points, cloud.points);
  EXPECT_EQ(back.cloud.intensity, cloud.intensity);
  EXPECT_EQ(back.header.viewpoint.translation, viewpoint.translation);
  EXPECT_EQ(back.header.viewpoint.rotation.coeffs(), viewpoint.rotation.coeffs());
  // No temporary file left behind.
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir.path()),
                          std::filesystem::directory_iterator()),
            1);
}

TEST(PcdFileIo, MissingFileNamesIt) {
  try {
    read_pcd("/nonexistent/scan.pcd");
    FAIL() << "no FileError";
  } catch (const FileError& error) {
    EXPECT_EQ(error.file(), "/nonexistent/scan.pcd");
    EXPECT_EQ(error.problem(), "no such file");
  }
}

void write_bytes(const std::filesystem::path& file, const std::string& bytes) {
  std::ofstream(file, std::ios::binary) << bytes;
}

TEST(Sequence, ReadsScansInNameOrderAndNeverTheGroundTruth) {
  TempDir dir;
  std::filesystem::create_directory(dir.path() / "pcd");
  PointCloud a, b;
  a.points = {{1, 1, 1}};
  b.points = {{2, 2, 2}, {3, 3, 3}};
  Viewpoint pose_b;
  pose_b.translation = {5, 0, 0};
  write_pcd(dir.path() / "pcd" / "000010.pcd", b, pose_b);
  write_pcd(dir.path() / "pcd" / "000009.pcd", a);
  write_bytes(dir.path() / "pcd" / "notes.txt", "not a scan");
  write_bytes(dir.path() / "gt_cloud.pcd", "garbage: reading this would throw");

  const Sequence sequence = read_sequence(dir.path());
  ASSERT_EQ(sequence.scans.size(), 2u);
  EXPECT_EQ(sequence.scans[0].file.filename(), "000009.pcd");
  EXPECT_EQ(sequence.scans[1].cloud.points, b.points);
  EXPECT_EQ(sequence.scans[1].sensor_pose().translation(), Eigen::Vector3d(5, 0, 0));
  EXPECT_EQ(sequence.point_count(), 3u);
  EXPECT_FALSE(read_raw_map(dir.path()).has_value());

  write_pcd(dir.path() / "raw_map.pcd", b);
  ASSERT_TRUE(read_raw_map(dir.path()).has_value());
  EXPECT_EQ(read_raw_map(dir.path())->size(), 2u);
}

TEST(Sequence, ScanPoseMustBeAUnitQuaternion) {
  TempDir dir;
  std::filesystem::create_directory(dir.path() / "pcd");
  PointCloud cloud;
  cloud.points = {{1, 1, 1}};
  Viewpoint zero;
  zero.rotation = Eigen::Quaterniond(0, 0, 0, 0);
  write_pcd(dir.path() / "pcd" / "000000.pcd", cloud, zero);
  try {
    read_sequence(dir.path());
    FAIL() << "no FileError";
  } catch (const FileError& error) {
    EXPECT_EQ(error.file(), dir.path() / "pcd" / "000000.pcd");
    EXPECT_PRED2(contains, error.problem(), "not a unit quaternion");
  }
}

TEST(Sequence, MissingFoldersAreNamed) {
  TempDir dir;
  EXPECT_THROW(read_sequence(dir.path() / "nope"), FileError);
  try {
    read_sequence(dir.path());
    FAIL() << "no FileError";
  } catch (const FileError& error) {
    EXPECT_EQ(error.file(), dir.path() / "pcd");
  }
  std::filesystem::create_directory(dir.path() / "pcd");
  EXPECT_THROW(read_sequence(dir.path()), FileError);  // no scans
}

}  // namespace
