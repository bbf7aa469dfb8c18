#include <gtest/gtest.h>

#include <fstream>

#include "data/motion_file.h"
#include "data/npy.h"
#include "test_helpers.h"
#include "util/error.h"

using namespace posegen;

namespace {

std::string npy_bytes(const std::string& header_dict, const std::string& payload, int version = 1) {
  std::string header = header_dict;
  const size_t prefix = version == 1 ? 10 : 12;
  header.append((64 - (prefix + header.size() + 1) % 64) % 64, ' ');
  header.push_back('\n');
  std::string bytes = std::string("\x93NUMPY", 6) + char(version) + char(0);
  const uint32_t length = static_cast<uint32_t>(header.size());
  bytes.push_back(char(length & 0xff));
  bytes.push_back(char((length >> 8) & 0xff));
  if (version != 1) {
    bytes.push_back(char((length >> 16) & 0xff));
    bytes.push_back(char((length >> 24) & 0xff));
  }
  return bytes + header + payload;
}

std::string doubles(std::initializer_list<double> values) {
  std::string out;
  for (double v : values) out.append(reinterpret_cast<const char*>(&v), sizeof v);
  return out;
}

void write_bytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary) << bytes;
}

// Parses `bytes` and returns the error message, or "" if it parsed.
std::string error_of(const std::string& bytes) {
  try {
    parse_npy(bytes, "case.npy");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(Npy, RoundTripsEveryDtype) {
  for (auto dtype : {torch::kFloat32, torch::kFloat64, torch::kInt64}) {
    auto tensor = torch::arange(24, torch::kFloat64).reshape({2, 3, 4}).to(dtype);
    const std::string path = test::temp_path("roundtrip.npy");
    write_npy(path, tensor);
    auto back = read_npy(path);
    EXPECT_EQ(back.scalar_type(), dtype);
    EXPECT_TRUE(torch::equal(back, tensor));
  }
  auto vector = torch::arange(5, torch::kInt64);
  write_npy(test::temp_path("vector.npy"), vector);
  EXPECT_TRUE(torch::equal(read_npy(test::temp_path("vector.npy")), vector));
}

TEST(Npy, ReadsFormatVersions1To3) {
  for (int version : {1, 2, 3}) {
    auto t = parse_npy(npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }", doubles({1.5, -2}),
                                 version),
                       "v.npy");
    EXPECT_EQ(t[0].item<double>(), 1.5);
    EXPECT_EQ(t[1].item<double>(), -2.0);
  }
}

TEST(Npy, MalformedFilesGetClearErrors) {
  const std::string good_header = "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }";
  const std::string good = npy_bytes(good_header, doubles({1, 2}));
  EXPECT_EQ(error_of(good), "");
  struct Case {
    std::string bytes, expected;
  };
  const std::vector<Case> cases = {
      {"", "bad magic"},
      {"PK\x03\x04 zip file", "bad magic"},
      {good.substr(0, 9), "truncated"},
      {good.substr(0, 40), "truncated npy header"},
      {good.substr(0, good.size() - 3), "truncated data"},
      {good + "xx", "after the array data"},
      {npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }", doubles({1, 2}), 7), "version"},
      {npy_bytes("{'descr': '<f8', 'fortran_order': True, 'shape': (2,), }", doubles({1, 2})), "Fortran"},
      {npy_bytes("{'descr': '>f8', 'fortran_order': False, 'shape': (2,), }", doubles({1, 2})), "big-endian"},
      {npy_bytes("{'descr': '<c16', 'fortran_order': False, 'shape': (1,), }", doubles({1, 2})), "unsupported dtype"},
      {npy_bytes("{'descr': '<U4', 'fortran_order': False, 'shape': (1,), }", doubles({1, 2})), "unsupported dtype"},
      {npy_bytes("{'descr': '<f8', 'shape': (2,), }", doubles({1, 2})), "needs descr"},
      {npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (2,, }", doubles({1, 2})), "bad"},
      {npy_bytes("{'descr': '<f8' 'fortran_order': False}", doubles({1, 2})), "expected ','"},
      {npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (99999999999999999999,), }", ""), "too large"},
      {npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (4294967296, 4294967296), }", ""), "too large"},
      {npy_bytes(good_header, doubles({1, std::nan("")})), "NaN or Inf"},
      {npy_bytes(good_header, doubles({HUGE_VAL, 1})), "NaN or Inf"},
  };
  for (const auto& c : cases) {
    const std::string message = error_of(c.bytes);
    EXPECT_NE(message.find("case.npy: "), std::string::npos) << "no file name in: " << message;
    EXPECT_NE(message.find(c.expected), std::string::npos) << "expected '" << c.expected << "' in: " << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << "not one line: " << message;
  }
}

TEST(Npy, WrongShapeForAMotionFileIsAClearError) {
  const std::string path = test::temp_path("wrong_shape.npy");
  write_npy(path, torch::zeros({10, 5}));
  try {
    read_motion_array(path, humanact12_skeleton());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("(10, 5)"), std::string::npos);
  }
}

TEST(Npy, CommandLineReportsBadFilesInOneLineAndFails) {
  const std::string nan_path = test::temp_path("nan_motion.npy");
  write_bytes(nan_path, npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (1, 72), }",
                                  std::string(71 * 8, '\0') + doubles({std::nan("")})));
  const std::string truncated = test::temp_path("truncated.npy");
  write_npy(truncated, torch::zeros({4, 72}));
  {
    std::string bytes = read_file(truncated);
    write_bytes(truncated, bytes.substr(0, bytes.size() - 10));
  }
  const std::string fortran = test::temp_path("fortran.npy");
  write_bytes(fortran, npy_bytes("{'descr': '<f8', 'fortran_order': True, 'shape': (1, 72), }", std::string(72 * 8, '\0')));
  const std::string ints = test::temp_path("ints.npy");
  write_npy(ints, torch::zeros({3, 72}, torch::kInt64));
  const std::string wrong = test::temp_path("wrong.npy");
  write_npy(wrong, torch::zeros({3, 70}));
  for (const std::string& path : {nan_path, truncated, fortran, ints, wrong}) {
    auto result = test::run_posegen("convert " + path + " --to lie --out " + test::temp_path("out.npy"));
    EXPECT_NE(result.exit_code, 0) << path;
    EXPECT_NE(result.output.find(path), std::string::npos) << result.output;
    EXPECT_EQ(std::count(result.output.begin(), result.output.end(), '\n'), 1) << result.output;
    EXPECT_EQ(result.output.find("terminate"), std::string::npos) << result.output;
  }
}

TEST(Npy, WritesAreAtomic) {
  const std::string path = test::temp_path("atomic.npy");
  write_npy(path, torch::ones({3}));
  // A failing write (unsupported dtype) must leave the old file untouched and no temp file.
  EXPECT_THROW(write_npy(path, torch::ones({3}, torch::kInt16)), Error);
  EXPECT_TRUE(torch::equal(read_npy(path), torch::ones({3})));
  EXPECT_THROW(write_npy("/nonexistent-dir/x.npy", torch::ones({3})), Error);
}
