#include "io/npz.hpp"

#include <algorithm>
#include <cstring>
#include <memory>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "io/npy.hpp"
#include "io/zip_archive.hpp"

namespace lipbench::io {
namespace {

constexpr size_t kMaxDeflateRatio = 1032;  // deflate cannot expand 1 byte to more than ~1032

NdArray read_member(const ZipArchive& z, const ZipMember& e, const std::string& path) {
  const std::string source = path + "[" + e.name + "]";
  if (e.method == 0) {
    ZipData d = z.read(e, kMaxNpzMemberBytes);
    NdArray a = parse_npy(d.data, d.size, d.owner, path);  // zero-copy: points into the map
    a.source = source;
    return a;
  }
  const ZipData raw = z.raw(e);
  const uint8_t* data = raw.data;
  const size_t csize = raw.size;

  // Deflated: bound the declared size, check the npy header against it, then allocate.
  if (e.usize > kMaxNpzMemberBytes)
    throw FormatError(path, "declared size " + std::to_string(e.usize) + " bytes exceeds the limit of " +
                              std::to_string(kMaxNpzMemberBytes));
  if (e.usize / kMaxDeflateRatio > e.csize + 1)
    throw FormatError(path, "declared size " + std::to_string(e.usize) + " bytes cannot come from " +
                              std::to_string(e.csize) + " compressed bytes");
  const size_t usize = static_cast<size_t>(e.usize);
  ZipInflater inf(data, csize, path);
  std::vector<uint8_t> head(std::min(usize, size_t{12} + kMaxNpyHeaderLen));
  if (inf.read(head.data(), head.size()) != head.size())
    throw FormatError(path, "inflates to fewer bytes than the declared " + std::to_string(usize));
  parse_npy_header(head.data(), head.size(), usize, path);  // throws on a lying header
  std::shared_ptr<uint8_t[]> buf(new uint8_t[usize > 0 ? usize : 1]);
  std::memcpy(buf.get(), head.data(), head.size());
  const size_t rest = usize - head.size();
  if (inf.read(buf.get() + head.size(), rest) != rest)
    throw FormatError(path, "inflates to fewer bytes than the declared " + std::to_string(usize));
  uint8_t extra = 0;
  if (inf.read(&extra, 1) != 0) throw FormatError(path, "inflates to more bytes than the declared " + std::to_string(usize));
  if (!inf.finished()) throw FormatError(path, "compressed data is truncated");
  const uint32_t crc = zip_crc32(buf.get(), usize);
  if (crc != e.crc) throw FormatError(path, "CRC-32 mismatch (archive says " + zip_hex32(e.crc) + ", data has " + zip_hex32(crc) + ")");
  NdArray a = parse_npy(buf.get(), usize, std::shared_ptr<const void>(buf, buf.get()), path);
  a.source = source;
  return a;
}

bool ends_with(const std::string& s, const std::string& suf) {
  return s.size() >= suf.size() && s.compare(s.size() - suf.size(), suf.size(), suf) == 0;
}

std::string key_of(const std::string& name) { return ends_with(name, ".npy") ? name.substr(0, name.size() - 4) : name; }

std::map<std::string, NdArray> read_npz_filtered(const std::string& path, const std::vector<std::string>* keys) {
  const ZipArchive z = ZipArchive::open(path, "zip/npz archive");
  std::map<std::string, NdArray> out;
  for (const ZipMember& e : z.members()) {
    if (ends_with(e.name, "/")) continue;  // a directory entry
    const std::string key = key_of(e.name);
    if (keys && std::find(keys->begin(), keys->end(), key) == keys->end()) continue;
    if (!ends_with(e.name, ".npy")) throw FormatError(path, "member '" + e.name + "' is not an .npy array");
    if (out.count(key)) throw FormatError(path, "member '" + e.name + "' appears twice");
    try {
      out.emplace(key, read_member(z, e, path));
    } catch (const FormatError& err) {
      throw FormatError(path, "member '" + e.name + "': " + err.located_reason());
    }
  }
  return out;
}

}  // namespace

std::map<std::string, NdArray> read_npz(const std::string& path) { return read_npz_filtered(path, nullptr); }

std::map<std::string, NdArray> read_npz_members(const std::string& path, const std::vector<std::string>& keys) {
  return read_npz_filtered(path, &keys);
}

std::vector<std::string> list_npz(const std::string& path) {
  const ZipArchive z = ZipArchive::open(path, "zip/npz archive");
  std::vector<std::string> out;
  for (const ZipMember& e : z.members())
    if (!ends_with(e.name, "/")) out.push_back(key_of(e.name));
  return out;
}

namespace {

void put16(std::string& o, uint32_t v) {
  o.push_back(static_cast<char>(v & 0xff));
  o.push_back(static_cast<char>((v >> 8) & 0xff));
}
void put32(std::string& o, uint32_t v) {
  put16(o, v & 0xffff);
  put16(o, v >> 16);
}

}  // namespace

void write_npz(const std::string& path, const std::vector<std::pair<std::string, std::string>>& members) {
  std::string out, central;
  for (const auto& [name, bytes] : members) {
    const std::string file = name + ".npy";
    if (bytes.size() >= 0xffffffffu || out.size() + bytes.size() >= 0xffffffffu)
      throw InputError(path, "member '" + file + "' would need zip64 (4 GiB or more)");
    const uint32_t crc = zip_crc32(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size());
    const uint32_t offset = static_cast<uint32_t>(out.size()), size = static_cast<uint32_t>(bytes.size());
    auto header = [&](std::string& o, bool central_entry) {
      put32(o, central_entry ? 0x02014b50u : 0x04034b50u);
      if (central_entry) put16(o, 20);  // made by
      put16(o, 20);                     // version needed
      put16(o, 0);                      // flags
      put16(o, 0);                      // stored
      put16(o, 0);                      // time
      put16(o, 0x21);                   // date 1980-01-01
      put32(o, crc);
      put32(o, size);
      put32(o, size);
      put16(o, static_cast<uint32_t>(file.size()));
      put16(o, 0);  // extra
      if (central_entry) {
        put16(o, 0);  // comment
        put16(o, 0);  // disk
        put16(o, 0);  // internal attributes
        put32(o, 0);  // external attributes
        put32(o, offset);
      }
      o += file;
    };
    header(out, false);
    out += bytes;
    header(central, true);
  }
  const uint32_t cd_offset = static_cast<uint32_t>(out.size()), cd_size = static_cast<uint32_t>(central.size());
  out += central;
  put32(out, 0x06054b50u);
  put16(out, 0);
  put16(out, 0);
  put16(out, static_cast<uint32_t>(members.size()));
  put16(out, static_cast<uint32_t>(members.size()));
  put32(out, cd_size);
  put32(out, cd_offset);
  put16(out, 0);
  write_file_atomic(path, out);
}

}  // namespace lipbench::io
