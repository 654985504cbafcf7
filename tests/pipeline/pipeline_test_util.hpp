#pragma once
// Helpers of the in-process pipeline tests: the request `lipbench eval` builds from its flags, and
// the error a job throws (the line `lipbench` prints after "lipbench: " before it exits 2).
#include <catch2/catch.hpp>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "pipeline/evaluate.hpp"

namespace lipbench::test {

/// What `lipbench eval --data <data> --pred <pred> --quiet` hands to pipeline::evaluate_predictions:
/// the flags' defaults, no progress bar; two threads (results are identical for any count).
inline pipeline::EvalRequest eval_request(const std::string& data, const std::string& pred) {
  pipeline::EvalRequest r;
  r.data = data;
  r.pred = pred;
  r.progress = false;
  r.threads = 2;
  r.command_line = "lipbench eval (in-process test)";
  return r;
}

/// `--pred-fps <fps>` (the flag also records that it was given).
inline pipeline::EvalRequest& with_pred_fps(pipeline::EvalRequest& r, double fps) {
  r.pred_fps = fps;
  r.pred_fps_given = true;
  return r;
}

/// The result JSON of `r` (what `eval --json` writes).
inline nlohmann::json eval_result(const pipeline::EvalRequest& r) { return pipeline::evaluate_predictions(r).json; }

/// The message of the lipbench::Error that `f` throws; the test fails when it throws none. The
/// message is one line, as the CLI prints it.
template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    const std::string what = e.what();
    INFO(what);
    CHECK(what.find('\n') == std::string::npos);
    return what;
  }
  FAIL("expected a lipbench::Error");
  return {};
}

/// The message of the error evaluate_predictions(r) throws (see error_of).
inline std::string eval_error(const pipeline::EvalRequest& r) {
  return error_of([&] { pipeline::evaluate_predictions(r); });
}

/// True when one of `lines` contains `part`.
inline bool any_contains(const std::vector<std::string>& lines, const std::string& part) {
  for (const auto& l : lines)
    if (l.find(part) != std::string::npos) return true;
  return false;
}

}  // namespace lipbench::test
