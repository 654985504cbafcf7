#include "io/zip_archive.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstring>

#include "core/error.hpp"
#include "io/mapped_file.hpp"

namespace lipbench::io {
namespace {

constexpr uint32_t kEocdSig = 0x06054b50;
constexpr uint32_t kZip64EocdSig = 0x06064b50;
constexpr uint32_t kZip64LocatorSig = 0x07064b50;
constexpr uint32_t kCentralSig = 0x02014b50;
constexpr uint32_t kLocalSig = 0x04034b50;
constexpr size_t kEocdLen = 22;
constexpr size_t kCentralLen = 46;
constexpr size_t kLocalLen = 30;
constexpr size_t kMaxDeflateRatio = 1032;  // deflate cannot expand 1 byte to more than ~1032
constexpr size_t kChunk = size_t{1} << 30;  // zlib counts in 32-bit uInt

uint16_t le16(const uint8_t* p) { return static_cast<uint16_t>(p[0] | p[1] << 8); }
uint32_t le32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
         static_cast<uint32_t>(p[3]) << 24;
}
uint64_t le64(const uint8_t* p) { return static_cast<uint64_t>(le32(p)) | static_cast<uint64_t>(le32(p + 4)) << 32; }


std::vector<ZipMember> central_directory(const MappedFile& m, const std::string& path, const std::string& kind) {
  const uint8_t* p = m.data();
  const size_t n = m.size();
  auto bad = [&](const std::string& why) { return FormatError(path, why); };
  if (n < kEocdLen) throw bad("not a " + kind + " (" + std::to_string(n) + " bytes, too short)");

  // End of central directory: the last 22 + comment bytes (comment ≤ 65535).
  size_t eocd = SIZE_MAX;
  const size_t lowest = n - kEocdLen > 65535 ? n - kEocdLen - 65535 : 0;
  for (size_t i = n - kEocdLen + 1; i-- > lowest;) {
    if (le32(p + i) == kEocdSig && i + kEocdLen + le16(p + i + 20) == n) {
      eocd = i;
      break;
    }
  }
  if (eocd == SIZE_MAX)
    throw bad("not a " + kind + " or truncated (no end-of-central-directory record)");

  uint64_t entries = le16(p + eocd + 10);
  uint64_t cd_size = le32(p + eocd + 12);
  uint64_t cd_offset = le32(p + eocd + 16);
  uint64_t cd_limit = eocd;  // the central directory ends before this
  if (le16(p + eocd + 4) != 0 && le16(p + eocd + 4) != 0xffff) throw bad("multi-disk zip archives are not supported");

  if (eocd >= 20 && le32(p + eocd - 20) == kZip64LocatorSig) {
    const uint8_t* loc = p + eocd - 20;
    const uint64_t z = le64(loc + 8);
    if (z > eocd - 20 || eocd - 20 - z < 56) throw bad("zip64 end-of-central-directory locator points outside the file");
    const uint8_t* r = p + z;
    if (le32(r) != kZip64EocdSig) throw bad("zip64 end-of-central-directory record is missing");
    if (le32(r + 16) != 0 || le32(r + 20) != 0) throw bad("multi-disk zip archives are not supported");
    entries = le64(r + 32);
    cd_size = le64(r + 40);
    cd_offset = le64(r + 48);
    cd_limit = z;
  }
  // Saturated values without a zip64 record are taken literally; the bounds below decide.
  if (cd_offset > cd_limit || cd_size > cd_limit - cd_offset)
    throw bad("zip central directory (offset " + std::to_string(cd_offset) + ", " + std::to_string(cd_size) +
              " bytes) lies outside the file (" + std::to_string(n) + " bytes): truncated or corrupt");
  if (entries > cd_size / kCentralLen)
    throw bad("zip central directory claims " + std::to_string(entries) + " entries in " + std::to_string(cd_size) +
              " bytes");

  std::vector<ZipMember> out;
  out.reserve(static_cast<size_t>(entries));
  size_t q = static_cast<size_t>(cd_offset);
  const size_t end = static_cast<size_t>(cd_offset + cd_size);
  for (uint64_t k = 0; k < entries; ++k) {
    if (end - q < kCentralLen || le32(p + q) != kCentralSig)
      throw bad("zip central directory entry " + std::to_string(k) + " is corrupt");
    const uint8_t* c = p + q;
    ZipMember e;
    e.flags = le16(c + 8);
    e.method = le16(c + 10);
    e.crc = le32(c + 16);
    e.csize = le32(c + 20);
    e.usize = le32(c + 24);
    const size_t nlen = le16(c + 28), xlen = le16(c + 30), clen = le16(c + 32);
    const uint16_t disk = le16(c + 34);
    e.local_offset = le32(c + 42);
    if (end - q - kCentralLen < nlen + xlen + clen)
      throw bad("zip central directory entry " + std::to_string(k) + " is truncated");
    e.name.assign(reinterpret_cast<const char*>(c + kCentralLen), nlen);
    // zip64 extended information: only the fields saturated above are present, in this order.
    const uint8_t* x = c + kCentralLen + nlen;
    for (size_t off = 0; off + 4 <= xlen;) {
      const uint16_t id = le16(x + off), sz = le16(x + off + 2);
      if (off + 4 + sz > xlen) throw bad("member '" + e.name + "': corrupt extra field");
      if (id == 0x0001) {
        const uint8_t* f = x + off + 4;
        size_t left = sz;
        auto take = [&](uint64_t& v) {
          if (left < 8) throw bad("member '" + e.name + "': truncated zip64 extra field");
          v = le64(f);
          f += 8;
          left -= 8;
        };
        if (e.usize == 0xffffffff) take(e.usize);
        if (e.csize == 0xffffffff) take(e.csize);
        if (e.local_offset == 0xffffffff) take(e.local_offset);
      }
      off += 4 + sz;
    }
    if (disk != 0 && disk != 0xffff) throw bad("multi-disk zip archives are not supported");
    out.push_back(std::move(e));
    q += kCentralLen + nlen + xlen + clen;
  }
  return out;
}

}  // namespace

