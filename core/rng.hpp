#pragma once
/// \file rng.hpp
/// lipbench's one pseudo-random generator: xoshiro256** (Blackman & Vigna) with its state filled
/// by four splitmix64 draws from the seed. The same sequence on every platform and compiler, so
/// synthetic data, reference draws, dropout masks and shuffles are reproducible from their seeds
/// (docs/SYNTH.md, docs/ADAPT.md, docs/MODEL.md "Draw order").
///
///   Rng r(7);                                   // or Rng::derive(seed, "subject 3 style")
///   double u = r.uniform();                     // [0, 1), 53 random bits
///   int k = r.below(10);                        // [0, 10)
#include <cstdint>
#include <string>

namespace lipbench {

/// One splitmix64 step: advances `state` by the golden-ratio increment and returns the mixed value.
uint64_t splitmix64(uint64_t& state);

class Rng {
 public:
  explicit Rng(uint64_t seed);
  uint64_t next();
  double uniform();                    ///< [0, 1): (next() >> 11) · 2⁻⁵³
  double uniform(double lo, double hi);
  double normal();                     ///< standard normal (Box–Muller)
  int below(int n);                    ///< [0, n): next() mod n
  /// An independent stream for a named purpose (e.g. "subject 3 style"): seed ^ FNV-1a(purpose),
  /// one splitmix64 step, that value as the seed. Adding draws in one place does not shift others.
  static Rng derive(uint64_t seed, const std::string& purpose);

 private:
  uint64_t s_[4];
};

}  // namespace lipbench
