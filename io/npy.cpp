#include "io/npy.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string_view>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/fd_io.hpp"
#include "core/finite.hpp"
#include "io/mapped_file.hpp"

namespace lipbench::io {
namespace {

constexpr uint8_t kMagic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
constexpr int kMaxDims = 64;
constexpr int kMaxLiteralDepth = 16;
// Above this many bytes of vertex data, pages are released behind the NaN scan / conversion.
constexpr size_t kReleaseThreshold = size_t{64} << 20;
constexpr size_t kChunkBytes = size_t{32} << 20;

// ---- Python literal parser (the subset ast.literal_eval accepts that can appear in a header) ----

struct PyLit {
  enum class Kind { Str, Int, Bool, None, Tuple, List, Dict };
  Kind kind = Kind::None;
  std::string str;
  int64_t num = 0;
  bool flag = false;
  std::vector<PyLit> items;  ///< tuple/list elements; dict: key0, value0, key1, value1, ...
};

class LiteralParser {
 public:
  LiteralParser(std::string_view text, const std::string& file, bool allow_long)
      : text_(text), file_(file), allow_long_(allow_long) {}

  PyLit parse_all() {
    skip_ws();
    PyLit v = value(0);
    skip_ws();
    if (pos_ != text_.size()) fail("unexpected text after the dict");
    return v;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw FormatError(file_, "malformed npy header: " + what + " at column " + std::to_string(pos_ + 1));
  }
  bool eof() const noexcept { return pos_ >= text_.size(); }
  char peek() const noexcept { return eof() ? '\0' : text_[pos_]; }
  void skip_ws() noexcept {
    while (!eof()) {
      char c = text_[pos_];
      if (c != ' ' && c != '\t' && c != '\n' && c != '\r' && c != '\f') break;
      ++pos_;
    }
  }

  PyLit value(int depth) {
    if (depth > kMaxLiteralDepth) fail("nesting too deep");
    skip_ws();
    if (eof()) fail("unexpected end of header");
    const char c = peek();
    if (c == '{') return dict(depth);
    if (c == '(') return tuple(depth);
    if (c == '[') {
      PyLit l;
      l.kind = PyLit::Kind::List;
      ++pos_;
      sequence(']', depth, l.items);
      return l;
    }
    if (c == '\'' || c == '"') return string();
    if ((c >= '0' && c <= '9') || c == '-' || c == '+') return integer();
    if ((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || c == '_') return name();
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) >= 0x7f)
      fail("unexpected byte 0x" + hex(static_cast<unsigned char>(c)));
    fail(std::string("unexpected character '") + c + "'");
  }

  static std::string hex(unsigned v) {
    const char* d = "0123456789abcdef";
    return std::string{d[(v >> 4) & 15], d[v & 15]};
  }

  // Elements up to `close`; returns the number of commas seen (a 1-tuple needs one).
  size_t sequence(char close, int depth, std::vector<PyLit>& items) {
    size_t commas = 0;
    for (;;) {
      skip_ws();
      if (peek() == close) {
        ++pos_;
        return commas;
      }
      items.push_back(value(depth + 1));
      skip_ws();
      if (peek() == ',') {
        ++pos_;
        ++commas;
      } else if (peek() == close) {
        ++pos_;
        return commas;
      } else {
        fail(std::string("expected ',' or '") + close + "'");
      }
    }
  }

  PyLit tuple(int depth) {
    ++pos_;  // '('
    PyLit t;
    t.kind = PyLit::Kind::Tuple;
    size_t commas = sequence(')', depth, t.items);
    // "(3)" is the integer 3 in Python, not a tuple; "(3,)" is the 1-tuple.
    if (t.items.size() == 1 && commas == 0) return std::move(t.items[0]);
    return t;
  }

  PyLit dict(int depth) {
    ++pos_;  // '{'
    PyLit d;
    d.kind = PyLit::Kind::Dict;
    for (;;) {
      skip_ws();
      if (peek() == '}') {
        ++pos_;
        return d;
      }
      d.items.push_back(value(depth + 1));
      skip_ws();
      if (peek() != ':') fail("expected ':' after a dict key");
      ++pos_;
      d.items.push_back(value(depth + 1));
      skip_ws();
      if (peek() == ',') {
        ++pos_;
      } else if (peek() == '}') {
        ++pos_;
        return d;
      } else {
        fail("expected ',' or '}'");
      }
    }
  }

