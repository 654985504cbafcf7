// Restricted unpickler and protocol-2 writer. Expected values come from Python: the fixtures
// (tools/fixtures/pickle_fixtures.py) write each pickle with Python's own pickle, or craft
// Python-2 pickles byte by byte and check them with Python 3's pickle.load(encoding='latin1'),
// and write the loaded value as JSON beside the file. The writer is checked by Python reading
// back what it wrote.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <random>
#include <sstream>

#include "core/error.hpp"
#include "io/pickle.hpp"
#include "test_util.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;
using namespace lipbench::io;
using nlohmann::json;

namespace {

std::string pk(const std::string& name) { return test::fixture("pickle/" + name); }

std::string slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  REQUIRE(f.good());
  std::ostringstream s;
  s << f.rdbuf();
  return s.str();
}

json load_json(const std::string& path) { return json::parse(slurp(path)); }

PyValue parse(const std::string& bytes, const PickleLimits& limits = {}) {
  return parse_pickle(reinterpret_cast<const uint8_t*>(bytes.data()), bytes.size(), "mem.pkl", limits);
}

/// The FormatError message parsing `bytes` gives ("" if it does not throw one).
std::string error_of(const std::string& bytes, const PickleLimits& limits = {}) {
  try {
    parse(bytes, limits);
  } catch (const FormatError& e) {
    return e.what();
  }
  return "";
}

std::string hex_decode(const std::string& h) {
  std::string out;
  for (size_t i = 0; i + 1 < h.size(); i += 2) out += static_cast<char>(std::stoi(h.substr(i, 2), nullptr, 16));
  return out;
}

/// Compares a loaded value with the JSON Python wrote (encoding in pickle_fixtures.py).
void check_value(const PyValue& v, const json& j, const std::string& path) {
  INFO("at " << path);
  if (j.is_null()) {
    CHECK(v.is_none());
  } else if (j.is_boolean()) {
    REQUIRE(v.is_bool());
    CHECK(v.as_bool() == j.get<bool>());
  } else if (j.is_number_integer()) {
    REQUIRE(v.is_int());
    CHECK(v.as_int() == j.get<int64_t>());
  } else if (j.is_number_float()) {
    REQUIRE(v.is_float());
    CHECK(v.as_float() == j.get<double>());
  } else if (j.is_string()) {
    REQUIRE(v.is_str());
    CHECK(v.as_str() == j.get<std::string>());
  } else if (j.is_array()) {
    REQUIRE(v.is_list());
    REQUIRE(v.as_list().size() == j.size());
    for (size_t i = 0; i < j.size(); ++i) check_value(v.as_list()[i], j[i], path + "[" + std::to_string(i) + "]");
  } else if (j.contains("$dict")) {
    REQUIRE(v.is_dict());
    const auto& d = v.as_dict();
    const json& pairs = j["$dict"];
    REQUIRE(d.size() == pairs.size());
    for (size_t i = 0; i < d.size(); ++i) {
      const std::string key = pairs[i][0].is_string() ? pairs[i][0].get<std::string>() : pairs[i][0].dump();
      check_value(d[i].first, pairs[i][0], path + ".key(" + key + ")");
      check_value(d[i].second, pairs[i][1], path + "." + key);
    }
  } else if (j.contains("$float")) {  // inf / nan, which JSON cannot spell
    REQUIRE(v.is_float());
    const std::string f = j["$float"].get<std::string>();
    if (f == "nan") CHECK(std::isnan(v.as_float()));
    else CHECK(v.as_float() == (f == "inf" ? 1.0 : -1.0) * std::numeric_limits<double>::infinity());
  } else if (j.contains("$tuple")) {
    REQUIRE(v.is_tuple());
    const json& items = j["$tuple"];
    REQUIRE(v.as_tuple().size() == items.size());
    for (size_t i = 0; i < items.size(); ++i) check_value(v.as_tuple()[i], items[i], path + "(" + std::to_string(i) + ")");
  } else if (j.contains("$bytes")) {
    REQUIRE(v.is_bytes());
    CHECK(v.as_bytes() == hex_decode(j["$bytes"].get<std::string>()));
  } else if (j.contains("$array")) {
    REQUIRE(v.is_array());
    const NdArray& a = v.as_array();
    const json& ja = j["$array"];
    const std::string descr = ja["dtype"].get<std::string>();
    // numpy swaps non-native arrays to native order on load; lipbench keeps the file's order and
    // converts on access, so kind and size are compared here and the values below.
    CHECK(a.dtype.kind == descr[1]);
    CHECK(a.dtype.itemsize == std::stoi(descr.substr(2)));
    CHECK(a.shape == ja["shape"].get<std::vector<int64_t>>());
    CHECK(a.fortran_order == ja["fortran"].get<bool>());
    const json& data = ja["data"];
    if (a.dtype.kind == 'f') {
      std::vector<double> want;
      for (const auto& x : data) want.push_back(x.get<double>());
      CHECK(a.to_double() == want);
    } else {
      std::vector<int64_t> want;
      for (const auto& x : data) want.push_back(x.is_boolean() ? (x.get<bool>() ? 1 : 0) : x.get<int64_t>());
      CHECK(a.to_int64() == want);
    }
  } else {
    FAIL("unknown JSON encoding at " << path);
  }
}

void check_fixture(const std::string& name) {
  INFO(name);
  const PyValue v = read_pickle(pk(name + ".pkl"));
  check_value(v, load_json(pk(name + ".json")), name);
}

