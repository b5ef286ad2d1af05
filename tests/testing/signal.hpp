#pragma once
// Signal analysis for the string validations: the matrix-pencil estimator of
// a sum of damped sinusoids [Hua & Sarkar 1990, IEEE Trans. ASSP 38(5)].
//
// Model (real samples x_n = x(t0 + nΔ), n = 0..N−1):
// <pre>
//   x_n = Σ_k c_k z_k^n,   z_k = exp((−σ_k + iω_k)Δ),   real x ⇒ poles in conjugate pairs
// </pre>
// Hankel matrix Y (N−L)×(L+1), Y_ij = x_{i+j}; its row space is spanned by
// the Vandermonde rows (1, z_k, …, z_k^L), hence by the M leading right
// singular vectors V' (L+1)×M. Shift invariance: V'[1..L] = V'[0..L−1] A with
// eig(A) = {z_k}; A by least squares. The amplitudes c_k then by least
// squares on the Vandermonde system over all N samples. On noiseless data
// any M ≥ number of poles and M ≤ L ≤ N − M recovers the poles exactly; the
// resolution of two poles needs L Δ well above 1/|f_k − f_l| (take L ≈ N/3,
// Hua & Sarkar's best for noise).

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Dense>

namespace liebeam::testing {

/// One real damped sinusoid a e^{−σ(t−t0)} cos(2πf(t−t0) + φ) (f = 0: a real
/// exponential a e^{−σ(t−t0)}, φ = 0 or π).
struct Sinusoid {
  double frequency_hz = 0;
  double decay = 0;      ///< σ [1/s] (amplitude decay rate; < 0 grows)
  double amplitude = 0;  ///< a (peak, at t0)
  double phase = 0;      ///< φ [rad]
};

/// Matrix-pencil fit of `order` complex exponentials to the samples x (time
/// step `dt`). Returns the real sinusoids (one per conjugate pair or real
/// pole, frequency ≥ 0), sorted by frequency. pencil ≤ 0: L = N/3.
inline std::vector<Sinusoid> matrix_pencil(const std::vector<double>& x, double dt, int order,
                                           int pencil = 0) {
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

/// The component whose frequency is nearest to f [Hz] (throws if none).
inline Sinusoid nearest(const std::vector<Sinusoid>& components, double f) {
  if (components.empty()) throw std::invalid_argument("nearest: no components");
  return *std::min_element(components.begin(), components.end(),
                           [f](const Sinusoid& a, const Sinusoid& b) {
                             return std::abs(a.frequency_hz - f) < std::abs(b.frequency_hz - f);
                           });
}

/// Every k-th sample, starting at the first (no anti-alias filter: for
/// signals whose content above the new Nyquist rate is negligible or known).
inline std::vector<double> decimate(const std::vector<double>& x, int k) {
  std::vector<double> out;
  for (std::size_t i = 0; i < x.size(); i += static_cast<std::size_t>(k)) out.push_back(x[i]);
  return out;
}

}  // namespace liebeam::testing
