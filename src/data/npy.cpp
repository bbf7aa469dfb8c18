#include "data/npy.h"

#include <cctype>
#include <cstring>
#include <sstream>

#include "util/error.h"
#include "util/files.h"

namespace posegen {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr size_t kMagicSize = 6;
// Refuse arrays larger than this before allocating: a hostile header must not
// make us reserve terabytes.
constexpr uint64_t kMaxElements = uint64_t(1) << 34;

struct Header {
  std::string descr;
  bool fortran_order = false;
  bool has_fortran = false;
  std::vector<int64_t> shape;
  bool has_shape = false;
};

// A tiny parser for the Python dict literal that NumPy writes as the header.
class HeaderParser {
 public:
  HeaderParser(const std::string& text, const std::string& source) : text_(text), source_(source) {}

  Header parse() {
    Header header;
    expect('{');
    while (true) {
      skip_space();
      if (peek() == '}') break;
      const std::string key = parse_string();
      expect(':');
      skip_space();
      if (key == "descr") {
        header.descr = parse_string();
      } else if (key == "fortran_order") {
        header.fortran_order = parse_bool();
        header.has_fortran = true;
      } else if (key == "shape") {
        header.shape = parse_shape();
        header.has_shape = true;
      } else {
        fail(source_, "bad npy header: unexpected key '" + key + "'");
      }
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() == '}') break;
      fail(source_, "bad npy header: expected ',' or '}'");
    }
    if (header.descr.empty() || !header.has_fortran || !header.has_shape)
      fail(source_, "bad npy header: needs descr, fortran_order and shape");
    return header;
  }

 private:
  char peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  void skip_space() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
  }
  void expect(char c) {
    skip_space();
    if (peek() != c) fail(source_, std::string("bad npy header: expected '") + c + "'");
    ++pos_;
  }
  std::string parse_string() {
    skip_space();
    const char quote = peek();
    if (quote != '\'' && quote != '"') fail(source_, "bad npy header: expected a quoted string");
    const size_t end = text_.find(quote, pos_ + 1);
    if (end == std::string::npos) fail(source_, "bad npy header: unterminated string");
    std::string value = text_.substr(pos_ + 1, end - pos_ - 1);
    pos_ = end + 1;
    return value;
  }
  bool parse_bool() {
    if (text_.compare(pos_, 4, "True") == 0) {
      pos_ += 4;
      return true;
    }
    if (text_.compare(pos_, 5, "False") == 0) {
      pos_ += 5;
      return false;
    }
    fail(source_, "bad npy header: fortran_order must be True or False");
  }
  std::vector<int64_t> parse_shape() {
    expect('(');
    std::vector<int64_t> shape;
    while (true) {
      skip_space();
      if (peek() == ')') {
        ++pos_;
        return shape;
      }
      if (!std::isdigit(static_cast<unsigned char>(peek()))) fail(source_, "bad npy header: bad shape");
      uint64_t value = 0;
      while (std::isdigit(static_cast<unsigned char>(peek()))) {
        value = value * 10 + static_cast<uint64_t>(peek() - '0');
        if (value > kMaxElements) fail(source_, "bad npy header: dimension too large");
        ++pos_;
      }
      shape.push_back(static_cast<int64_t>(value));
      if (shape.size() > 16) fail(source_, "bad npy header: too many dimensions");
      skip_space();
      if (peek() == ',') ++pos_;
    }
  }

  const std::string& text_;
  const std::string& source_;
  size_t pos_ = 0;
};

uint32_t read_little_endian(const std::string& bytes, size_t offset, size_t width) {
  uint32_t value = 0;
  for (size_t i = 0; i < width; ++i) value |= uint32_t(static_cast<unsigned char>(bytes[offset + i])) << (8 * i);
  return value;
}

}  // namespace

std::string shape_string(at::IntArrayRef shape) {
  std::ostringstream out;
  out << "(";
  for (size_t i = 0; i < shape.size(); ++i) out << (i ? ", " : "") << shape[i];
  out << ")";
  return out.str();
}

