// Weighted linear least squares (Eigen's column-pivoted QR): the one solver of every fit in
// gs::fit — G'_res, slopes, plateaus and the parabola through the collapse minimum.
#pragma once

#include <vector>

namespace gs::fit::detail {

// Weighted linear least squares y = A c with standard errors; the covariance is widened by
// chi2/dof when that exceeds 1 (and dof > 0), or, with errors_from_residuals (unit weights),
// scaled by chi2/dof whatever its size (no errors when dof = 0).
struct LinearFit {
  bool ok = false;
  std::vector<double> coeffs, errors;
  double chi2 = 0;
  int dof = 0;
};
LinearFit WeightedLeastSquares(const std::vector<std::vector<double>>& rows,
                               const std::vector<double>& y, const std::vector<double>& sigma,
                               bool errors_from_residuals = false);

}  // namespace gs::fit::detail