  PyLit string() {
    const char q = text_[pos_++];
    PyLit s;
    s.kind = PyLit::Kind::Str;
    for (;;) {
      if (eof()) fail("unterminated string");
      char c = text_[pos_++];
      if (c == q) return s;
      if (c == '\n') fail("newline inside a string");
      if (c == '\\') {
        if (eof()) fail("unterminated string");
        char e = text_[pos_++];
        switch (e) {
          case 'n': s.str += '\n'; break;
          case 't': s.str += '\t'; break;
          case 'r': s.str += '\r'; break;
          case '\\': case '\'': case '"': s.str += e; break;
          case '\n': break;  // line continuation
          default: s.str += '\\'; s.str += e; break;  // Python keeps unknown escapes verbatim
        }
        continue;
      }
      s.str += c;
    }
  }

  PyLit integer() {
    bool neg = false;
    if (peek() == '-' || peek() == '+') {
      neg = peek() == '-';
      ++pos_;
      skip_ws();
    }
    const size_t start = pos_;
    uint64_t v = 0;
    bool overflow = false;
    while (!eof() && peek() >= '0' && peek() <= '9') {
      unsigned digit = static_cast<unsigned>(peek() - '0');
      if (v > (UINT64_MAX - digit) / 10) overflow = true;
      v = v * 10 + digit;
      ++pos_;
    }
    if (pos_ == start) fail("expected a number");
    std::string_view digits = text_.substr(start, pos_ - start);
    if (digits.size() > 1 && digits[0] == '0' && digits.find_first_not_of('0') != std::string_view::npos)
      fail("leading zeros in an integer");
    // Python 2 long, written by Python 2's numpy; numpy's reader strips it in versions 1.0 and 2.0.
    if (allow_long_ && (peek() == 'L' || peek() == 'l')) ++pos_;
    const char n = peek();
    if (n == '.' || n == 'e' || n == 'E' || n == 'j' || n == 'J') fail("a float where an integer is expected");
    if ((n >= 'A' && n <= 'Z') || (n >= 'a' && n <= 'z') || (n >= '0' && n <= '9') || n == '_')
      fail("malformed number");
    if (overflow || v > static_cast<uint64_t>(INT64_MAX)) fail("integer too large");
    PyLit r;
    r.kind = PyLit::Kind::Int;
    r.num = neg ? -static_cast<int64_t>(v) : static_cast<int64_t>(v);
    return r;
  }

  PyLit name() {
    const size_t start = pos_;
    while (!eof()) {
      char c = peek();
      if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_')) break;
      ++pos_;
    }
    std::string_view w = text_.substr(start, pos_ - start);
    PyLit r;
    if (w == "True" || w == "False") {
      r.kind = PyLit::Kind::Bool;
      r.flag = w == "True";
      return r;
    }
    if (w == "None") return r;
    pos_ = start;
    fail("unknown name '" + std::string(w) + "'");
  }

