#pragma once
/// \file escape.hpp
/// Text for the report's three markups and its CSV files, and base64 for the HTML's embedded
/// images.
///
///   html_escape("a<b")   // "a&lt;b"
///   md_escape("x|y")     // "x\|y" (a table cell)
///   tex_escape("l2_lip") // "l2\_lip"
///   csv_field("a,b")     // "\"a,b\""
///   base64("foo")        // "Zm9v"
#include <string>

namespace lipbench::reports {

/// & < > " as entities.
std::string html_escape(const std::string& s);
/// '|' as "\|", so that a value cannot end a Markdown table cell.
std::string md_escape(const std::string& s);
/// LaTeX's special characters _ % & # $ ^ { } ~ \ as commands that print them.
std::string tex_escape(const std::string& s);
/// A CSV field (RFC 4180): as it is, or in double quotes with inner quotes doubled when it holds
/// a comma, a quote or a newline.
std::string csv_field(const std::string& s);
/// RFC 4648 base64 with padding (for data URIs).
std::string base64(const std::string& bytes);

}  // namespace lipbench::reports
