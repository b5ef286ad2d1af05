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
// Definitions in signal.cpp (the liebeam_test_support library, compiled once).

#include <vector>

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
std::vector<Sinusoid> matrix_pencil(const std::vector<double>& x, double dt, int order,
                                    int pencil = 0);

/// The component whose frequency is nearest to f [Hz] (throws if none).
Sinusoid nearest(const std::vector<Sinusoid>& components, double f);

/// Every k-th sample, starting at the first (no anti-alias filter: for
/// signals whose content above the new Nyquist rate is negligible or known).
std::vector<double> decimate(const std::vector<double>& x, int k);

}  // namespace liebeam::testing
