/// @file string_validation_test.cpp
/// Validations of the nonlinear string at the integrator level against the
/// closed forms of docs/validation.md ("Reference problems: Nonlinear string"),
/// fast sizes (the full-size runs are string_validation_long_test.cpp). The
/// piano C4 string [docs/validation.md, "Reference problems: Strings"] (steel,
/// L = 0.62 m, T = 670 N) with 20 elements, Cayley map, energy–momentum
/// scheme; signals read from Integrator::poses() every step and analysed by
/// the matrix pencil (testing/signal.hpp), itself checked first on synthetic
/// signals.
///   1. small amplitude: 5 partials = compute_modes() of the same mesh within
///      0.05 % at Δt = 1/176400 s, and the scheme's own error is the midpoint
///      rule's ω̃ = (2/Δt) atan(ωΔt/2) at four Δt;
///   2. pitch glide: ω(A)/ω(0) − 1 = Kirchhoff–Carrier backbone × (1 − 2T0/3EA) within 3 %;
///   3. phantom partials: axial components at 2f1 and f1 + f2, +12 dB per
///      doubling of the transverse amplitude, amplitude = quasi-static axial response;
///   4. energy: exact (energy–momentum), bounded (implicit below 2√(ρJ₂/T)),
///      K + V + D constant with damping.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <numbers>
#include <random>
#include <vector>

#include "testing/string_validation.hpp"

