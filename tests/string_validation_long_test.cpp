/// @file string_validation_long_test.cpp
/// The validations of the nonlinear string at full size (ctest label long;
/// string_validation_test.cpp has the fast versions and the checks of the
/// estimator): the piano C4 string
/// [docs/validation.md, "Reference problems: Strings"], Cayley map,
/// energy–momentum scheme at 4× oversampling of 44.1 kHz (Δt = 1/176400 s) —
///   partials with N = 200 elements, pitch glide and phantom partials with
///   N = 100, energy over 0.1 s (26 periods) with N = 50. About 7 min on one
///   core of the 2-core VM.
/// Same checks and tolerances as the fast file (testing/string_validation.hpp).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "testing/string_validation.hpp"

namespace liebeam {
namespace {

constexpr double kDt = 1.0 / 176400;

const testing::TestString& c4(int elements) {
  static const testing::TestString s200 = testing::piano_c4(200);
  static const testing::TestString s100 = testing::piano_c4(100);
  static const testing::TestString s50 = testing::piano_c4(50);
  return elements == 200 ? s200 : elements == 100 ? s100 : s50;
}

// 1. N = 200: the first 5 partials at 4× within 0.05 % of compute_modes
// (the midpoint dispersion −(ωΔt)²/12 is 0.007 … 0.019 % here), each at the
// midpoint rule's prediction to 1e-8; order 2 in Δt between 1× and 4×.
// (For reference the mesh's modes vs the continuum values of the steel string
// [docs/validation.md, "Reference problems: Strings"], 262.2416, 524.7959,
// 1317.4469 Hz for n = 1, 2, 5, are printed.)
TEST(StringValidationLong, SmallAmplitudePartialsAtN200) {
  const testing::TestString& s = c4(200);
  const double continuum[] = {262.2416, 524.7959, 0, 0, 1317.4469};
  std::vector<std::vector<testing::Partial>> runs;
  for (int over : {1, 4}) {
    runs.push_back(testing::measure_partials(s, 1 / (over * 44100.0), 5, 1e-6, 3));
    for (const testing::Partial& p : runs.back()) {
      std::printf("[ partials ] N=200 x%d n=%d modes %.6f Hz (continuum %s) measured %.6f Hz: "
                  "error %+.6e, midpoint %+.6e + KC %.2e: residual %+.2e\n",
                  over, p.n, p.f_modes,
                  continuum[p.n - 1] > 0 ? std::to_string(p.f_modes / continuum[p.n - 1] - 1).c_str() : "-",
                  p.f, p.error, p.dispersion, p.kc_shift, p.error - p.predicted);
      if (over == 4) {
        EXPECT_LT(std::abs(p.error), 5e-4) << "n = " << p.n;
      }
      EXPECT_NEAR(p.error, p.predicted, 1e-8) << "x" << over << " n = " << p.n;
    }
  }
  for (int n = 0; n < 5; ++n) {
    const double order = std::log(runs[0][n].error / runs[1][n].error) / std::log(4.0);
    std::printf("[ partials ] n=%d order of the frequency error in dt: %.4f\n", n + 1, order);
    EXPECT_NEAR(order, 2, 0.01);
  }
}

// 2. N = 100, Δt = 1/176400: glide from 1 to 7 mm (1 to 46 cents), the
// elliptic backbone and its first order within 3 % of the shift (measured
// +0.36 … +0.39 % over the elliptic form at every amplitude; +0.77 % at
// N = 20; the first order −1.2 % at 7 mm).
TEST(StringValidationLong, PitchGlideAtN100) {
  const testing::TestString& s = c4(100);
  const double f0 = testing::run_mode_one(s, kDt, 1e-6, 4).frequency;
  for (double A : {1e-3, 2e-3, 3.5e-3, 5e-3, 7e-3}) {
    const testing::Glide g = testing::measure_glide(s, kDt, f0, A, 4);
    std::printf("[ glide    ] N=100 A %.2f mm (peak %.5f mm): f %.6f Hz vs %.6f Hz: shift %.5e "
                "(%.2f cents), elliptic %.5e (%+.2f %%), first order %.5e (%+.2f %%)\n",
                A * 1e3, g.peak * 1e3, g.f, g.f0, g.shift, g.cents, g.elliptic,
                100 * (g.shift / g.elliptic - 1), g.first_order, 100 * (g.shift / g.first_order - 1));
    EXPECT_NEAR(g.shift / g.elliptic, 1, 0.03) << "A = " << A;
    EXPECT_NEAR(g.shift / g.first_order, 1, 0.03) << "A = " << A;
  }
}

// 3. N = 100: phantom 2f1 at 0.5, 1, 2 mm (+12 dB per doubling within
// 0.5 dB, quasi-static amplitude within 3 %) and f1 + f2 with two modes.
TEST(StringValidationLong, PhantomPartialsAtN100) {
  const testing::TestString& s = c4(100);
  std::vector<testing::Phantom> ph;
  for (double A : {0.5e-3, 1e-3, 2e-3}) {
    ph.push_back(testing::measure_phantom_2f1(s, kDt, A, 4));
    const testing::Phantom& p = ph.back();
    std::printf("[ phantom  ] N=100 A %.2f mm: f1 %.6f Hz, amplitude %.5f mm; axial at L/4: %.6f "
                "Hz (2 f1 %+.2e), %.5e m (quasi-static %.5e, %+.2f %%)\n",
                A * 1e3, p.f1, p.transverse * 1e3, p.f, p.f / (2 * p.f1) - 1, p.amplitude,
                p.predicted, 100 * (p.amplitude / p.predicted - 1));
    EXPECT_NEAR(p.f / (2 * p.f1), 1, 1e-5);
    EXPECT_NEAR(p.amplitude / p.predicted, 1, 0.03);
  }
  for (std::size_t i = 1; i < ph.size(); ++i) {
    const double db = 20 * std::log10(ph[i].amplitude / ph[i - 1].amplitude) /
                      std::log2(ph[i].transverse / ph[i - 1].transverse);
    std::printf("[ phantom  ] axial growth %.3f dB per doubling\n", db);
    EXPECT_NEAR(db, 20 * std::log10(4.0), 0.5);
  }
  const testing::PhantomSum p = testing::measure_phantom_sum(s, kDt, 1e-3, 4);
  std::printf("[ phantom  ] N=100 modes 1+2: f1 %.5f, f2 %.5f Hz (A %.4f, %.4f mm); axial %.5f Hz "
              "(f1+f2 %+.2e), %.5e m (quasi-static %.5e, %+.2f %%)\n",
              p.f1, p.f2, p.A1 * 1e3, p.A2 * 1e3, p.f, p.f / (p.f1 + p.f2) - 1, p.amplitude,
              p.predicted, 100 * (p.amplitude / p.predicted - 1));
  EXPECT_NEAR(p.f / (p.f1 + p.f2), 1, 1e-5);
  EXPECT_NEAR(p.amplitude / p.predicted, 1, 0.03);
}

// 4. N = 50, 0.1 s: energy–momentum lossless and damped (the balance
// K + V + D; at 2 mm the bound of the fast test's 4a, 1e-12 of K + V, for
// both), implicit at 0.9 × 2√(ρJ₂/T) (bounded: equal peaks in both halves).
TEST(StringValidationLong, EnergyOverATenthOfASecondAtN50) {
  const testing::TestString& s = c4(50);
  const double periods = 0.1 * s.transverse[0].frequency_hz;
  {
    const testing::ModeOneRun m = testing::run_mode_one(s, kDt, 2e-3, periods, false, true);
    const testing::EnergyCheck e = testing::energy_check(m.record);
    std::printf("[ energy   ] N=50 energy-momentum, A 2 mm, %ld steps: max |dE|/(K+V) %.3e, "
                "/K(0) %.3e; halves %.3e / %.3e of K(0)\n", e.steps, e.vs_total, e.vs_vibration,
                e.first_half, e.second_half);
    EXPECT_LT(e.vs_total, 1e-12);  // measured 5.8e-14
    EXPECT_LT(e.second_half, 2 * e.first_half);  // no drift
  }
  {
    Damping d;
    d.kelvin_voigt.setConstant(1e-6);
    d.mass_proportional = 20;
    const testing::ModeOneRun m = testing::run_mode_one(s, kDt, 2e-3, periods, false, true, d);
    const testing::EnergyCheck e = testing::energy_check(m.record, m.record.final_diagnostics.dissipated);
    std::printf("[ energy   ] N=50 damped, A 2 mm, %ld steps: D/K(0) %.3f, max |K+V+D - E0|/(K+V) "
                "%.3e, /K(0) %.3e; halves %.3e / %.3e of K(0)\n", e.steps, e.dissipated_share,
                e.vs_total, e.vs_vibration, e.first_half, e.second_half);
    EXPECT_GT(e.dissipated_share, 0.8);
    EXPECT_LT(e.vs_total, 1e-12);  // measured 8.3e-14
  }
  {
    const double limit = 2 * std::sqrt(s.model().properties.inertia[1] / s.tension());
    testing::StringRunOptions o;
    o.scheme = Scheme::kImplicit;
    o.dt = 0.9 * limit;
    o.steps = std::lround(10 / (s.transverse[0].frequency_hz * o.dt));
    o.amplitudes = {2e-3};
    o.transverse_node = o.axial_node = s.elements() / 2;
    o.record_energy = true;
    const testing::EnergyCheck e = testing::energy_check(testing::run_string(s, o));
    std::printf("[ energy   ] N=50 implicit, dt %.4e s, %ld steps (10 periods): max |dE|/K(0) "
                "first half %.3e, second half %.3e\n", o.dt, e.steps, e.first_half, e.second_half);
    EXPECT_LT(e.second_half, 1.1 * e.first_half);
    EXPECT_LT(std::max(e.first_half, e.second_half), 1e-4);
  }
}

}  // namespace
}  // namespace liebeam
