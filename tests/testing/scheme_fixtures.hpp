#pragma once
// Fixtures shared by the scheme tests (scheme_conformance_test.cpp and the
// scheme-specific files): the options of a scheme and map, straight beams
// with the spaghetti constants, the pinned–pinned axial chain (a linear
// system with closed-form modes), a clamp swung about, and a run that
// records the energy balance K + V + D − W step by step.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "liebeam/beam_model.hpp"
#include "liebeam/discretisation.hpp"
#include "liebeam/integrator.hpp"
#include "testing/beams.hpp"

namespace liebeam::testing {

inline IntegratorOptions scheme_options(Scheme scheme, RetractionKind map, double dt) {
  IntegratorOptions o;
  o.scheme = scheme;
  o.map = map;
  o.dt = dt;
  return o;
}

/// Test names of a suite parametrised by the retraction.
inline std::string map_name(const ::testing::TestParamInfo<RetractionKind>& info) {
  return to_string(info.param);
}

/// Kelvin–Voigt retardation time τ on every strain component, mass-proportional rate c.
inline Damping damping_of(double tau, double c) {
  Damping d;
  d.kelvin_voigt.setConstant(tau);
  d.mass_proportional = c;
  return d;
}

/// A free straight beam with the spaghetti constants.
inline BeamModel straight_beam(const Vector3& origin, const Vector3& direction, double length,
                               int elements) {
  BeamModel m;
  m.reference = ReferenceShape::straight(origin, direction, length, elements);
  m.properties = spaghetti_properties();
  return m;
}

/// Pinned–pinned straight bar along E₁, N elements of ℓ = L/N. A purely axial
/// motion keeps every rotation at I, so the discrete model is exactly the
/// linear chain m_a ü_a = (EA/ℓ)(u_{a+1} − 2u_a + u_{a−1}) (τ⁻¹ of a pure
/// translation is that translation, for both maps), with modes sin(nπa/N) and
/// ω_n = (2/ℓ)√(EA/ρA) sin(nπ/2N).
struct AxialChain {
  static constexpr int kElements = 10;
  static constexpr double kLength = 10;
  static BeamModel model(const Damping& damping) {
    BeamModel m = straight_beam(Vector3::Zero(), Vector3::UnitX(), kLength, kElements);
    m.start = m.end = Support::kPinned;
    m.damping = damping;
    return m;
  }
  static double omega(int n) {
    const double ell = kLength / kElements;
    const Vector6& c = spaghetti_properties().stiffness;
    const Vector6& j = spaghetti_properties().inertia;
    return 2 / ell * std::sqrt(c[3] / j[3]) * std::sin(n * std::numbers::pi / (2 * kElements));
  }
  /// Body twists of mode n with peak axial velocity `amplitude`.
  static InitialConditions mode_velocity(int n, double amplitude) {
    InitialConditions ic;
    for (int a = 0; a <= kElements; ++a)
      ic.body_twists.push_back(twist<double>(
          Vector3::Zero(),
          Vector3(amplitude * std::sin(n * std::numbers::pi * a / kElements), 0, 0)));
    return ic;
  }
};

/// Decay rate σ of the axial displacement of `node`: a least-squares fit of
/// log|u| at its extrema (each located by a parabola through three samples).
/// For u = C e^{−σt} sin(ω_d t + φ) the extrema are π/ω_d apart and lie on
/// C' e^{−σt} exactly.
inline double measured_decay_rate(Integrator& integrator, int node, double duration) {
  const double x0 = integrator.poses()[node].r.x();
  double u[3] = {0, 0, 0};
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int n = 0;
  const double dt = integrator.options().dt;
  while (integrator.time() < duration) {
    integrator.step();
    u[0] = u[1];
    u[1] = u[2];
    u[2] = integrator.poses()[node].r.x() - x0;
    if (integrator.steps() < 3) continue;
    if ((u[1] - u[0]) * (u[2] - u[1]) < 0) {  // an extremum near the middle sample
      const double curvature = u[0] - 2 * u[1] + u[2];
      const double shift = 0.5 * (u[0] - u[2]) / curvature;  // in steps, |shift| ≤ ½
      const double peak = u[1] - 0.25 * (u[0] - u[2]) * shift;
      const double t = integrator.time() - dt + shift * dt;
      const double y = std::log(std::abs(peak));
      sx += t;
      sy += y;
      sxx += t * t;
      sxy += t * y;
      ++n;
    }
  }
  EXPECT_GE(n, 6) << "too few extrema to fit";
  return -(n * sxy - sx * sy) / (n * sxx - sx * sx);
}

/// A free random curved beam under two dead loads: a point force at a node
/// and gravity.
struct DeadLoadedBeam {
  RandomBeam beam;
  Vector3 force{0.5, -2.0, 1.0}, gravity{0, 0, -9.81};
  int node = 2;
  /// Their work from poses g0 to g, the drop of their potential:
  /// W = Σ_a (m_a ρA g + F δ_a,node)·(r_a − r_a⁰).
  double work(const Discretisation& d, const std::vector<Se3>& g0, const std::vector<Se3>& g) const {
    double W = 0;
    for (int a = 0; a < d.nodes(); ++a) {
      const Vector3 dr = g[a].r - g0[a].r;
      W += (d.node_length(a) * d.inertia()[3] * gravity).dot(dr);
      if (a == node) W += force.dot(dr);
    }
    return W;
  }
};

inline DeadLoadedBeam dead_loaded_beam() {
  DeadLoadedBeam b;
  b.beam = random_curved_beam(5, 6);
  b.beam.model.loads.push_back(Load{Load::Kind::kForce, b.node, b.force, TimeProfile::constant()});
  b.beam.model.loads.push_back(Load{Load::Kind::kGravity, 0, b.gravity, TimeProfile::constant()});
  return b;
}

/// A clamp (or pin) swung sideways and turned from rest: its velocity jumps
/// at t = 0, 1, 1.5, 2 and 3 s.
inline EndMotion swing() {
  EndMotion s;
  s.displacement = Vector3(0, 1.0, 0.5);
  s.displacement_profile = TimeProfile::table({0, 1, 2, 3}, {0, 1, -1, 0});
  s.rotation = Vector3(0.3, 0, 0.4);
  s.rotation_profile = TimeProfile::table({0, 1.5, 3}, {0, 1, 0});
  return s;
}

/// The spaghetti beam of length 10 along E₁, 8 elements, its start node driven.
inline BeamModel driven_beam(Support start, const EndMotion& motion) {
  BeamModel m = straight_beam(Vector3::Zero(), Vector3::UnitX(), 10, 8);
  m.start = start;
  m.start_motion = motion;
  return m;
}

/// Distance between two configurations: max over nodes of |Δr| + ℓ|log(R₁ᵀR₂)|.
inline double pose_distance(const std::vector<Se3>& a, const std::vector<Se3>& b, double ell) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    d = std::max(d, (a[i].r - b[i].r).norm() +
                        ell * so3_log<double>(Matrix3(a[i].R.transpose() * b[i].R)).norm());
  return d;
}