  std::string_view text_;
  const std::string& file_;
  bool allow_long_;
  size_t pos_ = 0;
};

uint32_t load_le32(const uint8_t* p) {
  return static_cast<uint32_t>(p[0]) | static_cast<uint32_t>(p[1]) << 8 | static_cast<uint32_t>(p[2]) << 16 |
         static_cast<uint32_t>(p[3]) << 24;
}

// ---- file helpers ----

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

// Reads up to n bytes at offset; returns the count read (short only at end of file).
size_t pread_full(int fd, uint8_t* p, size_t n, size_t off, const std::string& path) {
  size_t got = 0;
  while (got < n) {
    size_t want = std::min<size_t>(n - got, size_t{1} << 30);
    ssize_t r = ::pread(fd, p + got, want, static_cast<off_t>(off + got));
    if (r < 0) {
      if (errno == EINTR) continue;
      throw InputError(path, std::string("cannot read: ") + std::strerror(errno));
    }
    if (r == 0) break;
    got += static_cast<size_t>(r);
  }
  return got;
}

void write_impl(const std::string& path, const DType& dt, const std::vector<int64_t>& shape, const void* data) {
  auto nb = shape_nbytes(shape, dt.itemsize);
  if (!nb) throw InputError(path, "cannot write an array of shape " + format_shape(shape));
  if (*nb > 0 && data == nullptr) throw InputError(path, "no data to write");
  const std::string hdr = npy_header(dt, shape);
  AtomicFile out(path);  // removes the temporary file unless committed
  Fd f;
  f.fd = ::open(out.temp_path().c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (f.fd < 0) throw IOError(path, std::string("cannot create: ") + std::strerror(errno));
  write_all(f.fd, reinterpret_cast<const uint8_t*>(hdr.data()), hdr.size(), path);
  if (*nb > 0) write_all(f.fd, static_cast<const uint8_t*>(data), *nb, path);
  int rc = ::close(f.fd);
  f.fd = -1;
  if (rc != 0) throw IOError(path, std::string("cannot write: ") + std::strerror(errno));
  out.commit();
}

[[noreturn]] void throw_nonfinite(const std::string& file, int64_t t) {
  throw FormatError(file, "NaN/Inf in vertex data at frame " + std::to_string(t));
}

}  // namespace

NpyHeader parse_npy_header(const uint8_t* p, size_t n, const std::string& file) {
  return parse_npy_header(p, n, n, file);
}

NpyHeader parse_npy_header(const uint8_t* p, size_t avail, size_t total, const std::string& file) {
  avail = std::min(avail, total);
  if (total == 0) throw FormatError(file, "empty file, not an npy file");
  if (std::memcmp(p, kMagic, std::min<size_t>(avail, 6)) != 0)
    throw FormatError(file, "not an npy file (bad magic, expected \\x93NUMPY)");
  if (avail < 10) throw FormatError(file, "npy header is truncated (file has " + std::to_string(total) + " bytes)");
  const int major = p[6], minor = p[7];
  if (!(major >= 1 && major <= 3 && minor == 0))
    throw FormatError(file, "unsupported npy format version " + std::to_string(major) + "." + std::to_string(minor));
  const size_t prefix = major == 1 ? 10 : 12;
  if (avail < prefix) throw FormatError(file, "npy header is truncated (file has " + std::to_string(total) + " bytes)");
  const size_t hlen = major == 1 ? static_cast<size_t>(p[8] | p[9] << 8) : static_cast<size_t>(load_le32(p + 8));
  if (hlen > kMaxNpyHeaderLen)
    throw FormatError(file, "npy header length " + std::to_string(hlen) + " exceeds the limit of " +
                                std::to_string(kMaxNpyHeaderLen) + " bytes");
  if (prefix + hlen > total)
    throw FormatError(file, "npy header is truncated: header length " + std::to_string(hlen) +
                                " extends beyond the end of the file (" + std::to_string(total) + " bytes)");
  if (prefix + hlen > avail) throw FormatError(file, "npy header is truncated");

  std::string_view text(reinterpret_cast<const char*>(p + prefix), hlen);
  PyLit d = LiteralParser(text, file, major <= 2).parse_all();
  if (d.kind != PyLit::Kind::Dict) throw FormatError(file, "malformed npy header: not a dict");

  NpyHeader h;
  h.version_major = major;
  h.data_offset = prefix + hlen;
  bool seen_descr = false, seen_order = false, seen_shape = false;
  for (size_t i = 0; i + 1 < d.items.size(); i += 2) {
    const PyLit& k = d.items[i];
    const PyLit& v = d.items[i + 1];
    if (k.kind != PyLit::Kind::Str) throw FormatError(file, "malformed npy header: a key is not a string");
    auto once = [&](bool& seen) {
      if (seen) throw FormatError(file, "malformed npy header: key '" + k.str + "' appears twice");
      seen = true;
    };
    if (k.str == "descr") {
      once(seen_descr);
      if (v.kind == PyLit::Kind::List)
        throw FormatError(file, "structured dtype (a list of fields) is not supported");
      if (v.kind != PyLit::Kind::Str)
        throw FormatError(file, "malformed npy header: 'descr' is not a dtype string");
      h.dtype = DType::parse(v.str, file);
    } else if (k.str == "fortran_order") {
      once(seen_order);
      if (v.kind != PyLit::Kind::Bool)
        throw FormatError(file, "malformed npy header: 'fortran_order' must be True or False");
      h.fortran_order = v.flag;
    } else if (k.str == "shape") {
      once(seen_shape);
      if (v.kind != PyLit::Kind::Tuple)
        throw FormatError(file, "malformed npy header: 'shape' must be a tuple of integers");
      if (v.items.size() > static_cast<size_t>(kMaxDims))
        throw FormatError(file, "npy header: shape has more than " + std::to_string(kMaxDims) + " dimensions");
      for (const PyLit& e : v.items) {
        if (e.kind != PyLit::Kind::Int)
          throw FormatError(file, "malformed npy header: 'shape' must be a tuple of integers");
        if (e.num < 0) throw FormatError(file, "npy header: negative dimension " + std::to_string(e.num));
        h.shape.push_back(e.num);
      }
    } else {
      throw FormatError(file, "malformed npy header: unexpected key '" + k.str + "'");
    }
  }
  if (!seen_descr || !seen_order || !seen_shape)
    throw FormatError(file, std::string("malformed npy header: missing key '") +
                                (!seen_descr ? "descr" : !seen_order ? "fortran_order" : "shape") + "'");

  // The data must be exactly shape × itemsize (np.save writes exactly that), checked before
  // anything is allocated: a lying header fails here.
  const std::string what = "shape " + format_shape(h.shape) + " of " + h.dtype.descr();
  auto need = shape_nbytes(h.shape, h.dtype.itemsize);
  if (!need) throw FormatError(file, "npy header: " + what + " is too large (size overflows)");
  const size_t have = total - h.data_offset;
  if (*need > have)
    throw FormatError(file, "npy data is truncated: " + what + " needs " + std::to_string(*need) +
                                " bytes, the file has " + std::to_string(have) + " after the header");
  if (*need < have)
    throw FormatError(file, "npy file has " + std::to_string(have - *need) + " unexpected bytes after the data (" +
                                what + " needs " + std::to_string(*need) + ")");
  return h;
}

NdArray parse_npy(const uint8_t* p, size_t n, std::shared_ptr<const void> owner, const std::string& file) {
  NpyHeader h = parse_npy_header(p, n, file);
  NdArray a;
  a.dtype = h.dtype;
  a.shape = std::move(h.shape);
  a.fortran_order = h.fortran_order;
  a.owner = std::move(owner);
  a.bytes = p + h.data_offset;
  a.nbytes = n - h.data_offset;
  a.source = file;
  return a;
}

NpyHeader read_npy_header(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot open");
  // The first 4 KiB hold a vertex array's header (numpy writes ~128 bytes); a longer one, as its
  // length field says, is read up to kMaxNpyHeaderLen (parse_npy_header refuses anything past it).
  std::vector<uint8_t> buf(4096);
  in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size()));
  auto got = static_cast<size_t>(in.gcount());
  if (got == buf.size() && got >= 12 && buf[6] >= 1) {
    const size_t need = buf[6] == 1 ? 10 + (size_t{buf[8]} | size_t{buf[9]} << 8)
                                    : 12 + (size_t{buf[8]} | size_t{buf[9]} << 8 | size_t{buf[10]} << 16 |
                                            size_t{buf[11]} << 24);
    if (need > got) {
      buf.resize(std::min(need, kMaxNpyHeaderLen + 12));
      in.read(reinterpret_cast<char*>(buf.data() + got), static_cast<std::streamsize>(buf.size() - got));
      got += static_cast<size_t>(in.gcount());
    }
  }
  std::error_code ec;
  const auto total = static_cast<size_t>(std::filesystem::file_size(path, ec));
  return parse_npy_header(buf.data(), got, total, path);
}

