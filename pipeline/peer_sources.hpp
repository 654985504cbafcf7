#pragma once
/// \file peer_sources.hpp
/// The peers' repositories and the commits whose scripts lipbench's presets and printed scales
/// follow (docs/METRICS.md cites the same file@commit): one place for the protocol presets
/// (evaluate.cpp) and the printed scales (printed_scale.cpp), so the two cannot disagree.
#include <nlohmann/json.hpp>

namespace lipbench::pipeline::peer {

inline constexpr const char* kImitator = "bala1144/Imitator";
inline constexpr const char* kImitatorCommit = "f7bfa82cf640876a1448e0408045d3f026bcd3be";
inline constexpr const char* kCodeTalker = "Doubiiu/CodeTalker";
inline constexpr const char* kCodeTalkerCommit = "1b7cb95a637bda670bd39369bae1bf10299b5339";
inline constexpr const char* kFaceDiffuser = "uuembodiedsocialai/FaceDiffuser";
inline constexpr const char* kFaceDiffuserCommit = "8d480dfc40df9af93b96cace5336b506f7b787bb";
inline constexpr const char* k3DiFACE = "bala1144/3DiFACE";
inline constexpr const char* k3DiFACECommit = "d0fd0b1d167ce06450ab1ea9274e82c64886b895";
inline constexpr const char* kProbTalk3D = "uuembodiedsocialai/ProbTalk3D";
inline constexpr const char* kProbTalk3DCommit = "277ebf335494f16ae9a77e3c165ab1bca483f89d";
/// Pull request #3090 as merged into master (its branch commits 1f7849e, 065b511 are not on master).
inline constexpr const char* kTorchmetrics = "Lightning-AI/torchmetrics";
inline constexpr const char* kTorchmetricsCommit = "5b8b757c71d1b0f0f056c0df63e3fd772974e8b0";

/// {"repository", "path", "commit"}: one entry of a preset's or a printed scale's `source`.
inline nlohmann::json source(const char* repo, const char* path, const char* commit) {
  return {{"repository", repo}, {"path", path}, {"commit", commit}};
}
/// The short name the preset tables use for source().
inline constexpr auto src = source;

}  // namespace lipbench::pipeline::peer
