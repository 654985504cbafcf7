#pragma once
/// \file keywords.hpp
/// The messages of errors raised through the module name the keyword arguments of the Python
/// call, not the CLI flags the C++ core writes into them (docs/PYTHON.md, "Errors"):
///
///   python_message(Call::kEval, "looks like millimetres (...): pass --pred-units mm")
///   // "looks like millimetres (...): pass pred_units=\"mm\""
///
/// Each call has its own table (score's ground-truth rate is `gt_fps=`, eval's `data_fps=`); a
/// flag the call has no keyword for stays as it is. The bindings run their body under in_call(),
/// which tags a lipbench::Error with the call so the exception translator can rewrite it.
#include <exception>
#include <string>
#include <string_view>
#include <utility>

#include "core/error.hpp"

namespace lipbench::python {

/// The Python entry point whose keywords a message is written in.
enum class Call { kEval, kScore, kImitator, kRead, kModel };

/// `text` with every CLI flag of `call`'s table written as the keyword argument, with its value
/// when one follows (`--pred-fps 60` → `pred_fps=60`, `--condition all` → `condition="all"`,
/// `--no-sanity-checks` → `sanity_checks=False`).
std::string python_message(Call call, const std::string& text);

/// The keyword's bare name when `file` (an Error's file()) is exactly a flag of `call`'s table
/// (`--pred-units` → `pred_units`), else `file` unchanged.
std::string python_name(Call call, const std::string& file);

/// The CLI's flag for a library's option name ("pred_units" -> "--pred-units"), the spelling
/// python_message and python_name read (core/error.hpp, OptionError and option_ref).
std::string cli_flag_spelling(std::string_view option);

/// Call::kEval for "eval", ... (for the test hook _lipbench._python_message). \throw InputError
Call call_named(const std::string& name);

/// A lipbench::Error thrown inside a binding, with the call it came from.
struct CallError : std::exception {
  std::exception_ptr inner;
  Call call;
  CallError(std::exception_ptr e, Call c) : inner(std::move(e)), call(c) {}
  const char* what() const noexcept override { return "lipbench error"; }
};

/// Runs f(); a lipbench::Error it throws leaves as a CallError of `call`.
template <class F>
decltype(auto) in_call(Call call, F&& f) {
  try {
    return f();
  } catch (const Error&) {
    throw CallError(std::current_exception(), call);
  }
}

}  // namespace lipbench::python
