#pragma once
/// \file synth_internal.hpp
/// Small shared pieces of the synthetic generator (synth_face.cpp, synth_motion.cpp); not part of
/// the public API.
#include <array>
#include <cmath>

#include "preprocess/synth.hpp"

namespace lipbench::preprocess {

/// Hermite smoothstep of x from a (0) to b (1), clamped.
double smoothstep(double a, double b, double x);
/// exp(−½(x/s)²).
inline double gauss1(double x, double s) { return std::exp(-0.5 * (x / s) * (x / s)); }
/// exp(−½((dt/st)² + (dp/sp)²)).
double gauss2(double dt, double dp, double st, double sp);
/// cos²(πs/2) for |s| < 1, else 0: the lips' horizontal profile in mouth half-widths.
double lip_profile(double s);
/// Template position of the surface point (theta, phi) on the given lip side, meters.
std::array<double, 3> head_point(double theta, double phi, int side, double mouth_theta, double mouth_half,
                                 const HeadShape& shape);

}  // namespace lipbench::preprocess
