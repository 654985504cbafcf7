#pragma once
/// \file option_names.hpp
/// The libraries name a job's options as their request fields (`pred_units`, core/error.hpp's
/// OptionError and option_ref); the CLI writes them as its flags (`--pred-units`). The table is
/// derived from the CLI11 definitions themselves: each long flag `--a-b` of every command names
/// the option `a_b`, so a flag renamed in cli/ is renamed in every message with it.
///
///   cli::learn_flags(app);                     // once, after every add_<command>(app)
///   cli::error_line(OptionError("pred_units", "expected m, cm or mm, got 'km'"))
///   // "--pred-units: expected m, cm or mm, got 'km'"
#include <string>
#include <string_view>

#include <CLI/CLI.hpp>

#include "core/error.hpp"

namespace lipbench::cli {

/// Records the long flags of `app` and of all its subcommands, recursively.
void learn_flags(const CLI::App& app);

/// The flag that sets `option` ("pred_units" -> "--pred-units"); an option no command has a flag
/// for is written as it is.
std::string flag_of(std::string_view option);

/// `e`'s one line as the CLI prints it: its option (an OptionError) and every option named in its
/// reason spelled as flags.
std::string error_line(const Error& e);

}  // namespace lipbench::cli