std::string dtype_name(const DType& t) {
  if (t.kind == 'b') return "bool";
  const std::string kind = t.kind == 'f' ? "float" : t.kind == 'i' ? "int" : t.kind == 'u' ? "uint" : std::string(1, t.kind);
  return kind + std::to_string(t.itemsize * 8);
}

NdArray read_npy(const std::string& path) {
  Fd f;
  f.fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (f.fd < 0) {
    const int e = errno;
    if (e == ENOENT) throw NotFoundError(path, std::string("cannot open: ") + std::strerror(e));
    throw InputError(path, std::string("cannot open: ") + std::strerror(e));
  }
  struct stat st {};
  if (::fstat(f.fd, &st) != 0) throw InputError(path, std::string("cannot stat: ") + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) throw InputError(path, "not a regular file");
  const size_t total = static_cast<size_t>(st.st_size);
  std::vector<uint8_t> head(std::min(total, 12 + kMaxNpyHeaderLen));
  const size_t got = pread_full(f.fd, head.data(), head.size(), 0, path);
  NpyHeader h = parse_npy_header(head.data(), got, total, path);
  const size_t nbytes = total - h.data_offset;  // == shape × itemsize, checked above
  std::shared_ptr<uint8_t[]> buf(new uint8_t[nbytes > 0 ? nbytes : 1]);
  if (pread_full(f.fd, buf.get(), nbytes, h.data_offset, path) != nbytes)
    throw FormatError(path, "npy data is truncated (the file shrank while being read)");
  NdArray a;
  a.dtype = h.dtype;
  a.shape = std::move(h.shape);
  a.fortran_order = h.fortran_order;
  a.bytes = buf.get();
  a.nbytes = nbytes;
  a.owner = std::shared_ptr<const void>(buf, buf.get());
  a.source = path;
  return a;
}