torch::Tensor parse_npy(const std::string& bytes, const std::string& source) {
  if (bytes.size() < kMagicSize || std::memcmp(bytes.data(), kMagic, kMagicSize) != 0)
    fail(source, "not an npy file (bad magic)");
  if (bytes.size() < kMagicSize + 4) fail(source, "truncated npy header");
  const int major = static_cast<unsigned char>(bytes[6]);
  if (major < 1 || major > 3) fail(source, "unsupported npy format version " + std::to_string(major));
  const size_t length_width = major == 1 ? 2 : 4;
  const size_t header_start = 8 + length_width;
  if (bytes.size() < header_start) fail(source, "truncated npy header");
  const uint64_t header_length = read_little_endian(bytes, 8, length_width);
  if (bytes.size() < header_start + header_length) fail(source, "truncated npy header");
  const std::string header_text = bytes.substr(header_start, header_length);
  const Header header = HeaderParser(header_text, source).parse();

  if (header.fortran_order) fail(source, "Fortran-order arrays are not supported (save with C order)");
  const std::string& descr = header.descr;
  if (descr.size() < 3) fail(source, "bad dtype '" + descr + "'");
  if (descr[0] == '>') fail(source, "big-endian dtype '" + descr + "' is not supported");
  if (descr[0] != '<' && descr[0] != '|' && descr[0] != '=')
    fail(source, "bad dtype '" + descr + "'");
  const std::string kind = descr.substr(1);
  torch::Dtype dtype;
  size_t item_size;
  if (kind == "f8") {
    dtype = torch::kFloat64, item_size = 8;
  } else if (kind == "f4") {
    dtype = torch::kFloat32, item_size = 4;
  } else if (kind == "i8") {
    dtype = torch::kInt64, item_size = 8;
  } else if (kind == "i4") {
    dtype = torch::kInt32, item_size = 4;
  } else {
    fail(source, "unsupported dtype '" + descr + "' (need float32, float64, int32 or int64)");
  }

  uint64_t count = 1;
  for (int64_t dim : header.shape) {
    if (dim != 0 && count > kMaxElements / static_cast<uint64_t>(dim)) fail(source, "array too large");
    count *= static_cast<uint64_t>(dim);
  }
  const uint64_t data_start = header_start + header_length;
  const uint64_t expected = count * item_size;
  const uint64_t available = bytes.size() - data_start;
  if (available < expected)
    fail(source, "truncated data: shape " + shape_string(header.shape) + " needs " + std::to_string(expected) +
                     " bytes, file has " + std::to_string(available));
  if (available > expected)
    fail(source, "file has " + std::to_string(available - expected) + " bytes after the array data");

  auto tensor = torch::empty(header.shape, torch::TensorOptions().dtype(dtype));
  if (expected) std::memcpy(tensor.data_ptr(), bytes.data() + data_start, expected);
  if (tensor.is_floating_point() && count > 0) {
    auto finite = torch::isfinite(tensor);
    if (!finite.all().item<bool>()) {
      const int64_t first_bad = (~finite).flatten().nonzero()[0].item<int64_t>();
      fail(source, "contains NaN or Inf (first at flat index " + std::to_string(first_bad) + ")");
    }
  }
  return tensor;
}

torch::Tensor read_npy(const std::string& path) { return parse_npy(read_file(path), path); }

void write_npy(const std::string& path, const torch::Tensor& tensor) {
  auto data = tensor.detach().to(torch::kCPU).contiguous();
  std::string descr;
  switch (data.scalar_type()) {
    case torch::kFloat64: descr = "<f8"; break;
    case torch::kFloat32: descr = "<f4"; break;
    case torch::kInt64: descr = "<i8"; break;
    default: fail(path, "can only write float32, float64 or int64 arrays");
  }
  std::string shape = "(";
  for (int64_t dim : data.sizes()) shape += std::to_string(dim) + ", ";
  if (data.dim() > 1) shape.resize(shape.size() - 2);
  if (data.dim() == 1) shape.resize(shape.size() - 1);
  shape += ")";
  std::string header = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  // Pad so that magic + length + header + '\n' is a multiple of 64, as NumPy does.
  const size_t unpadded = kMagicSize + 2 + 2 + header.size() + 1;
  header.append((64 - unpadded % 64) % 64, ' ');
  header.push_back('\n');
  write_atomically(path, [&](std::ostream& out) {
    out.write(kMagic, kMagicSize);
    out.put(1);
    out.put(0);
    out.put(static_cast<char>(header.size() & 0xff));
    out.put(static_cast<char>((header.size() >> 8) & 0xff));
    out << header;
    out.write(static_cast<const char*>(data.data_ptr()), static_cast<std::streamsize>(data.nbytes()));
  });
}

}  // namespace posegen
