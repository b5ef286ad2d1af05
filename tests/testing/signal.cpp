// The matrix-pencil estimator of testing/signal.hpp, compiled once for the
// tests that use it (its Eigen SVD, eigen- and QR solvers are the costly part).

#include "testing/signal.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>
#include <string>

namespace liebeam::testing {

std::vector<Sinusoid> matrix_pencil(const std::vector<double>& x, double dt, int order, int pencil) {
  const int n = static_cast<int>(x.size());
  const int L = pencil > 0 ? pencil : n / 3;
  if (order < 1 || L < order || n - L < order)
    throw std::invalid_argument("matrix_pencil: order = " + std::to_string(order) +
                                " violates order ≤ L = " + std::to_string(L) +
                                " ≤ N − order, N = " + std::to_string(n));
  Eigen::MatrixXd Y(n - L, L + 1);
  for (int i = 0; i < n - L; ++i)
    for (int j = 0; j <= L; ++j) Y(i, j) = x[i + j];
  const Eigen::BDCSVD<Eigen::MatrixXd> svd(Y, Eigen::ComputeThinV);
  const Eigen::MatrixXd V = svd.matrixV().leftCols(order);
  const Eigen::MatrixXd V1 = V.topRows(L), V2 = V.bottomRows(L);
  const Eigen::MatrixXd A = V1.colPivHouseholderQr().solve(V2);
  const Eigen::VectorXcd z = Eigen::EigenSolver<Eigen::MatrixXd>(A, false).eigenvalues();

  // Amplitudes: least squares Σ_k c_k z_k^m = x_m over all samples. A
  // growing pole (|z| > 1, a spurious one fitted to noise) takes the column
  // z^{m−(N−1)} instead, bounded by 1, and its c is rescaled afterwards:
  // z^m itself overflows over long records and poisons the whole solve.
  Eigen::MatrixXcd Z(n, order);
  for (int k = 0; k < order; ++k) {
    std::complex<double> p = 1;
    if (std::abs(z[k]) <= 1) {
      for (int m = 0; m < n; ++m, p *= z[k]) Z(m, k) = p;
    } else {
      for (int m = n - 1; m >= 0; --m, p /= z[k]) Z(m, k) = p;
    }
  }
  Eigen::VectorXcd rhs(n);
  for (int m = 0; m < n; ++m) rhs[m] = x[m];
  Eigen::VectorXcd c = Z.colPivHouseholderQr().solve(rhs);
  for (int k = 0; k < order; ++k)
    if (std::abs(z[k]) > 1) c[k] *= std::pow(z[k], -(n - 1));

  std::vector<Sinusoid> out;
  for (int k = 0; k < order; ++k) {
    const double arg = std::arg(z[k]);
    if (arg < 0) continue;  // the conjugate of a pair kept below
    const bool real_pole = std::abs(z[k].imag()) == 0;
    Sinusoid s;
    // A negative real pole is a sign-alternating sequence: the Nyquist frequency.
    s.frequency_hz = real_pole ? (z[k].real() < 0 ? 0.5 / dt : 0)
                               : arg / (2 * std::numbers::pi * dt);
    s.decay = -std::log(std::abs(z[k])) / dt;
    s.amplitude = (real_pole ? 1 : 2) * std::abs(c[k]);
    s.phase = std::arg(c[k]);
    out.push_back(s);
  }
  std::sort(out.begin(), out.end(),
            [](const Sinusoid& a, const Sinusoid& b) { return a.frequency_hz < b.frequency_hz; });
  return out;
}

Sinusoid nearest(const std::vector<Sinusoid>& components, double f) {
  if (components.empty()) throw std::invalid_argument("nearest: no components");
  return *std::min_element(components.begin(), components.end(),
                           [f](const Sinusoid& a, const Sinusoid& b) {
                             return std::abs(a.frequency_hz - f) < std::abs(b.frequency_hz - f);
                           });
}

std::vector<double> decimate(const std::vector<double>& x, int k) {
  std::vector<double> out;
  for (std::size_t i = 0; i < x.size(); i += static_cast<std::size_t>(k)) out.push_back(x[i]);
  return out;
}

}  // namespace liebeam::testing
