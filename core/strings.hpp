#pragma once
/// \file strings.hpp
/// Small string helpers shared by the pipeline and the commands.
///
///   split_commas("static,,ridge") == {"static", "ridge"}
///   split_on("M003_001_0_0", '_') == {"M003", "001", "0", "0"}
#include <string>
#include <vector>

namespace lipbench {

/// Comma list → items, in order (empty items dropped; no trimming).
std::vector<std::string> split_commas(const std::string& s);

/// `s` cut at every `sep`, empty items kept: split_on("a__b", '_') == {"a", "", "b"}, and
/// split_on("", '_') == {""} (file-name fields and spelled-out lists whose count matters).
std::vector<std::string> split_on(const std::string& s, char sep);

/// Items joined with ", " (messages that list names).
std::string join_comma(const std::vector<std::string>& items);

/// The file extension of `path` in lower case, with its dot (".npy"; "" when it has none).
std::string lower_extension(const std::string& path);

/// printf into a std::string: format_string("%g fps", 25.0) == "25 fps".
std::string format_string(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

}  // namespace lipbench