/// Every strict prefix (or `samples` evenly spaced ones) must throw "truncated pickle at byte N".
void check_prefixes(const std::string& name, size_t samples = 0) {
  const std::string bytes = slurp(pk(name));
  REQUIRE_NOTHROW(parse(bytes));
  const size_t step = samples == 0 ? 1 : std::max<size_t>(1, bytes.size() / samples);
  size_t tried = 0, bad = 0;
  std::string first_bad;
  for (size_t len = 0; len < bytes.size(); len += (len + 64 >= bytes.size() ? 1 : step)) {
    ++tried;
    const std::string msg = error_of(bytes.substr(0, len));
    if (msg.find("mem.pkl: truncated pickle at byte " + std::to_string(len)) != 0) {
      if (bad++ == 0) first_bad = std::to_string(len) + ": '" + msg + "'";
    }
  }
  INFO(name << " first bad prefix " << first_bad);
  CHECK(tried >= std::min(bytes.size(), samples == 0 ? bytes.size() : samples));
  CHECK(bad == 0);
}

/// A byte-string literal, NUL bytes included.
template <size_t N>
std::string B(const char (&s)[N]) {
  return std::string(s, N - 1);
}

std::string le32(uint32_t v) {
  std::string s;
  for (int i = 0; i < 4; ++i) s += static_cast<char>((v >> (8 * i)) & 0xFF);
  return s;
}
std::string le64(uint64_t v) {
  std::string s;
  for (int i = 0; i < 8; ++i) s += static_cast<char>((v >> (8 * i)) & 0xFF);
  return s;
}
std::string binunicode(const std::string& s) {
  std::string out = "X";
  out += le32(static_cast<uint32_t>(s.size()));
  out += s;
  return out;
}

/// numpy.dtype(descr) with its BUILD state, in protocol-2 opcodes (as numpy writes it).
std::string dtype_ops(const std::string& descr, char order) {
  return std::string("cnumpy\ndtype\n") + binunicode(descr) + "\x89\x88\x87R(K\x03" + binunicode(std::string(1, order)) +
         "NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xff" + std::string("K\x00tb", 4);
}

NdArray make_array(const std::string& descr, std::vector<int64_t> shape, const std::string& raw, bool fortran = false) {
  return NdArray::from_bytes(DType::parse(descr, ""), std::move(shape), fortran, raw.data(), raw.size(), "test");
}
template <typename T>
std::string raw_of(const std::vector<T>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
}

}  // namespace

// ------------------------------------------------------------------------------------------------

TEST_CASE("Python 3 pickles of every protocol load with the values Python reads", "[io][pickle]") {
  for (int p = 0; p <= 5; ++p) {
    check_fixture("obj_p" + std::to_string(p));
    const PyValue v = read_pickle(pk("obj_p" + std::to_string(p) + ".pkl"));
    INFO("protocol " << p);
    // the file's byte order is kept ('>f4' in the numpy state), values convert correctly
    REQUIRE(v.get("big_endian") != nullptr);
    CHECK(v.get("big_endian")->as_array().dtype.byteorder == '>');
    CHECK(v.get("big_endian")->as_array().to_float() == std::vector<float>{1.0f, -2.5f});
    CHECK(v.get("bool_arr")->as_array().dtype.descr() == "|b1");
    CHECK(v.get("float32_n3")->as_array().dtype.descr() == "<f4");
    CHECK(v.get("float32_n3")->as_array().source == pk("obj_p" + std::to_string(p) + ".pkl"));
    CHECK(v.get("missing") == nullptr);
  }
  check_fixture("big_p2");
  check_fixture("big_p4");
}

TEST_CASE("sets and frozensets of every protocol read as lists in the pickle's order", "[io][pickle]") {
  for (int p = 0; p <= 5; ++p) check_fixture("sets_p" + std::to_string(p));
}

TEST_CASE("Python-2 pickles (VOCASET, FLAME_masks) load as pickle.load(encoding='latin1')", "[io][pickle]") {
  for (const char* name : {"py2_flame_masks_p0", "py2_misc_p0", "py2_misc_p2", "py2_raw_audio_p2", "py2_templates_p2",
                           "py2_subj_seq_to_idx_p2", "py2_escapes_p0"})
    check_fixture(name);

  // FLAME's lips region: 254 indices, 4 of them (1590, 1593, 2726, 2729) twice.
  const PyValue masks = read_pickle(pk("py2_flame_masks_p0.pkl"));
  const std::vector<int64_t> lips = masks.get("lips")->as_array().to_int64();
  CHECK(lips.size() == 254);
  CHECK(std::set<int64_t>(lips.begin(), lips.end()).size() == 250);
  for (int64_t d : {1590, 1593, 2726, 2729}) CHECK(std::count(lips.begin(), lips.end(), d) == 2);
  CHECK(masks.get("nose")->as_array().to_int64() == std::vector<int64_t>{10, 39, 92, 34, 9, 13, 2604, 3526, 3564, 255, 127});

  const PyValue audio = read_pickle(pk("py2_raw_audio_p2.pkl"));
  const PyValue* seq = audio.get("FaceTalk_170809_00138_TA")->get("sentence02");
  REQUIRE(seq != nullptr);
  CHECK(seq->get("sample_rate")->as_int() == 22000);
  CHECK(seq->get("audio")->as_array().dtype.descr() == "<i2");
  CHECK(seq->get("audio")->as_array().shape == std::vector<int64_t>{3000});

  const PyValue misc = read_pickle(pk("py2_misc_p0.pkl"));
  CHECK(misc.get("long")->as_int() == 5000000000LL);
  CHECK(misc.get("biglong")->as_int() == std::numeric_limits<int64_t>::min());
  CHECK(misc.get("all_bytes")->as_str().size() == 128 + 2 * 128);  // latin1 → UTF-8
  CHECK(misc.get("fortran")->as_array().fortran_order);
  CHECK(misc.get("fortran")->as_array().to_float() == std::vector<float>{0, 1, 2, 3, 4, 5});
}

