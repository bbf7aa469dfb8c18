// A libtorch checkpoint is a zip archive (tensors stored, a few code records deflated), each
// entry with the CRC-32 of its data in the central directory. libtorch's reader does not compare
// them, so damaged weights would load as if they were trained ones.
#include "util/zip_archive.h"

#include <algorithm>
#include <cstdint>

#include <zlib.h>

#include "util/error.h"

namespace posegen {
namespace {

uint32_t little_endian(const std::string& bytes, size_t at, int width) {
  uint32_t value = 0;
  for (int i = width - 1; i >= 0; --i) value = value << 8 | static_cast<unsigned char>(bytes[at + i]);
  return value;
}
uint64_t little_endian64(const std::string& bytes, size_t at) {
  return static_cast<uint64_t>(little_endian(bytes, at + 4, 4)) << 32 | little_endian(bytes, at, 4);
}

}  // namespace

void check_zip_archive(const std::string& bytes, const std::string& path) {
  const auto unreadable = [&](const std::string& why) { fail(path, "not a posegen checkpoint (unreadable archive: " + why + ")"); };
  // Whether `length` bytes from `offset` lie inside the file; offsets come from the file itself, so
  // the test must not overflow (offset + length can wrap for a 64-bit offset).
  const auto fits = [&](uint64_t offset, uint64_t length) { return offset <= bytes.size() && length <= bytes.size() - offset; };
  constexpr size_t kEndRecord = 22;
  if (bytes.size() < kEndRecord) unreadable("too short");
  size_t end = std::string::npos;
  for (size_t at = bytes.size() - kEndRecord + 1; at-- > 0 && bytes.size() - at <= kEndRecord + 0xFFFF;)
    if (little_endian(bytes, at, 4) == 0x06054b50) {
      end = at;
      break;
    }
  if (end == std::string::npos) unreadable("no end of central directory");
  uint64_t entries = little_endian(bytes, end + 10, 2), directory = little_endian(bytes, end + 16, 4);
  if (entries == 0xFFFF || directory == 0xFFFFFFFF) {  // ZIP64: the locator sits just before the record
    if (end < 20 || little_endian(bytes, end - 20, 4) != 0x07064b50) unreadable("no ZIP64 locator");
    const uint64_t record = little_endian64(bytes, end - 12);
    if (!fits(record, 56) || little_endian(bytes, record, 4) != 0x06064b50) unreadable("bad ZIP64 record");
    entries = little_endian64(bytes, record + 32);
    directory = little_endian64(bytes, record + 48);
  }
  size_t at = directory;
  for (uint64_t entry = 0; entry < entries; ++entry) {
    if (!fits(at, 46) || little_endian(bytes, at, 4) != 0x02014b50) unreadable("bad central directory");
    const uint32_t method = little_endian(bytes, at + 10, 2), crc = little_endian(bytes, at + 16, 4);
    uint64_t size = little_endian(bytes, at + 20, 4), local = little_endian(bytes, at + 42, 4);
    const size_t name_length = little_endian(bytes, at + 28, 2), extra_length = little_endian(bytes, at + 30, 2),
                 comment_length = little_endian(bytes, at + 32, 2);
    if (!fits(at, 46 + name_length + extra_length)) unreadable("bad central directory");
    const std::string name = bytes.substr(at + 46, name_length);
    // ZIP64 extra field: the 64-bit sizes and offset, in this order, for each field saturated above.
    for (size_t field = at + 46 + name_length; field + 4 <= at + 46 + name_length + extra_length;) {
      const uint32_t id = little_endian(bytes, field, 2), length = little_endian(bytes, field + 2, 2);
      if (id == 0x0001) {
        size_t value = field + 4;
        const size_t field_end = std::min<size_t>(field + 4 + length, bytes.size());
        const auto read64 = [&](size_t at64) {
          if (at64 > field_end || field_end - at64 < 8) unreadable("bad ZIP64 field of " + name);
          return little_endian64(bytes, at64);
        };
        if (little_endian(bytes, at + 24, 4) == 0xFFFFFFFF) value += 8;  // the uncompressed size comes first
        if (size == 0xFFFFFFFF) size = read64(value), value += 8;
        if (local == 0xFFFFFFFF) local = read64(value);
      }
      field += 4 + length;
    }
    if (method != 0 && method != 8) unreadable("entry " + name + " uses compression method " + std::to_string(method));
    if (!fits(local, 30) || little_endian(bytes, local, 4) != 0x04034b50) unreadable("bad local header of " + name);
    const uint64_t data = local + 30 + little_endian(bytes, local + 26, 2) + little_endian(bytes, local + 28, 2);
    if (!fits(data, size)) fail(path, "is corrupt: entry " + name + " runs past the end of the file (truncated)");
    const Bytef* stored = reinterpret_cast<const Bytef*>(bytes.data() + data);
    std::string inflated;  // the data a deflated entry's CRC covers (the small code records)
    if (method == 8) {
      z_stream stream{};
      if (inflateInit2(&stream, -MAX_WBITS) != Z_OK) unreadable("zlib");
      stream.next_in = const_cast<Bytef*>(stored);
      stream.avail_in = static_cast<uInt>(std::min<uint64_t>(size, 1u << 30));
      char buffer[1 << 14];
      int result = Z_OK;
      while (result == Z_OK) {
        stream.next_out = reinterpret_cast<Bytef*>(buffer);
        stream.avail_out = sizeof buffer;
        result = inflate(&stream, Z_NO_FLUSH);
        inflated.append(buffer, sizeof buffer - stream.avail_out);
      }
      inflateEnd(&stream);
      if (result != Z_STREAM_END) fail(path, "is corrupt: entry " + name + " does not inflate (a damaged file; use an intact copy)");
      stored = reinterpret_cast<const Bytef*>(inflated.data());
      size = inflated.size();
    }
    uLong actual = crc32(0L, Z_NULL, 0);
    for (uint64_t done = 0; done < size;) {  // crc32 takes at most 4 GiB a call
      const uInt chunk = static_cast<uInt>(std::min<uint64_t>(size - done, 1u << 30));
      actual = crc32(actual, stored + done, chunk);
      done += chunk;
    }
    if (actual != crc) fail(path, "is corrupt: entry " + name + " does not match its CRC-32 (a damaged file; use an intact copy)");
    at += 46 + name_length + extra_length + comment_length;
  }
}

}  // namespace posegen