namespace liebeam {
namespace {

using testing::Sinusoid;
constexpr double kPi = std::numbers::pi;

// ------------------------------------------------------------- estimator

struct Synthetic {
  std::vector<Sinusoid> truth;
  std::vector<double> x;
};

Synthetic synthetic(double dt, int n, double noise, unsigned seed = 1) {
  Synthetic s;
  // A string-like set: 5 partials (two 0.3 % apart), a DC offset.
  s.truth = {{0.0, 0.0, 0.3, 0.0},        {262.24, 1.5, 1.0, 0.3},   {524.8, 2.0, 0.5, -1.2},
             {526.4, 0.5, 0.2, 2.0},      {1317.4, 8.0, 0.05, 0.7},  {2673.5, 20.0, 0.01, -2.5}};
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0, 1);
  for (int m = 0; m < n; ++m) {
    const double t = m * dt;
    double v = 0;
    for (const Sinusoid& c : s.truth)
      v += c.amplitude * std::exp(-c.decay * t) * std::cos(2 * kPi * c.frequency_hz * t + c.phase);
    s.x.push_back(v + noise * gauss(rng));
  }
  return s;
}

TEST(MatrixPencil, RecoversDampedSinusoidsToRoundOff) {
  const Synthetic s = synthetic(1.0 / 11025, 400, 0);
  const auto fit = testing::matrix_pencil(s.x, 1.0 / 11025, 11);
  ASSERT_EQ(fit.size(), s.truth.size());
  for (std::size_t i = 0; i < fit.size(); ++i) {
    const Sinusoid &t = s.truth[i], &f = fit[i];
    EXPECT_NEAR(f.frequency_hz, t.frequency_hz, 1e-9 * std::max(1.0, t.frequency_hz));
    EXPECT_NEAR(f.decay, t.decay, 1e-7);
    EXPECT_NEAR(f.amplitude / t.amplitude, 1, 1e-7);
    if (t.frequency_hz > 0) {
      EXPECT_NEAR(std::remainder(f.phase - t.phase, 2 * kPi), 0, 1e-7);
    }
  }
}

TEST(MatrixPencil, OverestimatedOrderAndNoiseKeepThePartials) {
  // Noise 1e-6 of the largest partial; 30 poles for 11: the extra poles take
  // the noise. An isolated partial moves by about the single-tone Cramér–Rao
  // scale σ/(a·√N·T) [Hz] (1.5e-6 Hz for f1 here); the bound is 100 times
  // that. The 524.8 / 526.4 Hz pair is 11 times closer than the Rayleigh
  // resolution 1/T = 18 Hz, where that scale does not apply: bound 1e-5 relative.
  const double dt = 1.0 / 11025;
  const int n = 600;
  const Synthetic s = synthetic(dt, n, 1e-6, 7);
  const auto fit = testing::matrix_pencil(s.x, dt, 30);
  for (const Sinusoid& t : s.truth) {
    if (t.frequency_hz == 0) continue;
    const Sinusoid f = testing::nearest(fit, t.frequency_hz);
    const bool pair = std::abs(t.frequency_hz - 525.6) < 1;
    const double crb = 1e-6 / (t.amplitude * std::sqrt(double(n)) * n * dt);
    const double tol = pair ? 1e-5 * t.frequency_hz : 100 * crb;
    std::printf("[ pencil   ] f %.2f Hz: error %.3e Hz (bound %.3e), amplitude %.3e relative\n",
                t.frequency_hz, f.frequency_hz - t.frequency_hz, tol, f.amplitude / t.amplitude - 1);
    EXPECT_NEAR(f.frequency_hz, t.frequency_hz, tol) << t.frequency_hz;
    EXPECT_NEAR(f.amplitude / t.amplitude, 1, 1e-3) << t.frequency_hz;
  }
}

TEST(MatrixPencil, RejectsAnOrderTheRecordCannotHold) {
  const std::vector<double> x(20, 1.0);
  EXPECT_THROW(testing::matrix_pencil(x, 1.0, 8), std::invalid_argument);
}

// ------------------------------------------------------------- the string

// Fast sizes: the C4 string with 20 elements (its partials 1..5 are those of
// that mesh, +0.2 … +5.4 % above the continuum's; compute_modes of the same
// mesh is the reference), records of 3–4 fundamental periods.
const testing::TestString& c4() {
  static const testing::TestString s = testing::piano_c4(20);
  return s;
}

// 1. The first 5 partials at 1×, 2×, 4× oversampling of 44.1 kHz. On the
// linearised string the scheme is the midpoint rule (energy_momentum_scheme.hpp:
// trapezoidal on a linear chain), so each partial should sit at
// ω̃ = (2/Δt) atan(ω'Δt/2), ω' = ω_modes (1 + its Kirchhoff–Carrier shift at
// A = 1 µm, ~2e-8): checked to 1e-8 of f. At 4× |f/f_modes − 1| < 0.05 %
// (the target of docs/validation.md); the frequency error is of order 2 in Δt.
TEST(StringValidation, SmallAmplitudePartialsMatchTheModesAndTheMidpointDispersion) {
  std::vector<std::vector<testing::Partial>> runs;
  for (int over : {1, 2, 4}) {
    const double dt = 1 / (over * 44100.0);
    runs.push_back(testing::measure_partials(c4(), dt, 5, 1e-6, 3));
    for (const testing::Partial& p : runs.back()) {
      std::printf("[ partials ] x%d n=%d modes %.6f Hz measured %.6f Hz: error %+.6e, midpoint "
                  "%+.6e + KC %.2e: residual %+.2e\n",
                  over, p.n, p.f_modes, p.f, p.error, p.dispersion, p.kc_shift, p.error - p.predicted);
      if (over == 4) {
        EXPECT_LT(std::abs(p.error), 5e-4) << "n = " << p.n;
      }
      EXPECT_NEAR(p.error, p.predicted, 1e-8) << "x" << over << " n = " << p.n;
    }
  }
  for (int n = 0; n < 5; ++n) {
    const double order = std::log(runs[0][n].error / runs[2][n].error) / std::log(4.0);
    std::printf("[ partials ] n=%d order of the frequency error in dt: %.4f\n", n + 1, order);
    EXPECT_NEAR(order, 2, 0.01);
  }
}

constexpr double kDt = 1.0 / 88200;  // 2× oversampling: ω1Δt = 0.019

// 2. Pitch glide: ω(A)/ω(1 µm) − 1 at the same mesh and Δt (their
// discretisation errors cancel) against the Kirchhoff–Carrier backbone at
// A = the measured peak midpoint displacement, × (1 − 2T0/(3EA)): the exact
// elliptic form and its first order (3/32)(EA/T0)(πA/L)², each within 3 % of
// the shift (the target), at shifts of 4 to 25 cents.
TEST(StringValidation, PitchGlideFollowsTheKirchhoffCarrierBackbone) {
  const double f0 = testing::run_mode_one(c4(), kDt, 1e-6, 4).frequency;
  for (double A : {2e-3, 3.5e-3, 5e-3}) {
    const testing::Glide g = testing::measure_glide(c4(), kDt, f0, A, 4);
    std::printf("[ glide    ] A %.2f mm (peak %.5f mm): f %.6f Hz vs %.6f Hz: shift %.5e (%.2f "
                "cents), elliptic %.5e (%+.2f %%), first order %.5e (%+.2f %%); %.2f "
                "iterations/step (max %d)\n",
                A * 1e3, g.peak * 1e3, g.f, g.f0, g.shift, g.cents, g.elliptic,
                100 * (g.shift / g.elliptic - 1), g.first_order, 100 * (g.shift / g.first_order - 1),
                g.run.record.mean_iterations, g.run.record.max_iterations);
    EXPECT_GT(g.cents, 3.0);
    EXPECT_NEAR(g.shift / g.elliptic, 1, 0.03) << "A = " << A;
    EXPECT_NEAR(g.shift / g.first_order, 1, 0.03) << "A = " << A;
  }
}

// 3a. Phantom partials: with mode 1 alone the axial displacement at L/4 has
// a component at 2f1 (f1 measured on the transverse signal), quadratic in
// the transverse amplitude — +12.04 dB per doubling within 0.5 dB — and of
// the quasi-static amplitude (string_validation.hpp) within 3 %
// (discretisation (2kΔs)²/12 ≈ 0.8 % at N = 20; O(α) = 0.4 %).
TEST(StringValidation, AxialMotionCarriesPhantomPartialsQuadraticInTheAmplitude) {
  std::vector<testing::Phantom> ph;
  for (double A : {0.5e-3, 1e-3, 2e-3}) {
    ph.push_back(testing::measure_phantom_2f1(c4(), kDt, A, 4));
    const testing::Phantom& p = ph.back();
    std::printf("[ phantom  ] A %.2f mm: f1 %.6f Hz, amplitude %.5f mm; axial at L/4: %.6f Hz "
                "(2 f1 %+.2e relative), %.5e m (quasi-static %.5e, %+.2f %%)\n",
                A * 1e3, p.f1, p.transverse * 1e3, p.f, p.f / (2 * p.f1) - 1, p.amplitude,
                p.predicted, 100 * (p.amplitude / p.predicted - 1));
    EXPECT_NEAR(p.f / (2 * p.f1), 1, 1e-5);
    EXPECT_NEAR(p.amplitude / p.predicted, 1, 0.03);
  }
  for (std::size_t i = 1; i < ph.size(); ++i) {
    const double db = 20 * std::log10(ph[i].amplitude / ph[i - 1].amplitude) /
                      std::log2(ph[i].transverse / ph[i - 1].transverse);
    std::printf("[ phantom  ] axial growth %.3f dB per doubling of the transverse amplitude\n", db);
    EXPECT_NEAR(db, 20 * std::log10(4.0), 0.5);
  }
}

// 3b. Modes 1 and 2 (1 mm each): the axial signal carries f1 + f2 (of the
// transverse partials measured at 0.15 L) at the quasi-static amplitude.
TEST(StringValidation, TwoModesDriveTheAxialSumFrequency) {
  const testing::PhantomSum p = testing::measure_phantom_sum(c4(), kDt, 1e-3, 4);
  std::printf("[ phantom  ] modes 1+2: f1 %.5f, f2 %.5f Hz (A %.4f, %.4f mm); axial %.5f Hz "
              "(f1+f2 %+.2e relative), %.5e m (quasi-static %.5e, %+.2f %%)\n",
              p.f1, p.f2, p.A1 * 1e3, p.A2 * 1e3, p.f, p.f / (p.f1 + p.f2) - 1, p.amplitude,
              p.predicted, 100 * (p.amplitude / p.predicted - 1));
  EXPECT_NEAR(p.f / (p.f1 + p.f2), 1, 1e-5);
  EXPECT_NEAR(p.amplitude / p.predicted, 1, 0.03);
}

// 4a. Energy–momentum, lossless, mode 1 over 4 periods: the energy is exact
// to 1e-12 of K + V at every amplitude (measured 7e-14 at 0.5, 2 and 5 mm).
// It needs (3.6)'s correction by Simpson's rule where c is below its
// rounding, and (3.8)'s rank-one term wherever it exceeds the rounding of ρ:
// dropping either leaves a one-signed error of 3–7e-12 at 2–5 mm.
TEST(StringValidation, EnergyMomentumConservesTheEnergy) {
  for (double A : {0.5e-3, 2e-3, 5e-3}) {
    const testing::ModeOneRun m = testing::run_mode_one(c4(), kDt, A, 4, false, true);
    const testing::EnergyCheck e = testing::energy_check(m.record);
    std::printf("[ energy   ] energy-momentum, A %.1f mm, %ld steps: max |dE|/(K+V) %.3e, "
                "/K(0) %.3e\n", A * 1e3, e.steps, e.vs_total, e.vs_vibration);
    EXPECT_LT(e.vs_total, 1e-12) << "A = " << A;
  }
}

// 4b. Implicit variational scheme below its stability limit 2√(ρJ₂/T)
// (README "Implicit"): at 0.9 of it, over two periods at 2 mm, the energy
// error is bounded — the same peak in both halves — and O((ωΔt)²) small.
TEST(StringValidation, ImplicitSchemeBoundsTheEnergyBelowItsStabilityLimit) {
  const testing::TestString& s = c4();
  const double limit = 2 * std::sqrt(s.model().properties.inertia[1] / s.tension());
  testing::StringRunOptions o;
  o.scheme = Scheme::kImplicit;
  o.dt = 0.9 * limit;
  o.steps = std::lround(2 / (s.transverse[0].frequency_hz * o.dt));
  o.amplitudes = {2e-3};
  o.transverse_node = o.axial_node = s.elements() / 2;
  o.record_energy = true;
  const testing::EnergyCheck e = testing::energy_check(testing::run_string(s, o));
  std::printf("[ energy   ] implicit, dt %.4e s (0.9 x 2 sqrt(rhoJ2/T), %.4e s), %ld steps: max "
              "|dE|/K(0) first half %.3e, second half %.3e\n", o.dt, limit, e.steps,
              e.first_half, e.second_half);
  EXPECT_LT(e.second_half, 1.1 * e.first_half);
  EXPECT_LT(std::max(e.first_half, e.second_half), 1e-4);
}

// 4c. Damping (Kelvin–Voigt τ = 1 µs on every strain component,
// mass-proportional c = 50/s): K + V + D stays the initial energy while D
// takes about half of K(0) (e^{−cT} over 4 periods); the bound of 4a
// (measured 7e-14 at 0.5 and 2 mm).
TEST(StringValidation, DissipatedEnergyClosesTheBalance) {
  Damping d;
  d.kelvin_voigt.setConstant(1e-6);
  d.mass_proportional = 50;
  for (double A : {0.5e-3, 2e-3}) {
    const testing::ModeOneRun m = testing::run_mode_one(c4(), kDt, A, 4, false, true, d);
    const testing::EnergyCheck e = testing::energy_check(m.record, m.record.final_diagnostics.dissipated);
    std::printf("[ energy   ] damped, A %.1f mm, %ld steps: D/K(0) %.3f, max |K+V+D - E0|/(K+V) "
                "%.3e, /K(0) %.3e\n", A * 1e3, e.steps, e.dissipated_share, e.vs_total, e.vs_vibration);
    EXPECT_GT(e.dissipated_share, 0.4);
    EXPECT_LT(e.vs_total, 1e-12) << "A = " << A;
  }
}

}  // namespace
}  // namespace liebeam
