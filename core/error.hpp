#pragma once
/// \file error.hpp
/// The error hierarchy of lipbench (docs/ARCHITECTURE.md, "Errors"). Every error a user can cause derives from
/// lipbench::Error; cli/ turns them into one line on stderr and exit code 2.
///
///   throw lipbench::FormatError(path, "npy header is truncated");
///   // what(): "<path>: npy header is truncated"
///
/// Libraries name a job's options, not a front end's flags (docs/ARCHITECTURE.md, "Errors"): an
/// option is named as its request field (`pred_units`, `condition`), and a front end spells it
/// as its users write it (cli/: `--pred-units`; python/: `pred_units=`):
///
///   throw lipbench::OptionError("pred_units", "expected m, cm or mm, got 'km'");
///   throw lipbench::FormatError(path, "looks like millimetres: pass " + lipbench::option_ref("pred_units") + " mm");
///   // what(): "pred_units: expected m, cm or mm, got 'km'", "<path>: looks like millimetres: pass pred_units mm"
///   // lipbench eval prints "--pred-units: expected m, cm or mm, got 'km'" (cli/option_names.hpp)
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace lipbench {

/// How a front end writes an option's name ("pred_units" -> "--pred-units" for the CLI).
using OptionSpelling = std::function<std::string(std::string_view option)>;

/// `option` (a request field's name) marked inside an error's reason, for a front end to spell
/// (Error::text); what() and reason() write it bare. The marks are two control characters
/// that no message otherwise holds.
inline std::string option_ref(std::string_view option) {
  return "\x01" + std::string(option) + "\x02";
}

/// `text` with every option_ref spelled by `spell` (bare when `spell` is empty).
inline std::string spell_options(const std::string& text, const OptionSpelling& spell) {
  std::string out;
  out.reserve(text.size());
  for (size_t i = 0; i < text.size();) {
    const size_t open = text.find('\x01', i);
    const size_t close = open == std::string::npos ? open : text.find('\x02', open);
    if (close == std::string::npos) {
      out.append(text, i, std::string::npos);
      break;
    }
    out.append(text, i, open - i);
    const std::string_view name(text.data() + open + 1, close - open - 1);
    out += spell ? spell(name) : std::string(name);
    i = close + 1;
  }
  return out;
}

/// The name of an in-memory input an error is about, where the code that finds the fault has no
/// file to name: the argument as its caller knows it ("lip region", "frame rates", "sequence").
/// A caller that knows the file the input came from re-locates the error there
/// (rethrow_located), keeping the input's name at the head of the reason:
///
///   throw lipbench::InputError(lipbench::InputName("lip region"), "index 5100 is outside [0, 5023)");
///   // what(): "lip region: index 5100 is outside [0, 5023)"
///   // re-located by the scoring engine: "pred/s01.npy: lip region: index 5100 is outside [0, 5023)"
struct InputName {
  explicit InputName(std::string input) : name(std::move(input)) {}
  std::string name;
};

/// Base of all lipbench errors. `file()` is the file the error is about; for an OptionError it is
/// the option's name, for an error built from an InputName the input's name. Every error a
/// library throws names one of the three (a source rule: tests/source_rules.py).
class Error : public std::runtime_error {
 public:
  Error(std::string file, const std::string& reason) : Error(std::move(file), reason, Names::kFile) {}
  Error(InputName input, const std::string& reason) : Error(std::move(input.name), reason, Names::kInput) {}
  const std::string& file() const noexcept { return file_; }
  /// The reason, options written bare.
  const std::string& reason() const noexcept { return reason_; }
  /// True when file() is an option's name (OptionError), which a front end spells.
  bool names_option() const noexcept { return names_ == Names::kOption; }
  /// True when file() is an in-memory input's name (InputName), not a path.
  bool names_input() const noexcept { return names_ == Names::kInput; }
  /// file() as a front end shows it: an option's name spelled by `spell`, a path as it is.
  std::string file_text(const OptionSpelling& spell) const {
    return names_option() && spell ? spell(file_) : file_;
  }
  /// The reason with its option_ref() marks, for an error that re-throws it under another file.
  const std::string& marked_reason() const noexcept { return marked_reason_; }
  /// marked_reason(), led by the input's name when the error names an input ("lip region: ..."):
  /// the reason of this error re-thrown under a file.
  std::string located_reason() const { return names_input() ? file_ + ": " + marked_reason_ : marked_reason_; }
  /// The reason with its option_ref()s spelled by `spell`.
  std::string reason_text(const OptionSpelling& spell) const { return spell_options(marked_reason_, spell); }
  /// The one line, "FILE: REASON", in a front end's spelling; what() is text({}).
  std::string text(const OptionSpelling& spell) const {
    const std::string f = file_text(spell), r = reason_text(spell);
    return f.empty() ? r : f + ": " + r;
  }

 protected:
  enum class Names { kFile, kOption, kInput };
  Error(std::string file, const std::string& reason, Names names)
      : std::runtime_error(file.empty() ? spell_options(reason, {}) : file + ": " + spell_options(reason, {})),
        file_(std::move(file)), reason_(spell_options(reason, {})), marked_reason_(reason), names_(names) {}

 private:
  std::string file_;
  std::string reason_;
  std::string marked_reason_;
  Names names_;
};

/// Bad arguments or unusable input files (missing, wrong kind, inconsistent with each other).
class InputError : public Error {
 public:
  using Error::Error;

 protected:
  InputError(std::string file, const std::string& reason, Names names) : Error(std::move(file), reason, names) {}
};

/// A bad value of one of a job's options, or options that do not go together: `option` is its
/// name as the library knows it (the request field: "pred_units", "condition", "split"), never a
/// front end's flag. An InputError (exit code 2, the same catch sites); file() is the option.
class OptionError : public InputError {
 public:
  OptionError(std::string option, const std::string& reason) : InputError(std::move(option), reason, Names::kOption) {}
  const std::string& option() const noexcept { return file(); }
};

/// An input file or folder that does not exist. An InputError like any other (the CLI prints the
/// same one line, exit 2); the Python module raises it as FileNotFoundError (docs/PYTHON.md).
class NotFoundError : public InputError {
 public:
  using InputError::InputError;
};

/// A file of a kind lipbench does not read (an unknown extension, a plain file where a folder or
/// a lipbench .h5 store is expected). An InputError for the CLI; lipbench.UnsupportedFormat in Python.
class UnsupportedFormatError : public InputError {
 public:
  using InputError::InputError;
};

/// Malformed data inside a file (truncated, lying header, hostile pickle, NaN in vertices...).
class FormatError : public InputError {
 public:
  using InputError::InputError;
};

/// Operating-system failures while writing results (disk full, read-only folder).
class IOError : public Error {
 public:
  using Error::Error;
};

/// The user interrupted a long operation (SIGINT/SIGTERM).
class Interrupted : public Error {
 public:
  Interrupted() : Error("", "interrupted") {}
};

/// Inside a catch block: re-throws the exception being handled located in `file` when it is a
/// lipbench::Error that names no file (an empty name, or an InputName, which then leads the reason
/// as located_reason() writes it), of the same class; an error that names a file, an option's
/// error, an interruption and every other exception propagate unchanged.
[[noreturn]] inline void rethrow_located(const std::string& file) {
  try {
    throw;
  } catch (const OptionError&) {
    throw;
  } catch (const Interrupted&) {
    throw;
  } catch (const Error& e) {
    if (!e.file().empty() && !e.names_input()) throw;
    const std::string reason = e.located_reason();
    if (dynamic_cast<const NotFoundError*>(&e)) throw NotFoundError(file, reason);
    if (dynamic_cast<const UnsupportedFormatError*>(&e)) throw UnsupportedFormatError(file, reason);
    if (dynamic_cast<const FormatError*>(&e)) throw FormatError(file, reason);
    if (dynamic_cast<const InputError*>(&e)) throw InputError(file, reason);
    if (dynamic_cast<const IOError*>(&e)) throw IOError(file, reason);
    throw Error(file, reason);
  }
}

}  // namespace lipbench
