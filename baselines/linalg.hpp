#pragma once
/// \file linalg.hpp
/// The linear algebra of the `ridge` baseline: PCA of the training offsets and closed-form ridge
/// regression. Single-threaded Eigen, so results are bit-identical for any thread count.
///
///   Pca p = fit_pca(offsets, {.explained = 0.99});       // offsets: N×D, one frame per row
///   Eigen::MatrixXd coeff = (offsets.rowwise() - p.mean.transpose()) * p.components.transpose();
///   Eigen::MatrixXd W = ridge_solve(X, coeff, 10.0);     // (XᵀX + λI)⁻¹ XᵀY
#include <Eigen/Core>
#include <cstdint>

namespace lipbench::baselines {

struct PcaOptions {
  double explained = 0.99;   ///< keep the fewest components whose variance ratio sums to ≥ this
  int max_components = 64;   ///< upper bound on K
  /// Exact eigendecomposition (of XᵀX or XXᵀ, whichever is smaller) when min(N, D) ≤ this;
  /// otherwise a randomized range finder (Halko et al. 2011, 6 power iterations, 16 extra columns)
  /// followed by an exact SVD of the small projected matrix.
  int64_t exact_limit = 1500;
  uint64_t seed = 1;         ///< for the random test matrix of the randomized path
};

struct Pca {
  Eigen::VectorXd mean;               ///< D, column means of the data
  Eigen::MatrixXd components;         ///< K×D, orthonormal rows, sign: largest |entry| positive
  Eigen::VectorXd explained_variance; ///< K, s_k² / (N − 1) (numpy/sklearn convention)
  Eigen::VectorXd explained_ratio;    ///< K, s_k² / ‖X − mean‖_F²
  double total_variance = 0;          ///< ‖X − mean‖_F² / (N − 1)
  bool exact = true;                  ///< which path computed it
};

/// PCA of the rows of X (N×D, N ≥ 2). \throw InputError for N < 2 or D = 0, or options out of range
Pca fit_pca(const Eigen::MatrixXd& X, const PcaOptions& opt = {});

/// Closed-form ridge regression: W = (XᵀX + λI)⁻¹ XᵀY by Eigen's LDLT. X: N×F, Y: N×K, λ ≥ 0.
/// No intercept: centre X and Y first. \throw InputError for mismatched rows, λ < 0, a singular system
Eigen::MatrixXd ridge_solve(const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y, double lambda);
/// Same from precomputed XᵀX (F×F) and XᵀY (F×K), for a grid of λ.
Eigen::MatrixXd ridge_solve_gram(const Eigen::MatrixXd& XtX, const Eigen::MatrixXd& XtY, double lambda);

}  // namespace lipbench::baselines