/// Convergence in Δt: the distances, at time T, of the runs at Δt0/2^k
/// (k < levels) from the run at Δt0/refine, all from (model, initial) with
/// `options` but for the step.
inline std::vector<double> refinement_errors(const BeamModel& model, const InitialConditions& initial,
                                             IntegratorOptions options, double T, double dt0,
                                             int levels, int refine, double ell) {
  auto poses_at_T = [&](double dt) {
    options.dt = dt;
    auto integrator = make_integrator(model, initial, options);
    for (long k = 0, steps = std::lround(T / dt); k < steps; ++k) integrator->step();
    return integrator->poses();
  };
  const std::vector<Se3> ref = poses_at_T(dt0 / refine);
  std::vector<double> err;
  for (int k = 0; k < levels; ++k) err.push_back(pose_distance(poses_at_T(dt0 / (1 << k)), ref, ell));
  return err;
}

/// A suite of one scheme over the two retractions.
template <Scheme kScheme>
class SchemeTest : public ::testing::TestWithParam<RetractionKind> {
 protected:
  IntegratorOptions options(double dt) const { return scheme_options(kScheme, GetParam(), dt); }
};

/// What run_balance saw of E = K + V + D − W (Diagnostics::total) over a run.
struct Balance {
  double max_abs_error = 0;   ///< max_j |E_j − E_0|
  double max_step_error = 0;  ///< max_j |E_{j+1} − E_j|
  double max_energy = 0;      ///< max_j K_j + V_j
  bool monotone = true;       ///< D never decreased
  int max_iterations = 0;     ///< most solver iterations of a step
  Diagnostics first, last;
};

/// Steps `steps` times (a step that does not converge throws StepFailure,
/// which fails the test); `each` is called after every step.
template <typename Each>
Balance run_balance(Integrator& integrator, long steps, Each&& each) {
  Balance b;
  b.first = integrator.diagnostics();
  b.max_energy = b.first.kinetic + b.first.potential;
  double d_prev = b.first.dissipated, e_prev = b.first.total();
  for (long k = 0; k < steps; ++k) {
    b.max_iterations = std::max(b.max_iterations, integrator.step().max_iterations);
    const Diagnostics d = integrator.diagnostics();
    b.max_step_error = std::max(b.max_step_error, std::abs(d.total() - e_prev));
    e_prev = d.total();
    b.monotone = b.monotone && d.dissipated >= d_prev;
    d_prev = d.dissipated;
    b.max_abs_error = std::max(b.max_abs_error, std::abs(d.total() - b.first.total()));
    b.max_energy = std::max(b.max_energy, d.kinetic + d.potential);
    each();
  }
  b.last = integrator.diagnostics();
  return b;
}

inline Balance run_balance(Integrator& integrator, long steps) {
  return run_balance(integrator, steps, [] {});
}

}  // namespace liebeam::testing