NdArray map_npy(const std::string& path) {
  return map_npy(MappedFile::open(path));
}

NdArray map_npy(const std::shared_ptr<const MappedFile>& file) {
  if (!file) throw InputError(InputName("npy file"), "map_npy was given no mapped file");
  return parse_npy(file->data(), file->size(), file, file->path());
}

void check_finite_vertices(const VertexArray& v, const std::string& file) {
  const int64_t t = first_nonfinite_frame(v);
  if (t >= 0) throw_nonfinite(file, t);
}

VertexArray load_vertices_npy(const std::string& path, int64_t expected_vertices, bool scan_finite, DType* dtype) {
  std::shared_ptr<const MappedFile> m = MappedFile::open(path);
  NdArray a = parse_npy(m->data(), m->size(), m, path);
  if (dtype) *dtype = a.dtype;
  const std::string shp = format_shape(a.shape);
  if (a.shape.size() != 2 && a.shape.size() != 3)
    throw FormatError(path, "vertex array must have shape (T, V*3) or (T, V, 3), got " + shp);
  if (a.dtype.kind == 'b') throw FormatError(path, "vertex array has dtype |b1, expected a float or integer type");
  if (a.shape.size() == 3 && a.shape[2] != 3)
    throw FormatError(path, "vertex array of shape " + shp + ": the last axis must have length 3 (x, y, z)");
  if (a.shape.size() == 2 && a.shape[1] % 3 != 0)
    throw FormatError(path, "vertex array of shape " + shp + ": " + std::to_string(a.shape[1]) +
                                " columns is not a multiple of 3 (x, y, z per vertex)");
  const int64_t T = a.shape[0];
  const int64_t V = a.shape.size() == 3 ? a.shape[1] : a.shape[1] / 3;
  if (T == 0) throw FormatError(path, "vertex array has no frames (shape " + shp + ")");
  if (V == 0) throw FormatError(path, "vertex array has no vertices (shape " + shp + ")");
  if (expected_vertices > 0 && V != expected_vertices)
    throw FormatError(path, "vertex array has " + std::to_string(V) + " vertices per frame (shape " + shp +
                                "), expected " + std::to_string(expected_vertices));

  const size_t frame_floats = static_cast<size_t>(V) * 3;
  const size_t total_floats = static_cast<size_t>(T) * frame_floats;  // bounded by the file size
  const size_t item = static_cast<size_t>(a.dtype.itemsize);
  const bool release = a.nbytes > kReleaseThreshold;
  const int64_t frames_per_chunk = std::max<int64_t>(1, static_cast<int64_t>(kChunkBytes / (frame_floats * item)));
  const size_t data_offset = static_cast<size_t>(a.bytes - m->data());

  if (a.is_c_float32()) {
    // Zero-copy: the view points into the map, which the VertexArray keeps alive.
    VertexArray v;
    v.owner = m;
    v.pages = m;  // lets consumers drop the frames they are done with (VertexArray::release_pages)
    v.data = reinterpret_cast<const float*>(a.bytes);
    v.frames = T;
    v.vertices = V;
    v.frame_stride = static_cast<int64_t>(frame_floats);
    for (int64_t t0 = 0; scan_finite && t0 < T; t0 += frames_per_chunk) {
      const int64_t t1 = std::min(T, t0 + frames_per_chunk);
      m->populate(data_offset + static_cast<size_t>(t0) * frame_floats * 4,
                  static_cast<size_t>(t1 - t0) * frame_floats * 4);
      for (int64_t t = t0; t < t1; ++t)
        if (any_nonfinite(v.frame(t), frame_floats)) throw_nonfinite(path, t);
      // Always drop scanned pages: a dataset is many small files, all loaded before use.
      m->release(data_offset + static_cast<size_t>(t0) * frame_floats * 4,
                   static_cast<size_t>(t1 - t0) * frame_floats * 4);
    }
    return v;
  }

  std::vector<float> buf;
  if (a.fortran_order && a.size() > 0) {
    buf = a.to_float();
  } else {
    // C order, another dtype: convert chunk by chunk, releasing the source pages behind us.
    buf.resize(total_floats);
    for (int64_t t0 = 0; t0 < T; t0 += frames_per_chunk) {
      const int64_t t1 = std::min(T, t0 + frames_per_chunk);
      const size_t first = static_cast<size_t>(t0) * frame_floats;
      const size_t count = static_cast<size_t>(t1 - t0) * frame_floats;
      convert_elements(a.dtype, a.bytes + first * item, count, buf.data() + first);
      if (release) m->release(data_offset + first * item, count * item);
    }
  }
  VertexArray v = VertexArray::from_vector(std::move(buf), T, V);
  check_finite_vertices(v, path);
  return v;
}