TEST_CASE("every prefix of a valid pickle is a truncation error, never a crash", "[io][pickle]") {
  for (int p = 0; p <= 5; ++p) check_prefixes("obj_p" + std::to_string(p) + ".pkl");
  for (const char* name : {"py2_misc_p0.pkl", "py2_misc_p2.pkl", "py2_escapes_p0.pkl"}) check_prefixes(name);
  for (const char* name : {"py2_flame_masks_p0.pkl", "py2_raw_audio_p2.pkl", "py2_subj_seq_to_idx_p2.pkl", "big_p4.pkl"})
    check_prefixes(name, 400);
}

TEST_CASE("hostile pickles written by Python are refused by name and run nothing", "[io][pickle]") {
  const json h = load_json(pk("hostile.json"));
  const std::string marker = h["marker"].get<std::string>();
  REQUIRE_FALSE(std::filesystem::exists(marker));
  REQUIRE(h["cases"].size() >= 5);  // hostile_system_p0/p2/p4, hostile_eval_p2/p4 at least
  for (const auto& c : h["cases"]) {
    const std::string file = pk(c["file"].get<std::string>());
    INFO(file);
    std::string msg;
    try {
      read_pickle(file);
    } catch (const FormatError& e) {
      msg = e.what();
      CHECK(e.file() == file);
    }
    CHECK(msg.find(c["message"].get<std::string>()) != std::string::npos);
    CHECK(msg.rfind(file + ": ", 0) == 0);
  }
  CHECK_FALSE(std::filesystem::exists(marker));
}

TEST_CASE("os.system, eval, Popen and friends are refused without executing", "[io][pickle]") {
  test::ScratchDir dir("pickle-hostile");
  const std::string marker = dir / "pwned";
  const std::string file = dir / "evil.pkl";
  {
    std::ofstream f(file, std::ios::binary);
    f << "cos\nsystem\n(S'touch " << marker << "'\ntR.";
  }
  try {
    read_pickle(file);
    FAIL("no error");
  } catch (const FormatError& e) {
    CHECK(std::string(e.what()) == file + ": pickle refers to global 'os.system', which is not allowed "
                                          "(lipbench only loads plain data and numpy arrays)");
  }
  CHECK_FALSE(std::filesystem::exists(marker));

  const std::string arg = "S'touch " + marker + "'\n";
  CHECK(error_of("c__builtin__\neval\n(" + arg + "tR.").find("global '__builtin__.eval', which is not allowed") != std::string::npos);
  CHECK(error_of("cposix\nsystem\n(" + arg + "tR.").find("global 'posix.system'") != std::string::npos);
  CHECK(error_of("csubprocess\nPopen\n(" + arg + "tR.").find("global 'subprocess.Popen'") != std::string::npos);
  // protocol 4: builtins.eval through STACK_GLOBAL
  const std::string p4 = std::string("\x80\x04\x8c\x08" "builtins\x8c\x04" "eval\x93", 19) + "\x8c\x05" "1+1;(" "\x85R.";
  CHECK(error_of(p4).find("global 'builtins.eval'") != std::string::npos);
  // INST and OBJ name the class too; an allowed class may still not be instantiated
  CHECK(error_of("(" + arg + "ios\nsystem\n.").find("global 'os.system'") != std::string::npos);
  CHECK(error_of("(inumpy\nndarray\n.").find("INST at byte 1: instantiates 'numpy.ndarray'") != std::string::npos);
  CHECK(error_of("(cnumpy\ndtype\no.").find("OBJ at byte 14: instantiates 'numpy.dtype'") != std::string::npos);
  CHECK(error_of("\x80\x02" "cnumpy\nndarray\n)\x81.").find("NEWOBJ at byte 18: instantiates 'numpy.ndarray'") != std::string::npos);
  CHECK(error_of("cnumpy\nndarray\n(tR.").find("numpy.ndarray cannot be called directly") != std::string::npos);
  CHECK(error_of("c_codecs\nencode\n(Vx\nVrot13\ntR.").find("encoding 'rot13' is not supported") != std::string::npos);
  CHECK(error_of("c__builtin__\nbytes\n(Vx\ntR.").find("only supported without arguments") != std::string::npos);
  CHECK_FALSE(std::filesystem::exists(marker));
}

