#pragma once
// The piano C4 string [docs/validation.md, "Reference problems: Strings"] as a
// [string] config, its linearised modes (compute_modes, same map as the
// integrator) and a run loop that records pickup signals straight from
// Integrator::poses(): the fixtures of string_validation_test.cpp and
// string_validation_long_test.cpp (the validations of the nonlinear string).
//
// Initial state: the prestressed equilibrium poses (paper eq. 19), at rest in
// displacement, with body twists Σ_n c_n φ_n — a combination of transverse
// mode shapes φ_n (plane E₂, M-normalised, rotations included) — so that a
// small-amplitude run is exactly a sum of those modes and no axial or
// shear–rotation transient is started at t = 0. c_n = A_n ω_n / max_a |φ_n.v₂|
// makes A_n the peak displacement of mode n in the linear limit.
// Definitions in nonlinear_string.cpp (the liebeam_test_support library).

#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "liebeam/config.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/modes.hpp"

namespace liebeam::testing {

/// The C4 string [docs/validation.md, "Reference problems: Strings"]: steel,
/// L = 0.62 m, μ = 6.3387e-3 kg/m (stretched), T = 670 N, ρ = 7850, E = 2e11,
/// ν = 0.3, κ = 0.8864; ρ and A = μ/ρ read as the stretched state's
/// (unstretched density ρ(1+α)), as `liebeam example steel-string` does.
/// `tension` other than 670 N keeps this section and density (the C4 wire at
/// another stretch: tests/volterra_*_test.cpp).
std::string piano_c4_toml(int elements, double tension = 670.0);

struct TestString {
  SimulationConfig config;  ///< model (pinned–pinned) and initial.poses = equilibrium
  RetractionKind map = RetractionKind::kCayley;
  ModesResult modes;
  std::vector<Mode> transverse;  ///< plane-2 transverse modes, transverse[n−1] is mode n

  const BeamModel& model() const { return config.model; }
  int elements() const { return config.model.elements(); }
  double length() const { return config.string->length; }            ///< L (stretched)
  double tension() const { return config.string->tension; }          ///< T0
  double stretch() const { return config.string->stretch; }          ///< α
  double EA() const { return config.model.properties.stiffness[3]; }
  /// Reference coordinate X_a / L0 of node a (= x_a / L on the equilibrium).
  double fraction(int a) const { return static_cast<double>(a) / elements(); }
  /// Axial mode n of the linearised string: ω = nπ/L0 √(EA/ρA) [rad/s].
  double axial_omega(int n) const {
    const auto& p = config.model.properties;
    return n * std::numbers::pi / config.string->reference_length *
           std::sqrt(p.stiffness[3] / p.inertia[3]);
  }
  /// Body twists Σ_n c_n φ_n with c_n = A_n ω_n / max|φ_n.v₂| (A_n = amplitudes[n−1]).
  std::vector<Vector6> twists(const std::vector<double>& amplitudes) const;
};

/// The C4 string with `elements` elements, its lowest modes for `map`, and
/// the first `transverse_count` plane-2 transverse ones.
TestString piano_c4(int elements, RetractionKind map = RetractionKind::kCayley,
                    int transverse_count = 5);

/// What a run recorded, one sample per step (t = 0 included).
struct StringRecord {
  double dt = 0;
  std::vector<double> transverse;  ///< r·E₂ at the transverse pickup node
  std::vector<double> axial;       ///< r·E₁ − x_eq at the axial pickup node
  std::vector<double> energy;      ///< diagnostics().total() (when asked for)
  double initial_kinetic = 0;      ///< K(0): the vibration energy (V(0) is the equilibrium's)
  double mean_iterations = 0;
  int max_iterations = 0;
  double max_residual = 0;
  double wall_seconds = 0;
  double peak_transverse = 0;      ///< max |transverse|
  Diagnostics final_diagnostics;   ///< after the last step
};

struct StringRunOptions {
  Scheme scheme = Scheme::kEnergyMomentum;
  double dt = 1.0 / 176400;
  long steps = 0;
  std::vector<double> amplitudes;  ///< A_n of transverse modes n = 1, 2, … [m]
  int transverse_node = 0, axial_node = 0;
  Damping damping;
  bool record_energy = false;
  double tolerance = 1e-13;
};

/// Runs the string from its equilibrium with the mode combination of
/// `o.amplitudes`. Throws StepFailure if a step does not converge.
StringRecord run_string(const TestString& s, const StringRunOptions& o);

/// max_k |E_k − E_0| / scale.
double max_energy_error(const std::vector<double>& energy, double scale);

/// The energy–momentum (midpoint-type) scheme on ẍ = −ω²x: the implicit
/// midpoint rule, one step multiplies q + iω⁻¹q̇ by (1 − iωΔt/2)/(1 + iωΔt/2),
/// a rotation by 2 atan(ωΔt/2): the discrete frequency is
/// <pre>
///   ω̃ = (2/Δt) atan(ωΔt/2),   ω̃/ω − 1 = −(ωΔt)²/12 + (ωΔt)⁴/80 − …
/// </pre>
double midpoint_frequency(double omega, double dt);

/// Kirchhoff–Carrier backbone of a single mode n = 1 of peak amplitude A
/// [docs/validation.md, "Reference problems: Nonlinear string"]: the exact elliptic form
/// ω/ω0 = π√(1+ε)/(2K(m)), ε = EAπ²A²/(4T0L²), m = ε/(2(1+ε)).
double kirchhoff_carrier_ratio(double EA, double T0, double L, double A);
/// Its first order, (3/32)(EA/T0)(πA/L)².
double kirchhoff_carrier_shift(double EA, double T0, double L, double A);

}  // namespace liebeam::testing
