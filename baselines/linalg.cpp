#include "baselines/linalg.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <random>

#include "core/error.hpp"

namespace lipbench::baselines {
namespace {

// Orthonormal basis of the columns of Y (thin Householder QR).
Eigen::MatrixXd orthonormal(const Eigen::MatrixXd& Y) {
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(Y);
  return qr.householderQ() * Eigen::MatrixXd::Identity(Y.rows(), Y.cols());
}

// Standard normal numbers from mt19937_64 by Box–Muller (std::normal_distribution's algorithm is
// implementation-defined; this keeps the model file identical across standard libraries).
Eigen::MatrixXd gaussian(int64_t rows, int64_t cols, uint64_t seed) {
  std::mt19937_64 g(seed);
  Eigen::MatrixXd m(rows, cols);
  auto uniform = [&] { return (static_cast<double>(g() >> 11) + 0.5) * (1.0 / 9007199254740992.0); };
  for (int64_t j = 0; j < cols; ++j)
    for (int64_t i = 0; i < rows; ++i) {
      const double u1 = uniform(), u2 = uniform();
      m(i, j) = std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
    }
  return m;
}

}  // namespace

Pca fit_pca(const Eigen::MatrixXd& X, const PcaOptions& opt) {
  const int64_t N = X.rows(), D = X.cols();
  if (N < 2 || D == 0) throw InputError("pca", "needs at least 2 rows and 1 column, got " + std::to_string(N) + "×" + std::to_string(D));
  if (!(opt.explained > 0 && opt.explained <= 1) || opt.max_components < 1)
    throw InputError("pca", "explained must be in (0, 1] and max_components ≥ 1");
  Pca p;
  p.mean = X.colwise().mean().transpose();
  const Eigen::MatrixXd Xc = X.rowwise() - p.mean.transpose();
  const double total = Xc.squaredNorm();
  p.total_variance = total / double(N - 1);
  const int64_t rank_max = std::min(N, D);
  Eigen::VectorXd s2;      // squared singular values, descending
  Eigen::MatrixXd comps;   // rows: right singular vectors
  if (rank_max <= opt.exact_limit) {
    p.exact = true;
    if (D <= N) {
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Xc.transpose() * Xc);
      s2 = es.eigenvalues().reverse();
      comps = es.eigenvectors().rowwise().reverse().transpose();
    } else {
      Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(Xc * Xc.transpose());
      s2 = es.eigenvalues().reverse();
      Eigen::MatrixXd U = es.eigenvectors().rowwise().reverse();
      comps.resize(N, D);
      for (int64_t k = 0; k < N; ++k) {
        const double s = std::sqrt(std::max(s2[k], 0.0));
        if (s > 0) comps.row(k) = (Xc.transpose() * U.col(k) / s).transpose();
        else comps.row(k).setZero();
      }
    }
  } else {
    p.exact = false;
    const int64_t r = std::min<int64_t>(rank_max, opt.max_components + 16);
    Eigen::MatrixXd Q = orthonormal(Xc * gaussian(D, r, opt.seed));
    for (int it = 0; it < 6; ++it) {
      Eigen::MatrixXd Z = orthonormal(Xc.transpose() * Q);
      Q = orthonormal(Xc * Z);
    }
    const Eigen::MatrixXd B = Q.transpose() * Xc;  // r×D
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(B * B.transpose());
    s2 = es.eigenvalues().reverse();
    const Eigen::MatrixXd U = es.eigenvectors().rowwise().reverse();
    comps.resize(r, D);
    for (int64_t k = 0; k < r; ++k) {
      const double s = std::sqrt(std::max(s2[k], 0.0));
      if (s > 0) comps.row(k) = (B.transpose() * U.col(k) / s).transpose();
      else comps.row(k).setZero();
    }
  }
  for (int64_t k = 0; k < s2.size(); ++k) s2[k] = std::max(s2[k], 0.0);
  // K: fewest components reaching the explained fraction, at most max_components.
  int64_t K = std::min<int64_t>(s2.size(), opt.max_components);
  double cum = 0;
  for (int64_t k = 0; k < K; ++k) {
    cum += total > 0 ? s2[k] / total : 1.0;
    if (cum >= opt.explained) {
      K = k + 1;
      break;
    }
  }
  K = std::max<int64_t>(K, 1);
  p.components = comps.topRows(K);
  for (int64_t k = 0; k < K; ++k) {
    Eigen::Index arg = 0;
    p.components.row(k).cwiseAbs().maxCoeff(&arg);
    if (p.components(k, arg) < 0) p.components.row(k) *= -1.0;
  }
  p.explained_variance = s2.head(K) / double(N - 1);
  p.explained_ratio = total > 0 ? Eigen::VectorXd(s2.head(K) / total) : Eigen::VectorXd::Zero(K);
  return p;
}

Eigen::MatrixXd ridge_solve_gram(const Eigen::MatrixXd& XtX, const Eigen::MatrixXd& XtY, double lambda) {
  if (XtX.rows() != XtX.cols() || XtY.rows() != XtX.rows())
    throw InputError("ridge", "XᵀX must be F×F and XᵀY F×K");
  if (!(lambda >= 0)) throw InputError("ridge", "lambda must be ≥ 0");
  Eigen::MatrixXd A = XtX;
  A.diagonal().array() += lambda;
  Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive())
    throw InputError("ridge", "XᵀX + λI is not positive definite (λ = " + std::to_string(lambda) + ")");
  Eigen::MatrixXd W = ldlt.solve(XtY);
  if (!W.allFinite()) throw InputError("ridge", "the system is singular (λ = " + std::to_string(lambda) + ")");
  return W;
}

Eigen::MatrixXd ridge_solve(const Eigen::MatrixXd& X, const Eigen::MatrixXd& Y, double lambda) {
  if (X.rows() != Y.rows()) throw InputError("ridge", "X and Y need the same number of rows");
  return ridge_solve_gram(X.transpose() * X, X.transpose() * Y, lambda);
}

}  // namespace lipbench::baselines