TEST_CASE("malformed pickles are FormatErrors with specific messages", "[io][pickle]") {
  // truncation and lying lengths: checked before anything is allocated
  CHECK(error_of("") == "mem.pkl: truncated pickle at byte 0: no STOP opcode");
  CHECK(error_of("\x80\x02K\x01") == "mem.pkl: truncated pickle at byte 4: no STOP opcode");
  CHECK(error_of("\x80\x04\x8d" + le64(0x7fffffffffffffffULL) + "abc.") ==
        "mem.pkl: truncated pickle at byte 15: BINUNICODE8 at byte 2 needs 9223372036854775807 bytes, 4 remain");
  CHECK(error_of("\x80\x04\x8e" + le64(~0ULL) + ".") ==
        "mem.pkl: truncated pickle at byte 12: BINBYTES8 at byte 2 needs 18446744073709551615 bytes, 1 remain");
  CHECK(error_of("\x80\x04\x96" + le64(1ULL << 40) + ".").find("BYTEARRAY8 at byte 2 needs 1099511627776 bytes") != std::string::npos);
  CHECK(error_of("\x80\x02\x8b" + le32(0x7fffffff) + "\x01.") ==
        "mem.pkl: truncated pickle at byte 9: LONG4 at byte 2 needs 2147483647 bytes, 2 remain");
  CHECK(error_of("\x80\x02\x8b" + le32(0xffffffff) + ".").find("LONG4 at byte 2: negative byte count -1") != std::string::npos);
  CHECK(error_of("\x80\x02T" + le32(0x80000000u) + ".").find("BINSTRING at byte 2: negative byte count") != std::string::npos);
  CHECK(error_of("\x80\x02X" + le32(100) + "ab.") == "mem.pkl: truncated pickle at byte 10: BINUNICODE at byte 2 needs 100 bytes, 3 remain");
  CHECK(error_of("\x80\x04\x95" + le64(1000) + "N.").find("FRAME at byte 2 announces 1000 bytes, 2 remain") != std::string::npos);
  CHECK(error_of("S'abc").find("truncated pickle at byte 5: STRING at byte 0 has no end of line") != std::string::npos);

  // integers beyond int64
  CHECK(error_of("\x80\x02\x8a\x09" + std::string("\x00\x00\x00\x00\x00\x00\x00\x80\x00", 9) + ".")
            .find("LONG1 at byte 2: integer of 9 bytes does not fit in 64 bits") != std::string::npos);
  CHECK(error_of("L99999999999999999999L\n.").find("integer 99999999999999999999 does not fit in 64 bits") != std::string::npos);
  CHECK(error_of("I9223372036854775808\n.").find("does not fit in 64 bits") != std::string::npos);
  CHECK(parse("I-9223372036854775808\n.").as_int() == std::numeric_limits<int64_t>::min());
  CHECK(parse("\x80\x02\x8a\x08" + std::string("\x00\x00\x00\x00\x00\x00\x00\x80", 8) + ".").as_int() ==
        std::numeric_limits<int64_t>::min());
  CHECK(parse(std::string("\x80\x02\x8a\x09\xff\xff\xff\xff\xff\xff\xff\xff\xff.", 14)).as_int() == -1);  // redundant sign byte
  CHECK(parse(std::string("\x80\x02\x8a\x00.", 5)).as_int() == 0);
  CHECK(error_of("Ix12\n.").find("INT at byte 0: 'x12' is not an integer") != std::string::npos);
  CHECK(error_of("Fabc\n.").find("FLOAT at byte 0: 'abc' is not a float") != std::string::npos);

  // memo
  CHECK(error_of("\x80\x02h\x07.") == "mem.pkl: BINGET at byte 2: memo key 7 not found");
  CHECK(error_of("g5\n.") == "mem.pkl: GET at byte 0: memo key 5 not found");
  CHECK(error_of("\x80\x02j" + le32(123456) + ".") == "mem.pkl: LONG_BINGET at byte 2: memo key 123456 not found");
  CHECK(error_of(B("\x80\x02q\x00.")).find("BINPUT at byte 2: stack underflow") != std::string::npos);
  PickleLimits small_memo;
  small_memo.max_memo = 3;
  CHECK(error_of(B("\x80\x02Nq\x00q\x01q\x02q\x03."), small_memo).find("memo exceeds 3 entries") != std::string::npos);

  // stack and MARK mismatches
  CHECK(error_of(".") == "mem.pkl: STOP at byte 0: stack underflow (no value to take)");
  CHECK(error_of("t.") == "mem.pkl: TUPLE at byte 0: no MARK before it (MARK mismatch)");
  CHECK(error_of("](a.").find("APPEND at byte 2: stack underflow (MARK mismatch") != std::string::npos);
  CHECK(error_of("\x80\x02(K\x01\x86.").find("TUPLE2 at byte 5: stack underflow") != std::string::npos);
  CHECK(error_of("(K\x01" "d.").find("odd number of items for DICT") != std::string::npos);
  CHECK(error_of("K\x01K\x02" "a.").find("APPEND target must be a list, got int") != std::string::npos);
  CHECK(error_of("}K\x01" "a.").find("APPEND target must be a list, got dict") != std::string::npos);
  PickleLimits small_stack;
  small_stack.max_stack = 10;
  CHECK(error_of(std::string(11, 'N') + ".", small_stack).find("pickle stack exceeds 10 entries") != std::string::npos);

  // opcodes that lipbench refuses
  CHECK(error_of("\xff") == "mem.pkl: unknown pickle opcode 0xff at byte 0");
  CHECK(error_of("\x80\x06N.").find("unsupported pickle protocol 6") != std::string::npos);
  CHECK(error_of("P1\n.").find("PERSID at byte 0: the pickle uses persistent IDs") != std::string::npos);
  CHECK(error_of("N\x51.").find("BINPERSID at byte 1: the pickle uses persistent IDs") != std::string::npos);
  CHECK(error_of("\x80\x02\x82\x01.").find("EXT1 at byte 2: the pickle uses the copyreg extension registry") != std::string::npos);
  CHECK(error_of("\x80\x05\x97.").find("NEXT_BUFFER at byte 2: the pickle uses out-of-band buffers") != std::string::npos);
  CHECK(error_of("\x80\x05N\x98.").find("READONLY_BUFFER at byte 3") != std::string::npos);
  CHECK(error_of("\x80\x04\x8f\x90.").find("ADDITEMS at byte 3") != std::string::npos);  // no MARK

  // strings
  CHECK(error_of("Sabc\n.").find("STRING at byte 0: the STRING argument must be quoted") != std::string::npos);
  CHECK(error_of("S'abc\"\n.").find("must be quoted") != std::string::npos);
  CHECK(error_of("S'\\'\n.").find("lone backslash") != std::string::npos);
  CHECK(error_of("S'\\x4'\n.").find("invalid \\x escape") != std::string::npos);
  CHECK(error_of("\x80\x02X" + le32(2) + "\xc3\x28.").find("BINUNICODE at byte 2: string is not valid UTF-8") != std::string::npos);
  CHECK(error_of("\x80\x04\x8c\x03\xed\xa0\x80.").find("not valid UTF-8") != std::string::npos);  // lone surrogate
  CHECK(error_of("V\\u12\n.").find("truncated \\uXXXX escape") != std::string::npos);
  CHECK(error_of("V\\U00110000\n.").find("out of range") != std::string::npos);
  // raw-unicode-escape: an even run of backslashes does not start an escape
  CHECK(parse("V\\\\u0041\\u0042\n.").as_str() == "\\\\u0041B");
  CHECK(parse("V\xe9\n.").as_str() == "\xc3\xa9");

  // roots that are not values
  CHECK(error_of("cnumpy\nndarray\n.").find("holds the bare global 'numpy.ndarray'") != std::string::npos);
  CHECK(error_of("\x80\x02" + dtype_ops("f8", '<') + ".").find("numpy dtype object on its own") != std::string::npos);
  CHECK(error_of(B("\x80\x02]q\x00h\x00" "a.")).find("contains itself") != std::string::npos);
}

