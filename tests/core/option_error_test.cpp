#include <catch2/catch.hpp>

#include <string>

#include "core/error.hpp"
namespace LIPBENCH_UNITY_ID {  // this file's names stay its own in a unity build (tests/CMakeLists.txt)

using namespace lipbench;

namespace {
// A front end's spelling, written out here as the CLI's convention (cli/option_names.cpp derives
// it from the CLI11 definitions): "pred_units" -> "--pred-units".
std::string as_flag(std::string_view option) {
  std::string s = "--" + std::string(option);
  for (char& c : s)
    if (c == '_') c = '-';
  return s;
}
}  // namespace

TEST_CASE("OptionError names the option as the library knows it, and a front end spells it", "[core]") {
  const OptionError e("pred_units", "expected m, cm or mm, got 'km'");
  CHECK(e.option() == "pred_units");
  CHECK(e.file() == "pred_units");
  CHECK(e.names_option());
  CHECK(std::string(e.what()) == "pred_units: expected m, cm or mm, got 'km'");
  CHECK(e.text(as_flag) == "--pred-units: expected m, cm or mm, got 'km'");
  CHECK(e.file_text(as_flag) == "--pred-units");
  // An InputError: exit code 2 and the catch sites of every InputError.
  CHECK_THROWS_AS(throw OptionError("split", "no such split"), InputError);
}

TEST_CASE("option_ref names other options inside any error's reason", "[core]") {
  const FormatError e("/p/a.npy", "looks like millimetres: pass " + option_ref("pred_units") + " mm");
  CHECK(std::string(e.what()) == "/p/a.npy: looks like millimetres: pass pred_units mm");
  CHECK(e.reason() == "looks like millimetres: pass pred_units mm");
  CHECK(!e.names_option());
  // The path is not an option: only the reference is spelled.
  CHECK(e.text(as_flag) == "/p/a.npy: looks like millimetres: pass --pred-units mm");
  CHECK(e.text({}) == e.what());

  const OptionError both("protocol_force", "needs " + option_ref("protocol") + " (the preset)");
  CHECK(both.text(as_flag) == "--protocol-force: needs --protocol (the preset)");
  CHECK(both.text([](std::string_view o) { return std::string(o) + "="; }) == "protocol_force=: needs protocol= (the preset)");

  // Re-thrown under another file, the marks survive (marked_reason) and are spelled at the end.
  const InputError again("/p/b.npy", e.marked_reason());
  CHECK(again.text(as_flag) == "/p/b.npy: looks like millimetres: pass --pred-units mm");

  // A reason without references, and an unclosed mark, come out as they are.
  CHECK(spell_options("no options here", as_flag) == "no options here");
  CHECK(spell_options("x \x01open", as_flag) == "x \x01open");
}

TEST_CASE("InputName names an in-memory input, and rethrow_located places it in a file", "[core]") {
  const FormatError e(InputName("lip region"), "index 5100 is outside [0, 5023)");
  CHECK(e.names_input());
  CHECK(!e.names_option());
  CHECK(e.file() == "lip region");
  CHECK(std::string(e.what()) == "lip region: index 5100 is outside [0, 5023)");
  CHECK(e.located_reason() == "lip region: index 5100 is outside [0, 5023)");

  // Re-located: the class is kept, the input's name leads the reason, option marks survive.
  auto relocate = [](auto make) -> std::string {
    try {
      try {
        make();
      } catch (...) {
        rethrow_located("/p/s01.npy");
      }
    } catch (const FormatError& x) {
      return "FormatError|" + x.file() + "|" + x.text(as_flag);
    } catch (const OptionError& x) {
      return "OptionError|" + x.file() + "|" + x.text(as_flag);
    } catch (const InputError& x) {
      return "InputError|" + x.file() + "|" + x.text(as_flag);
    } catch (const Error& x) {
      return "Error|" + x.file() + "|" + x.text(as_flag);
    } catch (const std::exception& x) {
      return std::string("std|") + x.what();
    }
    return "nothing";
  };
  CHECK(relocate([&] { throw e; }) == "FormatError|/p/s01.npy|/p/s01.npy: lip region: index 5100 is outside [0, 5023)");
  CHECK(relocate([] { throw InputError(InputName("sequence"), "needs " + option_ref("min_frames") + " 2"); }) ==
        "InputError|/p/s01.npy|/p/s01.npy: sequence: needs --min-frames 2");
  // An empty name is located as it is (no name to keep).
  CHECK(relocate([] { throw InputError("", "no frames"); }) == "InputError|/p/s01.npy|/p/s01.npy: no frames");
  // An error that names its file, an option's error, an interruption and other exceptions pass unchanged.
  CHECK(relocate([] { throw FormatError("/p/gt.npy", "NaN in frame 3"); }) == "FormatError|/p/gt.npy|/p/gt.npy: NaN in frame 3");
  CHECK(relocate([] { throw OptionError("metrics", "unknown metric 'x'"); }) == "OptionError|metrics|--metrics: unknown metric 'x'");
  CHECK(relocate([] { throw Interrupted(); }) == "Error||interrupted");
  CHECK(relocate([] { throw std::runtime_error("not ours"); }) == "std|not ours");
}

}  // namespace LIPBENCH_UNITY_ID