std::string zip_hex32(uint32_t v) {
  static const char* d = "0123456789abcdef";
  std::string s = "0x";
  for (int i = 7; i >= 0; --i) s += d[(v >> (4 * i)) & 15];
  return s;
}

uint32_t zip_crc32(const uint8_t* p, size_t n) {
  uLong crc = crc32(0L, Z_NULL, 0);
  while (n > 0) {
    const size_t k = std::min(n, kChunk);
    crc = crc32(crc, p, static_cast<uInt>(k));
    p += k;
    n -= k;
  }
  return static_cast<uint32_t>(crc);
}

struct ZipInflater::State {
  z_stream zs{};
};

ZipInflater::ZipInflater(const uint8_t* in, size_t n, std::string source)
    : s_(std::make_unique<State>()), in_(in), left_(n), source_(std::move(source)) {
  if (inflateInit2(&s_->zs, -MAX_WBITS) != Z_OK) throw FormatError(source_, "cannot initialise zlib");
}
ZipInflater::~ZipInflater() { inflateEnd(&s_->zs); }

size_t ZipInflater::read(uint8_t* out, size_t n) {
  z_stream& zs_ = s_->zs;
  size_t produced = 0;
  while (produced < n && !done_) {
    if (zs_.avail_in == 0 && left_ > 0) {
      const size_t k = std::min(left_, kChunk);
      zs_.next_in = const_cast<Bytef*>(in_);
      zs_.avail_in = static_cast<uInt>(k);
      in_ += k;
      left_ -= k;
    }
    const size_t want = std::min(n - produced, kChunk);
    zs_.next_out = out + produced;
    zs_.avail_out = static_cast<uInt>(want);
    const uInt in_before = zs_.avail_in;
    const int rc = inflate(&zs_, Z_NO_FLUSH);
    const size_t made = want - zs_.avail_out;
    produced += made;
    if (rc == Z_STREAM_END) {
      done_ = true;
    } else if (rc == Z_BUF_ERROR || (made == 0 && zs_.avail_in == in_before)) {
      if (zs_.avail_in == 0 && left_ == 0) throw FormatError(source_, "compressed data is truncated");
      if (made == 0 && zs_.avail_in == in_before) throw FormatError(source_, "corrupt compressed data (no progress)");
    } else if (rc != Z_OK) {
      throw FormatError(source_, std::string("corrupt compressed data (zlib: ") + (zs_.msg ? zs_.msg : "error") + ")");
    }
  }
  return produced;
}

ZipArchive ZipArchive::open(const std::string& path, const std::string& kind) {
  return from_map(MappedFile::open(path), path, kind);
}