TEST_CASE("long latin1 strings decode as Python's latin1 encoding does, at every block boundary", "[io][pickle]") {
  // UTF-8 of latin1 text by the textbook formula (one byte below 0x80, else C0|v>>6, 80|v&3F):
  // the data numpy pickles at protocol 2 as _codecs.encode(str, 'latin1').
  auto utf8_of = [](const std::string& latin1) {
    std::string u;
    for (const char ch : latin1) {
      const auto v = static_cast<unsigned char>(ch);
      if (v < 0x80) {
        u += static_cast<char>(v);
      } else {
        u += static_cast<char>(0xC0 | (v >> 6));
        u += static_cast<char>(0x80 | (v & 0x3F));
      }
    }
    return u;
  };
  auto encode_pickle = [](const std::string& utf8) {
    return "\x80\x02" "c_codecs\nencode\n" + binunicode(utf8) + binunicode("latin1") + "\x86R.";
  };
  std::mt19937 g(3);
  for (const size_t n : {size_t{63}, size_t{64}, size_t{65}, size_t{130}, size_t{4095}, size_t{4096}, size_t{4097}, size_t{4160}, size_t{9001}}) {
    std::string latin1(n, '\0');
    for (auto& ch : latin1) ch = static_cast<char>(g() & 0xFF);
    if (n > 70) latin1[63] = static_cast<char>(0xE9);  // a two-byte character across the first 64-byte block
    const std::string u = utf8_of(latin1);
    INFO("characters " << n << ", UTF-8 bytes " << u.size());
    CHECK(parse(encode_pickle(u)).as_bytes() == latin1);
    CHECK(parse("\x80\x02" + binunicode(u) + ".").as_str() == u);
  }
  // Invalid UTF-8 at and around the block boundaries, in long strings: refused as before.
  const std::string ascii(4200, 'a');
  for (const size_t at : {size_t{0}, size_t{62}, size_t{63}, size_t{64}, size_t{127}, size_t{4199}}) {
    std::string lone_lead = ascii, lone_cont = ascii, lead_lead = ascii;
    lone_lead[at] = '\xc3';                          // a lead followed by ASCII (or the end)
    lone_cont[at] = '\x80';                          // a continuation after ASCII
    lead_lead[at] = '\xc2';
    if (at + 1 < lead_lead.size()) lead_lead[at + 1] = '\xc3';  // a lead after a lead
    INFO("at byte " << at);
    CHECK(error_of("\x80\x02" + binunicode(lone_lead) + ".").find("string is not valid UTF-8") != std::string::npos);
    CHECK(error_of("\x80\x02" + binunicode(lone_cont) + ".").find("string is not valid UTF-8") != std::string::npos);
    CHECK(error_of("\x80\x02" + binunicode(lead_lead) + ".").find("string is not valid UTF-8") != std::string::npos);
  }
  // Valid UTF-8 beyond latin1 (U+0100 at a block boundary): a string, but not latin1 data.
  std::string wide = ascii;
  wide.replace(63, 2, "\xc4\x80");
  CHECK(parse("\x80\x02" + binunicode(wide) + ".").as_str() == wide);
  CHECK(error_of(encode_pickle(wide)).find("character U+0100 cannot be encoded as latin1") != std::string::npos);
}

