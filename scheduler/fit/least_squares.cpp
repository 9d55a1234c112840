#include "fit/least_squares.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "base/numbers.h"

namespace gs::fit::detail {
namespace {

using base::kNaN;

}  // namespace

LinearFit WeightedLeastSquares(const std::vector<std::vector<double>>& rows,
                               const std::vector<double>& y, const std::vector<double>& sigma,
                               bool errors_from_residuals) {
  LinearFit out;
  if (rows.empty()) return out;
  const Eigen::Index n = static_cast<Eigen::Index>(rows.size());
  const Eigen::Index k = static_cast<Eigen::Index>(rows.front().size());
  if (n < k) return out;
  Eigen::MatrixXd a(n, k);
  Eigen::VectorXd b(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const std::size_t si = static_cast<std::size_t>(i);
    if (!(sigma[si] > 0)) return out;
    for (Eigen::Index j = 0; j < k; ++j)
      a(i, j) = rows[si][static_cast<std::size_t>(j)] / sigma[si];
    b(i) = y[si] / sigma[si];
  }
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(a);
  if (qr.rank() < k) return out;
  const Eigen::VectorXd c = qr.solve(b);
  const Eigen::MatrixXd cov = (a.transpose() * a).inverse();
  out.chi2 = (a * c - b).squaredNorm();
  out.dof = static_cast<int>(n - k);
  const double reduced = out.dof > 0 ? out.chi2 / out.dof : kNaN;
  const double widen =
      errors_from_residuals ? reduced : (out.dof > 0 ? std::max(1.0, reduced) : 1.0);
  for (Eigen::Index j = 0; j < k; ++j) {
    out.coeffs.push_back(c(j));
    out.errors.push_back(std::sqrt(cov(j, j) * widen));
  }
  out.ok = c.allFinite();
  return out;
}

}  // namespace gs::fit::detail