ZipArchive ZipArchive::from_map(std::shared_ptr<const MappedFile> map, const std::string& path, const std::string& kind) {
  ZipArchive z;
  z.members_ = central_directory(*map, path, kind);
  z.map_ = std::move(map);
  z.path_ = path;
  return z;
}

const ZipMember* ZipArchive::find(const std::string& name) const noexcept {
  for (const ZipMember& m : members_)
    if (m.name == name) return &m;
  return nullptr;
}

ZipData ZipArchive::raw(const ZipMember& e) const {
  const uint8_t* p = map_->data();
  const size_t n = map_->size();
  if (e.flags & 1u) throw FormatError(path_, "encrypted members are not supported");
  if (e.method != 0 && e.method != 8)
    throw FormatError(path_, "unsupported compression method " + std::to_string(e.method) +
                              " (only stored and deflated)");
  if (e.local_offset > n || n - e.local_offset < kLocalLen || le32(p + e.local_offset) != kLocalSig)
    throw FormatError(path_, "local header at offset " + std::to_string(e.local_offset) + " is missing or outside the file");
  const uint8_t* l = p + e.local_offset;
  const size_t lnlen = le16(l + 26), lxlen = le16(l + 28);
  if (n - e.local_offset - kLocalLen < lnlen + lxlen) throw FormatError(path_, "local header is truncated");
  if (lnlen != e.name.size() || std::memcmp(l + kLocalLen, e.name.data(), lnlen) != 0)
    throw FormatError(path_, "local header name does not match the central directory");
  const size_t data_start = static_cast<size_t>(e.local_offset) + kLocalLen + lnlen + lxlen;
  if (e.csize > n - data_start)
    throw FormatError(path_, "member data (" + std::to_string(e.csize) + " bytes at offset " +
                              std::to_string(data_start) + ") extends beyond the end of the file (" +
                              std::to_string(n) + " bytes): truncated archive");
  ZipData d;
  d.data = p + data_start;
  d.size = static_cast<size_t>(e.csize);
  d.owner = map_;
  d.in_map = true;
  return d;
}

ZipData ZipArchive::read(const ZipMember& e, size_t max_bytes, bool verify_crc) const {
  ZipData d = raw(e);
  if (e.method == 0) {
    if (e.usize != e.csize)
      throw FormatError(path_, "stored member sizes disagree (" + std::to_string(e.csize) + " vs " +
                                std::to_string(e.usize) + ")");
    if (verify_crc) {
      const uint32_t crc = zip_crc32(d.data, d.size);
      if (crc != e.crc)
        throw FormatError(path_, "CRC-32 mismatch (archive says " + zip_hex32(e.crc) + ", data has " + zip_hex32(crc) + ")");
    }
    return d;
  }
  if (e.usize > max_bytes)
    throw FormatError(path_, "declared size " + std::to_string(e.usize) + " bytes exceeds the limit of " +
                              std::to_string(max_bytes));
  if (e.usize / kMaxDeflateRatio > e.csize + 1)
    throw FormatError(path_, "declared size " + std::to_string(e.usize) + " bytes cannot come from " +
                              std::to_string(e.csize) + " compressed bytes");
  const size_t usize = static_cast<size_t>(e.usize);
  ZipInflater inf(d.data, d.size, path_);
  std::shared_ptr<uint8_t[]> buf(new uint8_t[usize > 0 ? usize : 1]);
  if (inf.read(buf.get(), usize) != usize)
    throw FormatError(path_, "inflates to fewer bytes than the declared " + std::to_string(usize));
  uint8_t extra = 0;
  if (inf.read(&extra, 1) != 0) throw FormatError(path_, "inflates to more bytes than the declared " + std::to_string(usize));
  if (!inf.finished()) throw FormatError(path_, "compressed data is truncated");
  if (verify_crc) {
    const uint32_t crc = zip_crc32(buf.get(), usize);
    if (crc != e.crc)
      throw FormatError(path_, "CRC-32 mismatch (archive says " + zip_hex32(e.crc) + ", data has " + zip_hex32(crc) + ")");
  }
  ZipData out;
  out.data = buf.get();
  out.size = usize;
  out.owner = std::shared_ptr<const void>(buf, buf.get());
  out.in_map = false;
  return out;
}

}  // namespace lipbench::io