TEST_CASE("numpy states are validated", "[io][pickle]") {
  // shape (3,) int64 with 16 bytes of data (crafted; Python 3 refuses these files too)
  for (const char* name : {"bad_array_length_p2.pkl", "bad_array_length_p0.pkl"}) {
    INFO(name);
    try {
      read_pickle(pk(name));
      FAIL("no error");
    } catch (const FormatError& e) {
      CHECK(std::string(e.what()).find("numpy array of shape (3,) <i8 needs 24 bytes of data, the pickle has 16") != std::string::npos);
    }
  }
  const std::string head = "\x80\x02" "cnumpy.core.multiarray\n_reconstruct\ncnumpy\nndarray\n" + std::string("K\x00\x85", 3) +
                           "C\x01" "b\x87R";
  const std::string f8 = dtype_ops("f8", '<');
  const std::string data8 = "C\x08" + std::string("\x00\x00\x00\x00\x00\x00\xf8\x3f", 8);
  // a well-formed one first, so that the failures below are about the state
  const PyValue ok = parse(head + "(K\x01K\x01\x85" + f8 + "\x89" + data8 + "tb.");
  CHECK(ok.as_array().to_double() == std::vector<double>{1.5});
  CHECK(error_of(head + "(K\x01K\x01\x85" + f8 + "\x89]K\x01" "atb.").find("numpy array data is a list: object arrays are not supported") !=
        std::string::npos);
  CHECK(error_of(head + "(K\x01K\x01\x85" + f8 + "tb.").find("numpy array state has 3 items") != std::string::npos);
  CHECK(error_of(head + "(K\x01J\xff\xff\xff\xff\x85" + f8 + "\x89" + data8 + "tb.").find("negative dimension -1") != std::string::npos);
  CHECK(error_of(head + "(K\x01K\x01\x85K\x07\x89" + data8 + "tb.").find("numpy array dtype must be a numpy dtype, got int") !=
        std::string::npos);
  CHECK(error_of(head + "(K\x01(M\xff\xffM\xff\xffM\xff\xffM\xff\xffJ\xff\xff\xff\x7fJ\xff\xff\xff\x7ft" + f8 + "\x89" + data8 + "tb.")
            .find("is too large") != std::string::npos);
  CHECK(error_of(head + "(K\x01K\x01\x85" + f8 + "\x89" + data8 + "tb" + "(K\x01K\x01\x85" + f8 + "\x89" + data8 + "tb.")
            .find("numpy array state given twice") != std::string::npos);
  CHECK(error_of(head + ".").find("never receives its data (BUILD missing)") != std::string::npos);
  CHECK(error_of("\x80\x02" + dtype_ops("O8", '|') + ".").find("dtype 'O8': object arrays") != std::string::npos);
  CHECK(error_of("\x80\x02" + dtype_ops("f8", '!') + ".").find("numpy dtype byte order '!'") != std::string::npos);
  CHECK(error_of("\x80\x02" "cnumpy\ndtype\n" + binunicode("f8") + "\x89\x88\x87R(K\x09tb.").find("numpy dtype state has 1 items") !=
        std::string::npos);
  CHECK(error_of("\x80\x02" "cnumpy\nndarray\n" + std::string("K\x00\x85", 3) + "C\x01" "b\x87" "cnumpy.core.multiarray\n_reconstruct\n" +
                 "\x8c\x01x\x86R.")
            .find("calls a tuple") != std::string::npos);
  // a BUILD on anything else
  CHECK(error_of("]}b.").find("BUILD on a list is not supported") != std::string::npos);
}

TEST_CASE("nesting is bounded without recursion on the input", "[io][pickle]") {
  // 100000 nested lists: EMPTY_LIST chains and nested MARKs
  const size_t n = 100000;
  CHECK(error_of(std::string(n + 1, ']') + std::string(n, 'a') + ".").find("containers nested deeper than 1000 levels") !=
        std::string::npos);
  CHECK(error_of(std::string(n, '(') + std::string(n, 'l') + ".").find("containers nested deeper than 1000 levels") !=
        std::string::npos);
  // the same depth built top-down through the memo: each new list is appended to the previous
  // one after that one is already nested, so only the final result shows the depth
  std::string top_down = B("\x80\x02]q\x00q\x01");
  for (int i = 0; i < 2000; ++i) top_down += "h\x01]q\x01" "a0";
  CHECK(error_of(top_down + ".").find("containers nested deeper than 1000 levels") != std::string::npos);
  // 1000 levels are fine, 1001 are not
  CHECK_NOTHROW(parse(std::string(1000, ']') + std::string(999, 'a') + "."));
  CHECK(error_of(std::string(1001, ']') + std::string(1000, 'a') + ".").find("deeper than 1000") != std::string::npos);
  PickleLimits deep;
  deep.max_depth = 2000;
  CHECK_NOTHROW(parse(std::string(1001, ']') + std::string(1000, 'a') + ".", deep));

  // shared sub-lists: L(k+1) = [Lk, Lk], 60 times — 2^60 leaves if copied, one object each here
  std::string dag = B("\x80\x02]q\x00");
  for (int i = 1; i <= 60; ++i) {
    const char prev = static_cast<char>(i - 1), cur = static_cast<char>(i);
    dag += 'h';
    dag += prev;
    dag += 'h';
    dag += prev;
    dag += "\x86q";
    dag += cur;
    dag += '0';
  }
  dag += 'h';
  dag += static_cast<char>(60);
  dag += '.';
  const PyValue v = parse(dag);
  const PyValue* p = &v;
  int levels = 0;
  while (p->is_tuple()) {
    CHECK(p->as_tuple().size() == 2);
    p = &p->as_tuple()[0];
    ++levels;
  }
  CHECK(levels == 60);
  CHECK(p->is_list());
}

TEST_CASE("data copied through repeated references is capped", "[io][pickle]") {
  // One 600 kB bytes object turned into a numpy array 20 times via the memo: 12 MB of copies
  // from a 600 kB file.
  const std::string big(600000, '\x01');
  std::string s = B("\x80\x05" "cnumpy.core.numeric\n_frombuffer\nq\x00" "B");
  s += le32(static_cast<uint32_t>(big.size()));
  s += big;
  s += "q\x01";
  s += dtype_ops("u1", '|');
  s += "q\x02";
  for (int i = 0; i < 20; ++i) {
    s += B("h\x00(h\x01h\x02J");
    s += le32(600000);
    s += "\x85\x8c\x01" "CtR0";
  }
  s += "N.";
  CHECK(error_of(s).find("copies its own data far beyond its size") != std::string::npos);
  // a single use is fine
  std::string once = "\x80\x05" "cnumpy.core.numeric\n_frombuffer\n(B";
  once += le32(static_cast<uint32_t>(big.size()));
  once += big;
  once += dtype_ops("u1", '|');
  once += "J";
  once += le32(600000);
  once += "\x85\x8c\x01" "CtR.";
  const PyValue a = parse(once);
  CHECK(a.as_array().shape == std::vector<int64_t>{600000});
  CHECK(a.as_array().to_int64()[599999] == 1);
}