void write_npy(const std::string& path, const float* data, const std::vector<int64_t>& shape) {
  write_impl(path, DType{'<', 'f', 4}, shape, data);
}
void write_npy(const std::string& path, const double* data, const std::vector<int64_t>& shape) {
  write_impl(path, DType{'<', 'f', 8}, shape, data);
}
void write_npy(const std::string& path, const int64_t* data, const std::vector<int64_t>& shape) {
  write_impl(path, DType{'<', 'i', 8}, shape, data);
}
void write_npy(const std::string& path, const int32_t* data, const std::vector<int64_t>& shape) {
  write_impl(path, DType{'<', 'i', 4}, shape, data);
}
void write_npy(const std::string& path, const int16_t* data, const std::vector<int64_t>& shape) {
  write_impl(path, DType{'<', 'i', 2}, shape, data);
}

std::string npy_wrap_header(const std::string& dict) {
  // Spaces and a final '\n' so that the data starts at a multiple of 64 bytes (numpy's
  // ARRAY_ALIGN, for memory mapping). Version 1.0 stores the text length in 2 bytes: numpy writes
  // 1.0 whenever the padded text fits in them, else 2.0 (4 bytes; the prefix grows by 2, so the
  // padding is computed again).
  auto padded_len = [&](size_t prefix) { return dict.size() + 1 + (64 - (prefix + dict.size() + 1) % 64) % 64; };
  const bool v2 = padded_len(10) > 65535;
  const size_t len = padded_len(v2 ? 12 : 10);
  std::string out(reinterpret_cast<const char*>(kMagic), 6);
  out += static_cast<char>(v2 ? 2 : 1);
  out += '\0';
  out += static_cast<char>(len & 0xff);
  out += static_cast<char>((len >> 8) & 0xff);
  if (v2) {
    out += static_cast<char>((len >> 16) & 0xff);
    out += static_cast<char>((len >> 24) & 0xff);
  }
  out += dict;
  out.append(len - dict.size() - 1, ' ');
  return out + "\n";
}

std::string npy_header(const DType& dt, const std::vector<int64_t>& shape, bool fortran_order) {
  return npy_wrap_header("{'descr': '" + dt.descr() + "', 'fortran_order': " + (fortran_order ? "True" : "False") +
                         ", 'shape': " + format_shape(shape) + ", }");
}

std::string npy_bytes(const DType& dt, const std::vector<int64_t>& shape, const void* data) {
  auto nb = shape_nbytes(shape, dt.itemsize);
  if (!nb) throw InputError(InputName("array"), "cannot encode an array of shape " + format_shape(shape));
  if (*nb > 0 && data == nullptr) throw InputError(InputName("array"), "npy_bytes was given no data");
  std::string out = npy_header(dt, shape);
  if (*nb > 0) out.append(static_cast<const char*>(data), *nb);
  return out;
}

}  // namespace lipbench::io
