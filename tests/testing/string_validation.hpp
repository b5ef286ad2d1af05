#pragma once
// The measurements that validate the nonlinear string (docs/validation.md,
// "Validation of the nonlinear string"; string_validation_test.cpp, fast sizes;
// string_validation_long_test.cpp, full sizes): each runs the string from
// its equilibrium (testing/nonlinear_string.hpp), analyses the pickup
// signals with the matrix pencil (testing/signal.hpp) and returns measured
// and predicted values side by side; the tests assert and print them.
// Pickups: transverse partials at 0.15 L (no partial 1..5 has a node there),
// mode 1 at the midpoint, axial motion at L/4 (N a multiple of 20).
// Definitions in string_validation.cpp (the liebeam_test_support library).

#include <vector>

#include "testing/nonlinear_string.hpp"
#include "testing/signal.hpp"

namespace liebeam::testing {

/// Kirchhoff–Carrier shift of partial j when partials 1..count all have peak
/// amplitude A [docs/validation.md, "Reference problems: Nonlinear string"]: its own
/// (3/32)(EA/T0)(jπA/L)² plus Σ_{k≠j} (1/16)(EA/T0)(kπA/L)².
double cross_mode_shift(const TestString& s, int j, int count, double A);

/// One partial: f_modes from compute_modes, f measured, error f/f_modes − 1,
/// predicted = midpoint rule at ω(1 + KC shift), dispersion = midpoint alone.
struct Partial {
  int n = 0;
  double f_modes = 0, f = 0, error = 0, predicted = 0, dispersion = 0, kc_shift = 0;
};

/// Partials 1..count, each started at peak amplitude A, over `periods`
/// fundamental periods at time step dt.
std::vector<Partial> measure_partials(const TestString& s, double dt, int count, double A,
                                      double periods);

/// Mode 1 alone: the fundamental measured at the midpoint, the peak
/// displacement there, the axial fit at L/4 (when asked), the record.
struct ModeOneRun {
  double frequency = 0, fundamental_amplitude = 0, peak = 0;
  StringRecord record;
  std::vector<Sinusoid> axial;
};

ModeOneRun run_mode_one(const TestString& s, double dt, double A, double periods,
                        bool axial_fit = false, bool energy = false, const Damping& damping = {});

/// Pitch glide of mode 1: measured ω(A)/ω0 − 1 against the Kirchhoff–Carrier
/// backbone at A = the measured peak, both forms × (1 − 2T0/(3EA)).
struct Glide {
  double A = 0, peak = 0, f = 0, f0 = 0, shift = 0, cents = 0, elliptic = 0, first_order = 0;
  ModeOneRun run;
};

Glide measure_glide(const TestString& s, double dt, double f0, double A, double periods,
                    bool energy = false);

/// Quasi-static axial response, with each axial mode's dynamic factor
/// 1/(1 − (Ω/ω_n)²), of ρA v_tt = EA v_xx + ((EA − T0)/2) ∂x(u_x²)
/// [docs/validation.md, "Reference problems: Nonlinear string"], pinned ends:
/// v = (c/EA)(x·mean(u_x²) − ∫₀ˣ u_x²), c = (EA − T0)/2, k = π/L. For
/// u = a₁ sin kx + a₂ sin 2kx:
/// <pre>
///   2f₁ (a₁ = A cos ω₁t):  |v| = (c/EA) (k/8) A² |sin 2kx|             (axial mode 2)
///   f₁+f₂:                 |v| = (c/EA) k A₁A₂ |sin kx + sin(3kx)/3|    (axial modes 1, 3)
/// </pre>
/// x is read as the reference coordinate (X/L0 = x/L on the equilibrium;
/// the O(α) = 0.4 % difference between Lagrangian and Eulerian forms is not modelled).
double phantom_2f1(const TestString& s, double A, double x_over_L, double omega1);
double phantom_sum(const TestString& s, double A1, double A2, double x_over_L, double Omega);

/// The axial component at 2f1 (mode 1 alone): frequency and amplitude at L/4.
struct Phantom {
  double A = 0, f1 = 0, transverse = 0, f = 0, amplitude = 0, predicted = 0;
};

Phantom measure_phantom_2f1(const TestString& s, double dt, double A, double periods);

/// Modes 1 and 2 at peak amplitude A each: f1, f2, A1, A2 from the
/// transverse signal at 0.15 L, the axial component at f1 + f2 at L/4.
struct PhantomSum {
  double f1 = 0, f2 = 0, A1 = 0, A2 = 0, f = 0, amplitude = 0, predicted = 0;
};

PhantomSum measure_phantom_sum(const TestString& s, double dt, double A, double periods);

/// Energy of a mode-1 run: max |E − E0| relative to the vibration energy
/// K(0) and to K + V (which includes the prestress energy, ~80× K(0) at 5 mm).
struct EnergyCheck {
  double vs_vibration = 0, vs_total = 0, first_half = 0, second_half = 0;
  long steps = 0;
  double dissipated_share = 0;  ///< D at the end / K(0) (damped runs)
};

EnergyCheck energy_check(const StringRecord& r, double final_dissipated = 0);

}  // namespace liebeam::testing