TEST_CASE("PyValue accessors check the kind", "[io][pickle]") {
  const PyValue v = parse("(dp0\nVa\nI1\nsVa\nI2\nsI7\nVseven\ns.");
  CHECK(v.get("a")->as_int() == 2);  // the last duplicate wins, as in Python
  CHECK(v.as_dict().size() == 3);
  CHECK(v.as_dict()[2].first.as_int() == 7);
  CHECK(v.kind_name() == "dict");
  try {
    v.as_list();
    FAIL("no error");
  } catch (const FormatError& e) {
    CHECK(std::string(e.what()) == "pickle value: expected list, got dict");
  }
  CHECK_THROWS_AS(v.get("a")->as_str(), FormatError);
  CHECK(PyValue(true).as_int() == 1);
  CHECK(PyValue(int64_t{3}).as_float() == 3.0);
  CHECK_THROWS_AS(PyValue(2.5).as_int(), FormatError);
  CHECK(PyValue().get("a") == nullptr);
  CHECK_THROWS_AS(read_pickle("/nonexistent/x.pkl"), InputError);
}

TEST_CASE("the protocol-2 writer is read back by Python with the right dtypes and values", "[io][pickle]") {
  test::ScratchDir dir("pickle-writer");
  const std::string out = dir / "out.pkl";

  PyValue::Dict frames;
  for (int64_t i = 0; i < 1200; ++i) frames.emplace_back(PyValue(i), PyValue(3 * i + 1));
  PyValue::List many;
  for (int64_t i = 0; i < 1500; ++i) many.push_back(PyValue(i - 700));
  std::string all_bytes;
  for (int i = 0; i < 256; ++i) all_bytes += static_cast<char>(i);

  PyValue::Dict d;
  auto add = [&](const char* k, PyValue v) { d.emplace_back(PyValue(std::string(k)), std::move(v)); };
  add("f4", PyValue(make_array("<f4", {4, 3}, raw_of(std::vector<float>{0.5f, -1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 1e-3f}))));
  add("i8", PyValue(make_array("<i8", {3}, raw_of(std::vector<int64_t>{-5, 1LL << 40, std::numeric_limits<int64_t>::min()}))));
  add("i2", PyValue(make_array("<i2", {4}, raw_of(std::vector<int16_t>{-32768, 32767, 0, 10}))));
  add("u1", PyValue(make_array("|u1", {3}, std::string("\x00\x0a\xff", 3))));
  add("b1", PyValue(make_array("|b1", {2}, std::string("\x01\x00", 2))));
  add("be", PyValue(make_array(">f8", {1}, std::string("\x3f\xf8\x00\x00\x00\x00\x00\x00", 8))));
  add("fortran", PyValue(make_array("<f8", {2, 3}, raw_of(std::vector<double>{0, 3, 1, 4, 2, 5}), true)));
  add("zero_d", PyValue(make_array("<f8", {}, raw_of(std::vector<double>{3.25}))));
  add("empty", PyValue(make_array("<f4", {0, 3}, "")));
  add("big_data", PyValue(make_array("<i4", {100}, raw_of(std::vector<int32_t>(100, -2)))));
  add("four_d", PyValue(make_array("<u2", {1, 1, 2, 1}, raw_of(std::vector<uint16_t>{7, 65535}))));
  add("text", PyValue(std::string("Gr\xc3\xbc\xc3\x9f" "e \xf0\x9f\x98\x80")));
  add("bytes", PyValue(PyValue::Bytes{all_bytes}));
  add("empty_bytes", PyValue(PyValue::Bytes{""}));
  add("ints", PyValue(PyValue::List{PyValue(int64_t{0}), PyValue(int64_t{255}), PyValue(int64_t{256}), PyValue(int64_t{65535}),
                                    PyValue(int64_t{65536}), PyValue(int64_t{-1}), PyValue(int64_t{-2147483648LL}),
                                    PyValue(int64_t{2147483648LL}), PyValue(int64_t{-2147483649LL}),
                                    PyValue(std::numeric_limits<int64_t>::max()), PyValue(std::numeric_limits<int64_t>::min()),
                                    PyValue(int64_t{128}), PyValue(int64_t{-129}), PyValue(int64_t{1LL << 55})}));
  add("float", PyValue(-2.75e-300));
  add("true", PyValue(true));
  add("false", PyValue(false));
  add("none", PyValue());
  add("tuple", PyValue(PyValue::Tuple{{PyValue(int64_t{1}), PyValue(std::string("a")), PyValue(PyValue::Tuple{}),
                                       PyValue(PyValue::Tuple{{PyValue(2.5)}}), PyValue(int64_t{5})}}));
  add("frames", PyValue(std::move(frames)));
  add("many", PyValue(std::move(many)));
  add("nested", PyValue::dict({{PyValue(std::string("FaceTalk_170725_00137_TA")),
                                PyValue::dict({{PyValue(std::string("sentence01")),
                                                PyValue::dict({{PyValue(std::string("sample_rate")), PyValue(int64_t{22000})}})}})}}));
  const PyValue value = PyValue::dict(std::move(d));
  write_pickle(out, value);
  REQUIRE(std::filesystem::exists(out));

  const std::string script = dir / "check.py";
  {
    std::ofstream f(script);
    f << R"PY(
import pickle, pickletools, sys
import numpy as np
path = sys.argv[1]
raw = open(path, 'rb').read()
ops = [(op.name, arg) for op, arg, pos in pickletools.genops(raw)]
assert ops[0] == ('PROTO', 2), ops[0]
assert ('GLOBAL', 'numpy.core.multiarray _reconstruct') in ops
assert any(name == 'BINSTRING' for name, _ in ops)
with open(path, 'rb') as f:
    v = pickle.load(f, encoding='latin1')
def arr(name, dtype, shape, values, fortran=False):
    a = v[name]
    assert isinstance(a, np.ndarray), name
    assert a.dtype == np.dtype(dtype).newbyteorder('='), (name, a.dtype)
    assert a.shape == shape, (name, a.shape)
    assert np.array_equal(a, np.array(values, dtype=dtype).reshape(shape)), (name, a)
    if fortran:
        assert a.flags.f_contiguous and not a.flags.c_contiguous, name
arr('f4', '<f4', (4, 3), [0.5, -1, 2, 3, 4, 5, 6, 7, 8, 9, 10, np.float32(1e-3)])
arr('i8', '<i8', (3,), [-5, 2**40, -2**63])
arr('i2', '<i2', (4,), [-32768, 32767, 0, 10])
arr('u1', '|u1', (3,), [0, 10, 255])
arr('b1', '|b1', (2,), [True, False])
arr('be', '>f8', (1,), [1.5])
arr('fortran', '<f8', (2, 3), [[0, 1, 2], [3, 4, 5]], fortran=True)
arr('zero_d', '<f8', (), 3.25)
arr('empty', '<f4', (0, 3), np.zeros((0, 3)))
arr('big_data', '<i4', (100,), [-2] * 100)
arr('four_d', '<u2', (1, 1, 2, 1), [7, 65535])
assert v['text'] == 'Gr\u00fc\u00dfe \U0001F600', v['text']
assert v['bytes'] == bytes(range(256)), v['bytes']
assert v['empty_bytes'] == b''
assert v['ints'] == [0, 255, 256, 65535, 65536, -1, -2**31, 2**31, -2**31 - 1, 2**63 - 1, -2**63, 128, -129, 2**55], v['ints']
assert all(type(x) is int for x in v['ints'])
assert v['float'] == -2.75e-300
assert v['true'] is True and v['false'] is False and v['none'] is None
assert v['tuple'] == (1, 'a', (), (2.5,), 5)
assert v['frames'] == {i: 3 * i + 1 for i in range(1200)}
assert v['many'] == [i - 700 for i in range(1500)]
assert v['nested'] == {'FaceTalk_170725_00137_TA': {'sentence01': {'sample_rate': 22000}}}
assert list(v.keys())[:3] == ['f4', 'i8', 'i2']
print('ok')
)PY";
  }
  const auto r = test::run(std::string(LIPBENCH_PYTHON) + " " + script + " " + out);
  INFO(r.err);
  CHECK(r.exit_code == 0);
  CHECK(r.out == "ok\n");

  // and lipbench reads its own output back
  const PyValue back = read_pickle(out);
  CHECK(back.get("f4")->as_array().to_float() == std::vector<float>{0.5f, -1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 1e-3f});
  CHECK(back.get("be")->as_array().dtype.descr() == ">f8");
  CHECK(back.get("fortran")->as_array().to_double() == std::vector<double>{0, 1, 2, 3, 4, 5});
  CHECK(back.get("bytes")->as_bytes() == all_bytes);
  CHECK(back.get("ints")->as_list()[10].as_int() == std::numeric_limits<int64_t>::min());
  CHECK(back.get("frames")->as_dict().size() == 1200);
  CHECK(pickle_bytes(back) == pickle_bytes(value));
}

