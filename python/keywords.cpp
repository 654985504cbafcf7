#include "python/keywords.hpp"

#include <array>
#include <cctype>
#include <cstdlib>
#include <string_view>
#include <vector>

namespace lipbench::python {
namespace {

/// How a flag's value is written as a Python argument.
enum class Kind {
  kSwitch,  ///< no value: the flag becomes a fixed text (`--pred-offsets` → `pred_offsets=True`)
  kNumber,  ///< `--pred-fps 60` → `pred_fps=60` (also a placeholder: `--sample K` → `sample=K`)
  kText,    ///< `--condition all` → `condition="all"`, alternatives `m|cm|mm` → `"m"|"cm"|"mm"`
  kPair,    ///< `--lip-pair U,L` → `lip_pair=(U, L)`
};

struct Keyword {
  std::string_view flag;     ///< without the leading "--"
  std::string_view keyword;  ///< the Python argument's name
  Kind kind;
  std::string_view as_switch = {};  ///< kSwitch: what the flag becomes
};

// The keyword arguments of python/module.cpp (lipbench.eval) and python/extras.cpp; a CLI flag
// of eval that the call does not take (--landmark-ids, --upper-face, --lips-region, --json ...)
// is left out and stays in the message as written.
constexpr std::array kEval{
    Keyword{"data", "data", Kind::kText},
    Keyword{"pred", "pred", Kind::kText},
    Keyword{"split", "split", Kind::kText},
    Keyword{"regions", "regions", Kind::kText},
    Keyword{"metrics", "metrics", Kind::kText},
    Keyword{"lip-pair", "lip_pair", Kind::kPair},
    Keyword{"pred-fps", "pred_fps", Kind::kNumber},
    Keyword{"data-fps", "data_fps", Kind::kNumber},
    Keyword{"condition", "condition", Kind::kText},
    Keyword{"landmarks", "landmarks", Kind::kText},
    Keyword{"mesh", "mesh", Kind::kText},
    Keyword{"pred-units", "pred_units", Kind::kText},
    Keyword{"pred-offsets", "pred_offsets", Kind::kSwitch, "pred_offsets=True"},
    Keyword{"no-sanity-checks", "sanity_checks", Kind::kSwitch, "sanity_checks=False"},
    Keyword{"require-complete", "require_complete", Kind::kSwitch, "require_complete=True"},
    Keyword{"threads", "threads", Kind::kNumber},
    Keyword{"subject", "subject", Kind::kText},
    Keyword{"protocol", "protocol", Kind::kText},
    Keyword{"sample", "sample", Kind::kNumber},
    Keyword{"sample-metrics", "sample_metrics", Kind::kText},
    Keyword{"sample-naming", "sample_naming", Kind::kText},
    Keyword{"pred-resample", "pred_resample", Kind::kText},
    Keyword{"protocol-force", "protocol_force", Kind::kSwitch, "protocol_force=True"},
    Keyword{"shard", "shard", Kind::kText},
    Keyword{"pred-params", "pred_params", Kind::kText},
    Keyword{"flame-model", "flame_model", Kind::kText},
    Keyword{"basis", "basis", Kind::kText},
    Keyword{"basis-channels", "basis_channels", Kind::kText},
};

// lipbench.score / lipbench.Scorer: the ground truth's rate is gt_fps=, the mesh faces= .
constexpr std::array kScore{
    Keyword{"regions", "regions", Kind::kText},
    Keyword{"metrics", "metrics", Kind::kText},
    Keyword{"lip-pair", "lip_pair", Kind::kPair},
    Keyword{"pred-fps", "pred_fps", Kind::kNumber},
    Keyword{"data-fps", "gt_fps", Kind::kNumber},
    Keyword{"landmarks", "landmarks", Kind::kText},
    Keyword{"mesh", "faces", Kind::kText},
    Keyword{"landmark-ids", "landmark_ids", Kind::kPair},
    Keyword{"pred-units", "pred_units", Kind::kText},
    Keyword{"pred-offsets", "pred_offsets", Kind::kSwitch, "pred_offsets=True"},
    Keyword{"no-sanity-checks", "sanity_checks", Kind::kSwitch, "sanity_checks=False"},
};

// lipbench.Imitator(path).predict(audio, template, condition=, sample_rate=) (`lipbench run`'s flags).
constexpr std::array kImitator{
    Keyword{"model", "path", Kind::kText},
    Keyword{"audio", "audio", Kind::kText},
    Keyword{"template", "template", Kind::kText},
    Keyword{"condition", "condition", Kind::kNumber},
};

// lipbench.Model(path, arch=, dataset=, vqvae=, config=).predict(audio, template, condition=, sample_rate=).
constexpr std::array kModel{
    Keyword{"model", "path", Kind::kText},       Keyword{"arch", "arch", Kind::kText},
    Keyword{"dataset", "dataset", Kind::kText},  Keyword{"vqvae", "vqvae", Kind::kText},
    Keyword{"config", "config", Kind::kText},    Keyword{"audio", "audio", Kind::kText},
    Keyword{"template", "template", Kind::kText}, Keyword{"condition", "condition", Kind::kText},
};

struct Table {
  const Keyword* begin;
  const Keyword* end;
};

Table table_of(Call c) {
  switch (c) {
    case Call::kEval: return {kEval.data(), kEval.data() + kEval.size()};
    case Call::kScore: return {kScore.data(), kScore.data() + kScore.size()};
    case Call::kImitator: return {kImitator.data(), kImitator.data() + kImitator.size()};
    case Call::kModel: return {kModel.data(), kModel.data() + kModel.size()};
    case Call::kRead: break;
  }
  return {nullptr, nullptr};
}

const Keyword* find(Call c, std::string_view flag) {
  const Table t = table_of(c);
  for (const Keyword* k = t.begin; k != t.end; ++k)
    if (k->flag == flag) return k;
  return nullptr;
}

/// Hints whose value is several words, written out for Python as a whole.
struct Phrase {
  Call call;
  std::string_view cli, python;
};
constexpr std::array kPhrases{
    Phrase{Call::kEval, "--regions FLAME_masks.pkl|regions.json|index file",
           "regions= (the path of a FLAME_masks.pkl, a regions.json or an index file)"},
};

bool flag_char(char c) { return std::islower(static_cast<unsigned char>(c)) || std::isdigit(static_cast<unsigned char>(c)) || c == '-'; }

/// Words that follow a flag in lipbench's messages without being its value ("check --pred-fps and --data-fps").
bool is_word(std::string_view t) {
  static constexpr std::string_view kWords[] = {"and", "or", "was", "were", "is", "are", "with", "to", "the",
                                     "a", "an", "for", "not", "if", "given", "needs", "need", "cannot", "can", "which",
                                     "scores", "score", "only", "then", "but", "of", "in", "on", "at", "as", "from",
                                     "when", "unless", "must", "would", "also", "instead", "already", "other", "than",
                                     "that", "it", "sets", "takes", "file", "files"};
  for (auto w : kWords)
    if (t == w) return true;
  return false;
}

bool is_number(std::string_view t) {
  if (t.empty()) return false;
  const std::string s(t);
  char* end = nullptr;
  std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}

/// A placeholder of the CLI's help (`K`, `N`, `FLOAT`): capital letters only.
bool is_placeholder(std::string_view t) {
  if (t.empty() || t.size() > 6) return false;
  for (char c : t)
    if (!std::isupper(static_cast<unsigned char>(c))) return false;
  return true;
}

std::vector<std::string_view> split(std::string_view t, char sep) {
  std::vector<std::string_view> out;
  size_t start = 0;
  for (size_t i = 0; i <= t.size(); ++i)
    if (i == t.size() || t[i] == sep) {
      out.push_back(t.substr(start, i - start));
      start = i + 1;
    }
  return out;
}

/// The Python spelling of `value` for `k`, or "" when `value` is not one.
std::string rendered(const Keyword& k, std::string_view value) {
  if (value.empty() || is_word(value)) return "";
  const std::string name(k.keyword);
  switch (k.kind) {
    case Kind::kSwitch: return "";
    case Kind::kNumber:
      if (is_number(value) || is_placeholder(value)) return name + "=" + std::string(value);
      return "";
    case Kind::kPair: {
      const auto parts = split(value, ',');
      if (parts.size() != 2 || parts[0].empty() || parts[1].empty()) return "";
      return name + "=(" + std::string(parts[0]) + ", " + std::string(parts[1]) + ")";
    }
    case Kind::kText: {
      const char c0 = value.front();
      if (!std::isalnum(static_cast<unsigned char>(c0)) && c0 != '_' && c0 != '.' && c0 != '/' && c0 != '~') return "";
      std::string out = name + "=";
      const auto alternatives = split(value, '|');
      for (size_t i = 0; i < alternatives.size(); ++i)
        out += (i ? "|\"" : "\"") + std::string(alternatives[i]) + "\"";
      return out;
    }
  }
  return "";
}

bool starts_at(const std::string& s, size_t i, std::string_view p) { return s.compare(i, p.size(), p) == 0; }

}  // namespace

std::string python_message(Call call, const std::string& text) {
  std::string out;
  out.reserve(text.size());
  size_t i = 0;
  while (i < text.size()) {
    const bool boundary = i == 0 || std::string_view(" ([{'\"`,;=").find(text[i - 1]) != std::string_view::npos;
    if (!boundary || !starts_at(text, i, "--") || i + 2 >= text.size() ||
        !std::islower(static_cast<unsigned char>(text[i + 2]))) {
      out += text[i++];
      continue;
    }
    bool phrased = false;
    for (const Phrase& p : kPhrases)
      if (p.call == call && starts_at(text, i, p.cli)) {
        out += p.python;
        i += p.cli.size();
        phrased = true;
        break;
      }
    if (phrased) continue;
    size_t j = i + 2;
    while (j < text.size() && flag_char(text[j])) ++j;
    const Keyword* k = find(call, std::string_view(text).substr(i + 2, j - i - 2));
    if (!k) {  // not a keyword of this call: as written
      out.append(text, i, j - i);
      i = j;
      continue;
    }
    if (k->kind == Kind::kSwitch) {
      out += k->as_switch;
      i = j;
      continue;
    }
    // A value follows after one space: up to the next space, without trailing punctuation.
    if (j + 1 < text.size() && text[j] == ' ') {
      size_t e = j + 1;
      while (e < text.size() && !std::isspace(static_cast<unsigned char>(text[e])) && text[e] != '(' && text[e] != '"')
        ++e;
      size_t v_end = e;
      while (v_end > j + 1 && std::string_view(",;:).").find(text[v_end - 1]) != std::string_view::npos) --v_end;
      const std::string r = rendered(*k, std::string_view(text).substr(j + 1, v_end - j - 1));
      if (!r.empty()) {
        out += r;
        i = v_end;
        continue;
      }
    }
    out += std::string(k->keyword) + "=";
    i = j;
  }
  return out;
}

std::string python_name(Call call, const std::string& file) {
  if (file.size() < 3 || file.compare(0, 2, "--") != 0) return file;
  const Keyword* k = find(call, std::string_view(file).substr(2));
  return k ? std::string(k->keyword) : file;
}

std::string cli_flag_spelling(std::string_view option) {
  std::string flag = "--" + std::string(option);
  for (char& c : flag)
    if (c == '_') c = '-';
  return flag;
}

Call call_named(const std::string& name) {
  if (name == "eval") return Call::kEval;
  if (name == "score") return Call::kScore;
  if (name == "imitator") return Call::kImitator;
  if (name == "read") return Call::kRead;
  if (name == "model") return Call::kModel;
  throw InputError("call", "expected eval, score, imitator, model or read, not '" + name + "'");
}

}  // namespace lipbench::python