TEST_CASE("the writer refuses values it cannot write and leaves no file", "[io][pickle]") {
  test::ScratchDir dir("pickle-writer-bad");
  const std::string out = dir / "bad.pkl";
  try {
    write_pickle(out, PyValue(PyValue::List{PyValue(std::string("ok")), PyValue(std::string("\xff\xfe"))}));
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK(e.file() == out);
    CHECK(std::string(e.what()).find("str value is not valid UTF-8") != std::string::npos);
  }
  NdArray lying = make_array("<f4", {2}, raw_of(std::vector<float>{1, 2}));
  lying.shape = {3};
  try {
    write_pickle(out, PyValue(lying));
    FAIL("no error");
  } catch (const InputError& e) {
    CHECK(std::string(e.what()) == out + ": array of shape (3,) <f4 has 8 bytes of data");
  }
  CHECK_FALSE(std::filesystem::exists(out));
  CHECK(std::distance(std::filesystem::directory_iterator(dir.path), std::filesystem::directory_iterator()) == 0);
  CHECK_THROWS_AS(write_pickle(dir / "missing/dir/x.pkl", PyValue()), IOError);
}

TEST_CASE("arrays read from a pickle share its memory map and stay valid after the file is gone", "[io][pickle]") {
  // read_pickle maps the file and an array whose bytes lie in it (numpy's raw bytes: protocols 3-5,
  // Python 2 strings) keeps the map instead of a copy; the values must outlive the file's removal
  // and equal what Python wrote.
  for (const char* name : {"big_p2", "big_p4", "obj_p4", "obj_p5", "py2_misc_p2", "py2_templates_p2"}) {
    INFO(name);
    check_fixture(name);
    test::ScratchDir dir("pickle-map");
    const std::string copy = dir / "copy.pkl";
    std::filesystem::copy_file(pk(std::string(name) + ".pkl"), copy);
    const PyValue v = read_pickle(copy);
    std::filesystem::remove(copy);
    check_value(v, load_json(pk(std::string(name) + ".json")), name);
  }
}

}  // namespace LIPBENCH_UNITY_ID
