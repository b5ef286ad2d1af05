// Conformance of every time-integration scheme, for both retractions, to what
// its construction promises: the discrete Noether theorem (momentum maps),
// the energy (bounded without drift for the variational schemes, exact to
// solver tolerance for the energy–momentum one), supports, driven ends,
// damping and its bookkeeping, and the work of dead loads. A scheme joins
// with one INSTANTIATE_TEST_SUITE_P line; its SchemeCase says which of the
// promises it makes and how its discrete forcing is built (where a step's
// dead load acts, which rate a damped linear mode decays at).
//
// Cost. A coupled step costs 5–25 explicit ones; two knobs keep the coupled
// schemes' part short without loosening any bound. Where an assertion holds
// at any Δt for the scheme (momentum maps and impulses, rigid motions, the
// energy balance of the energy–momentum scheme), the fixture runs at
// dt_factor times its Δt over the same simulated time. The variational
// schemes' energy bounds are O(Δt²) and are asserted at the fixture's own Δt.
// The long runs (free flight, the loaded pinned beam, the energy-order runs)
// last long_run_share of their simulated time (the explicit scheme all of
// it). Fixtures whose Δt is part of their physics (a resolved mode, a
// driver's knots) keep it for every scheme.

#include <gtest/gtest.h>

#include <cmath>
#include <complex>
#include <iostream>
#include <numbers>
#include <string>
#include <vector>

#include "liebeam/integrator.hpp"
#include "liebeam/observer.hpp"
#include "testing/beams.hpp"
#include "testing/scheme_fixtures.hpp"

namespace liebeam {
namespace {

using testing::AxialChain;
using testing::Balance;
using testing::damping_of;
using testing::random_curved_beam;
using testing::run_balance;
using testing::run_steps;
using testing::straight_beam;

constexpr double kEps = std::numeric_limits<double>::epsilon();

/// Momentum maps are conserved to round-off and solver tolerance (1e-13 per
/// step); both accumulate as a random walk, far below this over 1e5 steps.
constexpr double kMomentumRelTol = 1e-12;

/// Where the angular impulse of a constant dead force F at a node acts over
/// a step g^j → g^{j+1}: Δt r̄ × F.
enum class LoadPoint {
  kStart,      ///< r^j: the load taken at (g^j, t_j), left rectangle (explicit, implicit)
  kIncrement,  ///< r^j + R^j s(ζ), energy_momentum_scheme.hpp (3.9): Cayley's is the midpoint
};

/// The rate at which a damped linear mode (ü + 2σu̇ + ω²u = 0, 2σ = c + τω²)
/// decays under the scheme at step Δt.
enum class LinearRate {
  /// explicit_scheme.hpp (2.3)–(2.4): (1 + h)z² − (2 − a − b)z + 1 − b − h = 0,
  /// a = ω²Δt², b = τω²Δt, h = cΔt/2, so |z|² = (1 − b − h)/(1 + h).
  kExplicitCharacteristic,
  /// The trapezoidal rule, z = (1 + λΔt/2)/(1 − λΔt/2), λ = −σ + iω_d: the
  /// energy–momentum scheme on a linear chain (its header), and the implicit
  /// one, which is Newmark's average acceleration there with the viscous
  /// forces centred at t_j (implicit_scheme.hpp (3.6)).
  kTrapezoidal,
};

/// A scheme × map and what it promises.
struct SchemeCase {
  Scheme scheme;
  RetractionKind map = RetractionKind::kCayley;
  /// Δt × this where the assertions hold at any Δt (see the file comment).
  double dt_factor = 1;
  /// Share of the long runs' simulated time this scheme runs.
  double long_run_share = 1;
  /// Solver tolerance on the axial chain, an unprestressed bar whose axial
  /// stress rounds at ε EA (ℓη − ℓη₀ cancels) rather than at the size of the
  /// terms a coupled solve measures its residual against.
  double chain_tolerance = 1e-13;
  /// K + V + D − W conserved to solver tolerance at every step (else: bounded
  /// with an O(Δt²) amplitude and no drift, the variational schemes).
  bool exact_energy = false;
  /// The energy diagnostic after step j+1 is centred at t_j + Δt/2, its work
  /// W = ½(W^j + W^{j+1}) (the variational schemes); else W = W^{j+1}.
  bool centred_energy = true;
  /// A driven node starts at rest (its support masks the initial twist), so
  /// its driver first gives it the kinetic energy of the initial velocity;
  /// else it starts with its driver's velocity.
  bool driven_node_starts_at_rest = false;
  /// Why the energy balance of a damped beam whose driven end starts moving
  /// at t = 0 is only first order in Δt, where it is (else null).
  const char* damped_drive_start_first_order = nullptr;
  LoadPoint load_point = LoadPoint::kStart;
  LinearRate linear_rate = LinearRate::kTrapezoidal;
  /// The first refinement 10 ms/2^k → 10 ms/2^{k+1} of the driven-end runs
  /// in the scheme's asymptotic range (k = 1: 5 → 2.5 ms).
  int driven_asymptotic_refinement = 1;
};

std::string case_name(const ::testing::TestParamInfo<SchemeCase>& info) {
  return to_string(info.param.map);
}

void PrintTo(const SchemeCase& c, std::ostream* os) {
  *os << to_string(c.scheme) << " " << to_string(c.map);
}

// Relative error to which the energy–momentum scheme keeps K + V + D − W
// over a run of a few thousand steps (each step to its solver tolerance).
constexpr double kExactEnergyTol = 1e-12;

class SchemeConformance : public ::testing::TestWithParam<SchemeCase> {
 protected:
  const SchemeCase& scheme() const { return GetParam(); }
  std::string label() const {
    return std::string(to_string(scheme().scheme)) + " " + to_string(scheme().map);
  }
  IntegratorOptions options(double dt) const {
    return testing::scheme_options(scheme().scheme, scheme().map, dt);
  }
  /// The step of a fixture whose assertions hold at any Δt.
  double any_dt(double base) const { return base * scheme().dt_factor; }
  /// The step of a fixture that asserts the energy: its own Δt for the
  /// O(Δt²) bounds of the variational schemes, any Δt for an exact energy.
  double energy_dt(double base) const { return scheme().exact_energy ? any_dt(base) : base; }
  /// The simulated time of a long run.
  double long_run(double seconds) const { return seconds * scheme().long_run_share; }
  /// The point at which a dead force acts over the step `before` → `after`.
  Vector3 load_point(const Se3& before, const Se3& after) const;
  /// The scheme's decay rate of a linear mode ω with damping (c, τ) at Δt.
  double linear_decay_rate(double omega, double c, double tau, double dt) const;
};

Vector3 SchemeConformance::load_point(const Se3& before, const Se3& after) const {
  if (scheme().load_point == LoadPoint::kStart) return before.r;
  if (scheme().map == RetractionKind::kCayley) return 0.5 * (before.r + after.r);
  // exp: t(ζ) = J(ω)v, J = I + bW + cW², so ω × s = t − v gives s = bv + c ω×v.
  const Vector6 zeta = ExpMap::tau_inv<double>(Se3(before.inverse() * after));
  const Vector3 w = zeta.head<3>(), v = zeta.tail<3>();
  const double th = w.norm();
  const double b = th > 0 ? 2 * std::pow(std::sin(th / 2) / th, 2) : 0.5;
  const double c = th > 1e-2 ? (th - std::sin(th)) / (th * th * th)
                             : 1.0 / 6 - th * th / 120 + std::pow(th, 4) / 5040;
  return before.r + before.R * (b * v + c * w.cross(v));
}

double SchemeConformance::linear_decay_rate(double omega, double c, double tau, double dt) const {
  if (scheme().linear_rate == LinearRate::kExplicitCharacteristic) {
    const double b = tau * omega * omega * dt, h = 0.5 * c * dt;
    return -std::log((1 - b - h) / (1 + h)) / (2 * dt);
  }
  const double sigma = 0.5 * (c + tau * omega * omega);
  const std::complex<double> lambda(-sigma, std::sqrt(omega * omega - sigma * sigma));
  return -std::log(std::abs((1.0 + 0.5 * dt * lambda) / (1.0 - 0.5 * dt * lambda))) / dt;
}

// ================================================================ (a), (b) free flight

// A random curved beam with random twists, no loads, no supports: the
// momentum map is a constant of the discrete motion (discrete Noether
// theorem; for the energy–momentum scheme by B S = 0), and the energy either
// oscillates at O(Δt²) without drift (variational) or is exact.
TEST_P(SchemeConformance, FreeFlightConservesMomentumAndEnergy) {
  auto beam = random_curved_beam(/*seed=*/42, /*elements=*/8);
  const double dt = energy_dt(1e-3);
  auto integrator = make_integrator(beam.model, beam.initial, options(dt));
  const auto out = run_steps(*integrator, std::lround(long_run(100) / dt));
  ASSERT_FALSE(out.result.failed) << out.result.failure;
  const auto& m = out.monitor;
  const Vector6 J0 = m.initial_momentum();
  std::cout << "[ free     ] " << label() << " dt " << dt << ": energy " << m.max_rel_error()
            << " (first/last tenth " << m.mean_rel_error_first_tenth() << " / "
            << m.mean_rel_error_last_tenth() << "), angular "
            << m.angular_max_abs_change() / J0.head<3>().norm() << ", linear "
            << m.linear_max_abs_change() / J0.tail<3>().norm() << "\n";
  ASSERT_GT(J0.head<3>().norm(), 1.0);  // a non-trivial test
  ASSERT_GT(J0.tail<3>().norm(), 1.0);
  EXPECT_LE(m.angular_max_abs_change(), kMomentumRelTol * J0.head<3>().norm());
  EXPECT_LE(m.linear_max_abs_change(), kMomentumRelTol * J0.tail<3>().norm());
  if (scheme().exact_energy) {
    EXPECT_LT(m.max_rel_error(), kExactEnergyTol);
  } else {
    // Bounded: an O(Δt²) oscillation, ~5e-4 at the explicit step.
    EXPECT_LT(m.max_rel_error(), 2e-3);
    EXPECT_GT(m.max_rel_error(), 1e-6);  // the diagnostic is not trivially constant
    // No drift: the last tenth's mean error is within 10 % of the first tenth's.
    EXPECT_NEAR(m.mean_rel_error_last_tenth(), m.mean_rel_error_first_tenth(),
                0.1 * m.mean_rel_error_first_tenth());
  }
}

// The variational schemes are second order: halving Δt over the same time
// divides the largest energy error by ~4. The energy–momentum scheme has no
// truncation error in the energy: it stays exact at both steps.
TEST_P(SchemeConformance, EnergyErrorIsSecondOrderOrNone) {
  auto beam = random_curved_beam(/*seed=*/7, /*elements=*/8);
  double err[2];
  for (int k = 0; k < 2; ++k) {
    const double dt = energy_dt(2e-3) / (1 << k);
    auto integrator = make_integrator(beam.model, beam.initial, options(dt));
    const auto out = run_steps(*integrator, std::lround(long_run(20) / dt));
    ASSERT_FALSE(out.result.failed) << out.result.failure;
    err[k] = out.monitor.max_rel_error();
  }
  std::cout << "[ order    ] " << label() << ": energy errors " << err[0] << ", " << err[1] << "\n";
  if (scheme().exact_energy) {
    EXPECT_LT(err[0], kExactEnergyTol);
    EXPECT_LT(err[1], kExactEnergyTol);
  } else {
    EXPECT_GE(err[0] / err[1], 3.5) << err[0] << " " << err[1];
    EXPECT_LE(err[0] / err[1], 4.5) << err[0] << " " << err[1];
  }
}

// An unstressed beam moving with a uniform velocity translates rigidly:
// r_a(t) = r_a(0) + v t, R_a(t) = R_a(0), whatever the scheme and map.
TEST_P(SchemeConformance, UniformVelocityIsAnExactRigidTranslation) {
  const BeamModel m = straight_beam(Vector3(1, 2, 3), Vector3(1, 1, 0), 10, 6);
  InitialConditions ic;
  ic.velocity = Vector3(0.3, -1.2, 2.0);
  const double dt = any_dt(1e-3);
  auto integrator = make_integrator(m, ic, options(dt));
  const long steps = std::lround(1 / dt);
  for (long k = 0; k < steps; ++k) integrator->step();
  const double t = integrator->time();
  // Round-off only: a few ε per step (strains of ~ε excite ~ε stresses).
  const double tol = 10 * static_cast<double>(steps) * kEps;
  for (int a = 0; a < m.nodes(); ++a) {
    const Se3& g0 = m.reference.poses[a];
    const Se3& g = integrator->poses()[a];
    EXPECT_LT((g.r - (g0.r + ic.velocity * t)).norm(), tol * (g0.r.norm() + ic.velocity.norm() * t));
    EXPECT_LT((g.R - g0.R).cwiseAbs().maxCoeff(), tol);
  }
  EXPECT_LT(integrator->diagnostics().potential, 1e-20);
}

// ================================================================ (c) supports

// A pinned node keeps its position exactly (its rotation free), a clamped
// node its pose; the reactions do no work.
TEST_P(SchemeConformance, SupportsHoldTheirNodes) {
  auto beam = random_curved_beam(11, 6);
  beam.model.start = Support::kPinned;
  beam.model.end = Support::kClamped;
  const double dt = energy_dt(1e-3);
  auto integrator = make_integrator(beam.model, beam.initial, options(dt));
  const auto out = run_steps(*integrator, std::lround(2 / dt));
  ASSERT_FALSE(out.result.failed) << out.result.failure;
  const Se3& g0 = beam.model.reference.poses.front();
  const Se3& gN = beam.model.reference.poses.back();
  std::cout << "[ supports ] " << label() << ": energy " << out.monitor.max_rel_error() << "\n";
  EXPECT_EQ(integrator->poses().front().r, g0.r);
  EXPECT_GT((integrator->poses().front().R - g0.R).norm(), 1e-3);  // it does rotate
  EXPECT_LT(orthonormality_error(integrator->poses().front().R), 1e-14);
  EXPECT_EQ(integrator->twists().front().tail<3>(), Vector3::Zero());
  EXPECT_EQ(integrator->poses().back().r, gN.r);
  EXPECT_EQ(integrator->poses().back().R, gN.R);
  EXPECT_GT((integrator->poses()[3].r - beam.model.reference.poses[3].r).norm(), 1e-3);
  if (scheme().exact_energy) {
    EXPECT_LT(out.monitor.max_rel_error(), kExactEnergyTol);
  } else {
    EXPECT_LT(out.monitor.max_rel_error(), 2e-3);  // as in free flight: the reactions do no work
  }
}

// A pin at p leaves the rotations about p a symmetry (its reaction is a
// force through p): the angular momentum about p, L_p = J_ang − p × J_lin,
// is conserved while the linear momentum is not. Under gravity g only its
// component along g is; between two pins only its component along the axis
// through them.
TEST_P(SchemeConformance, PinsKeepTheMomentumTheyLeaveFree) {
  struct Case {
    const char* name;
    bool end_pinned;
    bool gravity;
  };
  for (const Case& c : {Case{"pin", false, false}, Case{"pin under gravity", false, true},
                        Case{"two pins", true, false}}) {
    SCOPED_TRACE(c.name);
    auto beam = random_curved_beam(11, 6);
    beam.model.start = Support::kPinned;
    if (c.end_pinned) beam.model.end = Support::kPinned;
    const Vector3 gacc(0, 0, -9.81);
    if (c.gravity) beam.model.loads.push_back(Load{Load::Kind::kGravity, 0, gacc, TimeProfile::constant()});
    const Vector3 p = beam.model.reference.poses.front().r;
    // The direction of the conserved component (all three without gravity and second pin).
    Vector3 axis = Vector3::Zero();
    if (c.gravity) axis = gacc.normalized();
    if (c.end_pinned) axis = (beam.model.reference.poses.back().r - p).normalized();
    auto about_pin = [&](const Vector6& J) -> Vector3 {
      const Vector3 L = J.head<3>() - p.cross(J.tail<3>());
      return axis.isZero() ? L : Vector3(axis * axis.dot(L));
    };
    const double dt = any_dt(1e-3);
    auto integrator = make_integrator(beam.model, beam.initial, options(dt));
    const Vector6 J0 = integrator->diagnostics().momentum;
    const Vector3 L0 = about_pin(J0);
    double worst = 0, scale = 0, linear_change = 0;
    for (long k = 0; k < std::lround(2 / dt); ++k) {
      integrator->step();
      const Vector6 J = integrator->diagnostics().momentum;
      worst = std::max(worst, (about_pin(J) - L0).norm());
      scale = std::max(scale, (J.head<3>() - p.cross(J.tail<3>())).norm());
      linear_change = std::max(linear_change, (J.tail<3>() - J0.tail<3>()).norm());
    }
    std::cout << "[ pins     ] " << label() << " " << c.name << ": conserved part "
              << worst / scale << ", linear momentum changed by "
              << linear_change / J0.tail<3>().norm() << "\n";
    EXPECT_GT(L0.norm(), 1e-2 * scale);  // the conserved part is not trivially zero
    EXPECT_GT(linear_change, 1e-2 * J0.tail<3>().norm());  // the reactions act
    EXPECT_LE(worst, kMomentumRelTol * scale);
  }
}

// ================================================================ (d) driven ends

// Galilean invariance: a beam moving uniformly with its clamped (or pinned)
// end, the end driven along r₀ + v t, translates rigidly and stays
// unstrained; Kelvin–Voigt damping, which sees strain rates only, dissipates
// nothing, and the driver does no work beyond the kinetic energy it gives a
// driven node that the scheme starts at rest (SchemeCase).
TEST_P(SchemeConformance, UniformlyTranslatedEndCarriesTheBeamRigidly) {
  for (const Support s : {Support::kClamped, Support::kPinned}) {
    for (const double tau : {0.0, 1e-3}) {
      SCOPED_TRACE(std::string(to_string(s)) + " tau " + std::to_string(tau));
      BeamModel m = straight_beam(Vector3(1, 2, 3), Vector3(1, 1, 0), 10, 6);
      m.start = s;
      m.damping = damping_of(tau, 0);
      const Vector3 v(0.3, -1.2, 2.0);
      const double T = 2;
      EndMotion drive;
      drive.displacement = v * T;
      drive.displacement_profile = TimeProfile::ramp(0, T);
      m.start_motion = drive;
      InitialConditions ic;
      ic.velocity = v;
      auto integrator = make_integrator(m, ic, options(any_dt(1e-3)));
      while (integrator->time() < T - 1e-9) integrator->step();
      const double t = integrator->time();
      for (int a = 0; a < m.nodes(); ++a) {
        const Se3& g0 = m.reference.poses[a];
        const Se3& g = integrator->poses()[a];
        EXPECT_LT((g.r - (g0.r + v * t)).norm(), 1e-12) << a;
        EXPECT_LT((g.R - g0.R).norm(), 1e-12) << a;
      }
      const Diagnostics d = integrator->diagnostics();
      const double m0 = integrator->discretisation().node_length(0) * m.properties.inertia[3];
      const double work = scheme().driven_node_starts_at_rest ? 0.5 * m0 * v.squaredNorm() : 0.0;
      EXPECT_LT(d.potential, 1e-20);
      EXPECT_LT(std::abs(d.external_work - work), 1e-11 * d.kinetic);  // round-off of 2000 steps
      EXPECT_LT(d.dissipated, 1e-11 * d.kinetic);
    }
  }
}

// A damped beam at rest swung and turned by its clamp, or dragged by a pin
// along the same path: the driven end lands on its prescribed pose (a pin on
// its position, its rotation free) at every step, and the driver's work W
// closes the balance K + V + D − W: exactly (energy–momentum), or bounded at
// O(Δt²) (variational: halving Δt divides the error by ~4).
TEST_P(SchemeConformance, DrivenEndsFollowTheirMotionAndTheirWorkClosesTheBalance) {
  double ratio[2] = {0, 0};  // clamp, pin: error at Δt over error at Δt/2
  for (const Support support : {Support::kClamped, Support::kPinned}) {
    SCOPED_TRACE(to_string(support));
    EndMotion motion = testing::swing();
    if (support == Support::kPinned) motion.rotation.setZero();
    BeamModel m = testing::driven_beam(support, motion);
    m.damping = damping_of(1e-3, 0.02);
    const Se3 g0 = m.reference.poses.front();
    double err[2];
    const int runs = scheme().exact_energy ? 1 : 2;
    for (int k = 0; k < runs; ++k) {
      const double dt = energy_dt(2e-3) / (1 << k);
      auto integrator = make_integrator(m, {}, options(dt));
      double off_target = 0, turned = 0;
      const Balance b = run_balance(*integrator, std::lround(6 / dt), [&] {
        const Se3 target = motion.pose(g0, integrator->time());
        const Se3& g = integrator->poses().front();
        off_target = std::max(off_target, (g.r - target.r).norm());
        if (support == Support::kClamped) off_target = std::max(off_target, (g.R - target.R).norm());
        if (std::abs(integrator->time() - 1.5) < 0.5 * dt) turned = (g.R - g0.R).norm();
      });
      const Diagnostics& d = b.last;
      err[k] = b.max_abs_error / b.max_energy;
      std::cout << "[ driven   ] " << label() << " " << to_string(support) << " dt " << dt
                << ": |ΔE|/max(K+V) " << err[k] << " (per step " << b.max_step_error / b.max_energy
                << "), W " << d.external_work << ", D " << d.dissipated << ", off target "
                << off_target << ", pin turned " << turned << "\n";
      EXPECT_LT(off_target, 1e-14);
      if (support == Support::kPinned) {
        EXPECT_GT(turned, 1e-2);  // at t = 1.5 s: the pin's rotation is free
      }
      EXPECT_GT(d.external_work, 1.0);  // the driver put energy in
      EXPECT_GT(d.dissipated, 0.1);  // and damping took some out
      EXPECT_GT(d.dissipated, 0.01 * d.external_work);
      EXPECT_TRUE(b.monotone);
      if (scheme().exact_energy) {
        // Per step to solver tolerance; the steps of the run accumulate it.
        EXPECT_LT(b.max_step_error, 1e-12 * b.max_energy);
        EXPECT_LT(b.max_abs_error, 1e-10 * b.max_energy);
      } else {
        EXPECT_LT(err[k], 5e-3);
      }
    }
    if (!scheme().exact_energy) ratio[support == Support::kPinned] = err[0] / err[1];
  }
  if (scheme().exact_energy) return;
  if (scheme().damped_drive_start_first_order) GTEST_SKIP() << scheme().damped_drive_start_first_order;
  for (const double r : ratio) {
    EXPECT_GT(r, 3.0);
    EXPECT_LT(r, 5.0);
  }
}

// Second order with a driven clamp and a driven pin: the error at T against
// a run at 10 ms/32 falls by 4 (order 2 ± 0.2) when Δt halves at the
// scheme's first refinement in its asymptotic range, and by at least that
// at every finer one. The driver is a sine sampled at knots every 0.02 s, a
// multiple of every Δt, so all runs see the same motion (Δt is fixed by the
// knots).
TEST_P(SchemeConformance, DrivenTrajectoriesAreSecondOrder) {
  std::vector<double> t, s;
  for (int k = 0; k <= 25; ++k) {
    t.push_back(0.02 * k);
    s.push_back(std::sin(2 * std::numbers::pi * t.back() / 0.5));
  }
  EndMotion drive;
  drive.displacement = Vector3(0, 0.4, 0.2);
  drive.displacement_profile = TimeProfile::table(t, s);
  drive.rotation = Vector3(0.2, 0.1, 0.3);
  drive.rotation_profile = TimeProfile::table(t, s);
  for (Support support : {Support::kClamped, Support::kPinned}) {
    EndMotion motion = drive;
    if (support == Support::kPinned) motion.rotation.setZero();
    const BeamModel m = testing::driven_beam(support, motion);
    const std::vector<double> err =
        testing::refinement_errors(m, {}, options(1e-2), /*T=*/0.5, /*dt0=*/1e-2, 4, 32, 1.25);
    double order[3];
    for (int k = 0; k < 3; ++k) order[k] = std::log2(err[k] / err[k + 1]);
    std::cout << "[ order    ] " << label() << " " << to_string(support) << ": errors " << err[0]
              << ", " << err[1] << ", " << err[2] << ", " << err[3] << "; orders " << order[0]
              << ", " << order[1] << ", " << order[2] << "\n";
    const int first = scheme().driven_asymptotic_refinement;
    EXPECT_NEAR(order[first], 2.0, 0.2) << to_string(support);
    for (int k = first + 1; k < 3; ++k) EXPECT_GT(order[k], 1.8) << to_string(support);
  }
}

// ================================================================ (e) damping

// A damped free beam loses a good part of its energy; the dissipated energy D,
// which never decreases, closes the balance: K + V + D stays at its initial
// value, exactly (energy–momentum) or within O(Δt²) without drift
// (variational), for Kelvin–Voigt, mass-proportional and both.
TEST_P(SchemeConformance, DissipationClosesTheEnergyBalance) {
  struct Case {
    double tau, c, duration;
    double gone;  ///< at least this share of E₀ is dissipated by the end
  };
  for (const Case& k : {Case{2e-3, 0.05, 10, 0.3}, Case{2e-3, 0, 2, 0.1}, Case{0, 0.3, 2, 0.1},
                        Case{2e-3, 0.3, 2, 0.1}}) {
    SCOPED_TRACE("tau " + std::to_string(k.tau) + " c " + std::to_string(k.c));
    auto beam = random_curved_beam(7, 6, 1.0);
    beam.model.damping = damping_of(k.tau, k.c);
    double err[2];
    const int runs = scheme().exact_energy ? 1 : 2;
    for (int j = 0; j < runs; ++j) {
      const double dt = energy_dt(2e-3) / (1 << j);
      auto integrator = make_integrator(beam.model, beam.initial, options(dt));
      const Balance b = run_balance(*integrator, std::lround(k.duration / dt));
      const double e0 = b.first.total();
      err[j] = b.max_abs_error / e0;
      std::cout << "[ damped   ] " << label() << " tau " << k.tau << " c " << k.c << " dt " << dt
                << ": |ΔE|/E0 " << err[j] << ", D/E0 " << b.last.dissipated / e0 << "\n";
      EXPECT_TRUE(b.monotone);
      EXPECT_GT(b.last.dissipated, k.gone * e0);
      EXPECT_LT(b.last.kinetic + b.last.potential, (1 - k.gone) * e0);
      EXPECT_LT(err[j], scheme().exact_energy ? kExactEnergyTol : 1e-2);
    }
    if (!scheme().exact_energy) {
      EXPECT_GT(err[0] / err[1], 3.3) << err[0] << " " << err[1];
      EXPECT_LT(err[0] / err[1], 4.7) << err[0] << " " << err[1];
    }
  }
}

// Kelvin–Voigt stresses are internal and objective (they depend on relative
// poses only): the discrete momentum map stays exact while the energy decays.
TEST_P(SchemeConformance, KelvinVoigtKeepsTheMomentumMap) {
  auto beam = random_curved_beam(3, 6, 1.0);
  beam.model.damping = damping_of(2e-3, 0);
  const double dt = any_dt(1e-3);
  auto integrator = make_integrator(beam.model, beam.initial, options(dt));
  const double e0 = integrator->diagnostics().total();
  const auto out = run_steps(*integrator, std::lround(5 / dt));
  ASSERT_FALSE(out.result.failed) << out.result.failure;
  const auto& m = out.monitor;
  const Vector6 J0 = m.initial_momentum();
  std::cout << "[ KV       ] " << label() << ": angular " << m.angular_max_abs_change() / J0.head<3>().norm()
            << ", linear " << m.linear_max_abs_change() / J0.tail<3>().norm() << ", D/E0 "
            << m.last().dissipated / e0 << "\n";
  EXPECT_GT(m.last().dissipated, 0.05 * e0);
  EXPECT_LE(m.angular_max_abs_change(), kMomentumRelTol * J0.head<3>().norm());
  EXPECT_LE(m.linear_max_abs_change(), kMomentumRelTol * J0.tail<3>().norm());
}

// Mass-proportional damping is a drag against fixed space: every scheme
// applies it to a rigid translation as the midpoint rule on μ̇ = −cμ, so the
// momentum falls by exactly ρ = (1 − cΔt/2)/(1 + cΔt/2) per step.
TEST_P(SchemeConformance, MassProportionalDampsARigidTranslationAtItsRate) {
  // Elements of 2 m: Δt = 10 ms is within the explicit scheme's stable step.
  BeamModel m = straight_beam(Vector3::Zero(), Vector3::UnitX(), 8, 4);
  const double c = 0.5, dt = 1e-2;
  m.damping.mass_proportional = c;
  InitialConditions ic;
  for (int a = 0; a <= 4; ++a) ic.body_twists.push_back(twist<double>(Vector3::Zero(), Vector3(0.1, 0.2, -0.3)));
  auto integrator = make_integrator(m, ic, options(dt));
  const Vector6 J0 = integrator->diagnostics().momentum;
  const double rho = (1 - 0.5 * c * dt) / (1 + 0.5 * c * dt);
  double worst = 0;
  const int steps = 100;
  for (int k = 1; k <= steps; ++k) {
    integrator->step();
    const Vector6 J = integrator->diagnostics().momentum;
    worst = std::max(worst, (J - std::pow(rho, k) * J0).norm() / J0.norm());
  }
  std::cout << "[ drag     ] " << label() << ": |J − ρ^k J0|/|J0| " << worst << "\n";
  EXPECT_LT(worst, 1e-13);
  EXPECT_NEAR(std::pow(rho, steps), std::exp(-c * dt * steps), 1e-4);  // the continuous rate, to O(Δt²)
}

// A single axial mode of the pinned–pinned chain decays at σ = ½(c + τω²)
// (continuous time) and, to the fit's accuracy, at the scheme's own rate on
// that linear system (LinearRate). Δt = 1 ms is fixed: it resolves mode 3;
// 2 s hold ~20 extrema of mode 1.
TEST_P(SchemeConformance, AxialModeDecaysAtTheClosedFormRate) {
  struct Case {
    int mode;
    double c;     ///< mass-proportional rate [1/s]
    double tauw;  ///< τ ω₁² [1/s]: sets the Kelvin–Voigt retardation time
    double duration;
  };
  const double w1 = AxialChain::omega(1);
  for (const Case& k : {Case{1, 0.5, 0, 2}, Case{1, 0, 0.5, 2}, Case{1, 0.3, 0.2, 2}, Case{3, 0, 0.5, 0.5}}) {
    SCOPED_TRACE("mode " + std::to_string(k.mode) + " c " + std::to_string(k.c) + " tau w1^2 " +
                 std::to_string(k.tauw));
    Damping damping;
    damping.mass_proportional = k.c;
    damping.kelvin_voigt.setConstant(k.tauw / (w1 * w1));
    const double dt = 1e-3;
    IntegratorOptions o = options(dt);
    o.tolerance = scheme().chain_tolerance;
    auto integrator =
        make_integrator(AxialChain::model(damping), AxialChain::mode_velocity(k.mode, 0.1), o);
    const double w = AxialChain::omega(k.mode);
    const double tau = damping.kelvin_voigt[3];
    const double sigma = 0.5 * (k.c + tau * w * w);
    const double sigma_dt = linear_decay_rate(w, k.c, tau, dt);
    const double measured = testing::measured_decay_rate(*integrator, AxialChain::kElements / 2, k.duration);
    std::cout << "[ decay    ] " << label() << " mode " << k.mode << ": sigma " << sigma
              << ", scheme " << sigma_dt << ", measured " << measured << "\n";
    EXPECT_NEAR(measured, sigma, 0.01 * sigma);
    EXPECT_NEAR(measured, sigma_dt, 1e-4 * sigma_dt);
    // The motion stayed axial (no rotation, no transverse drift).
    for (const Se3& g : integrator->poses()) {
      EXPECT_LT((g.R - Matrix3::Identity()).norm(), 1e-14);
      EXPECT_LT(g.r.tail<2>().norm(), 1e-14);
    }
  }
}

// Damping enters continuously: without it D = 0 exactly; with τ = εθ the
// trajectory departs from the undamped one linearly in ε, and so does D.
TEST_P(SchemeConformance, SmallDampingIsALinearPerturbation) {
  auto beam = random_curved_beam(5, 6, 1.0);
  auto run_with = [&](double eps, double* dissipated) {
    BeamModel m = beam.model;
    m.damping = damping_of(eps * 1e-3, eps * 0.1);
    const double dt = any_dt(1e-3);
    auto integrator = make_integrator(m, beam.initial, options(dt));
    for (long j = 0; j < std::lround(1 / dt); ++j) integrator->step();
    *dissipated = integrator->diagnostics().dissipated;
    return integrator->poses();
  };
  double d0 = 1, d1 = 0, d2 = 0;
  const auto g0 = run_with(0, &d0);
  const auto g1 = run_with(1e-4, &d1);
  const auto g2 = run_with(1e-5, &d2);
  EXPECT_EQ(d0, 0.0);
  double e1 = 0, e2 = 0;
  for (std::size_t a = 0; a < g0.size(); ++a) {
    e1 = std::max(e1, (g1[a].r - g0[a].r).norm());
    e2 = std::max(e2, (g2[a].r - g0[a].r).norm());
  }
  std::cout << "[ small    ] " << label() << ": ratios " << e1 / e2 << ", " << d1 / d2 << "\n";
  EXPECT_GT(e2, 0);
  EXPECT_NEAR(e1 / e2, 10, 0.03);
  EXPECT_NEAR(d1 / d2, 10, 0.03);
}

// Retardation times far below a second still damp: D is linear in τ down to
// τ = 1e-14 s (a fuzzy "is zero" test on the times would switch them off).
TEST_P(SchemeConformance, TinyRetardationTimesStillDissipate) {
  auto beam = random_curved_beam(5, 6, 1.0);
  auto dissipated_with = [&](double tau) {
    BeamModel m = beam.model;
    m.damping = damping_of(tau, 0);
    const double dt = any_dt(1e-3);
    auto integrator = make_integrator(m, beam.initial, options(dt));
    for (int j = 0; j < 100; ++j) integrator->step();
    return integrator->diagnostics().dissipated;
  };
  const double d13 = dissipated_with(1e-13), d14 = dissipated_with(1e-14);
  std::cout << "[ tiny tau ] " << label() << ": D(1e-13) " << d13 << ", D(1e-13)/D(1e-14) "
            << d13 / d14 << "\n";
  EXPECT_GT(d14, 0);
  EXPECT_NEAR(d13 / d14, 10, 1e-3);
}

// ================================================================ (f) loads' work

// Dead loads change the momentum by their impulse exactly (the stresses
// cancel in Σ Ad*): J_lin by Δt Σ_j F, J_ang by Δt Σ_j (r̄^j × F + M), r̄
// where the scheme's forcing puts the load over the step (LoadPoint). A
// point force, gravity (J_lin grows by M g t), and distributed force and
// moment (lumped: m_a q, m_a μ at every node), whose work closes the energy
// balance.
TEST_P(SchemeConformance, DeadLoadsChangeTheMomentumByTheirImpulse) {
  struct Case {
    const char* name;
    unsigned seed;
    double duration;
    std::vector<Load> loads;
  };
  const Vector3 F(0.5, -2.0, 1.0), gacc(0, 0, -9.81), q(0.2, -0.5, 0.3), mu(0.1, 0.2, -0.3);
  const std::vector<Case> cases = {
      {"point force", 3, 5, {Load{Load::Kind::kForce, 2, F, TimeProfile::constant()}}},
      {"gravity", 5, 2, {Load{Load::Kind::kGravity, 0, gacc, TimeProfile::constant()}}},
      {"distributed", 13, 3,
       {Load{Load::Kind::kDistributedForce, 0, q, TimeProfile::constant()},
        Load{Load::Kind::kDistributedMoment, 0, mu, TimeProfile::constant()}}},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    auto beam = random_curved_beam(c.seed, 6);
    beam.model.loads = c.loads;
    const double dt = energy_dt(1e-3);
    auto integrator = make_integrator(beam.model, beam.initial, options(dt));
    const Discretisation& disc = integrator->discretisation();
    // The spatial (moment, force) every node carries.
    std::vector<Vector6> nodal(disc.nodes(), Vector6::Zero());
    for (const Load& l : c.loads)
      for (int a = 0; a < disc.nodes(); ++a) {
        const double m_a = disc.node_length(a);
        if (l.kind == Load::Kind::kForce && a == l.node) nodal[a].tail<3>() += l.vector;
        if (l.kind == Load::Kind::kGravity) nodal[a].tail<3>() += m_a * disc.inertia()[3] * l.vector;
        if (l.kind == Load::Kind::kDistributedForce) nodal[a].tail<3>() += m_a * l.vector;
        if (l.kind == Load::Kind::kDistributedMoment) nodal[a].head<3>() += m_a * l.vector;
      }
    const Diagnostics d0 = integrator->diagnostics();
    Vector6 impulse = Vector6::Zero();
    for (long k = 0; k < std::lround(c.duration / dt); ++k) {
      const std::vector<Se3> before = integrator->poses();
      integrator->step();
      for (int a = 0; a < disc.nodes(); ++a) {
        const Vector3 r = load_point(before[a], integrator->poses()[a]);
        impulse.head<3>() += dt * (r.cross(nodal[a].tail<3>()) + nodal[a].head<3>());
        impulse.tail<3>() += dt * nodal[a].tail<3>();
      }
    }
    const Diagnostics d = integrator->diagnostics();
    const Vector6 dJ = d.momentum - d0.momentum;
    std::cout << "[ impulse  ] " << label() << " " << c.name << ": angular "
              << (dJ - impulse).head<3>().norm() / (d0.momentum.head<3>().norm() + impulse.head<3>().norm())
              << ", linear "
              << (dJ - impulse).tail<3>().norm() / (d0.momentum.tail<3>().norm() + impulse.tail<3>().norm())
              << "\n";
    EXPECT_LT((dJ - impulse).tail<3>().norm(),
              1e-12 * (d0.momentum.tail<3>().norm() + impulse.tail<3>().norm()));
    EXPECT_LT((dJ - impulse).head<3>().norm(),
              1e-12 * (d0.momentum.head<3>().norm() + impulse.head<3>().norm()));
    if (std::string(c.name) == "distributed") {
      EXPECT_GT(std::abs(d.external_work), 1.0);
      EXPECT_LT(std::abs(d.total() - d0.total()),
                (scheme().exact_energy ? kExactEnergyTol : 1e-3) * (d.kinetic + d.potential));
    }
    if (std::string(c.name) == "gravity") {
      const double mass = beam.model.properties.inertia[3] * beam.model.reference.length();
      const Vector3 expected = d0.momentum.tail<3>() + mass * gacc * integrator->time();
      EXPECT_LT((d.momentum.tail<3>() - expected).norm(), 1e-12 * expected.norm());
    }
  }
}

// Dead loads (a point force and gravity) on a free beam: their work is the
// drop of their potential, W = Σ F·(r − r₀) measured here from the positions
// alone (at t_j + Δt/2 for a centred diagnostic: the mean over the step's two
// ends), in every scheme; K + V − W is conserved, exactly (energy–momentum)
// or bounded at O(Δt²) (variational).
TEST_P(SchemeConformance, DeadLoadsWorkIsTheDropOfTheirPotential) {
  const testing::DeadLoadedBeam loaded = testing::dead_loaded_beam();
  const double dt = energy_dt(1e-3);
  auto integrator = make_integrator(loaded.beam.model, loaded.beam.initial, options(dt));
  const std::vector<Se3> g0 = integrator->poses();
  auto work = [&] { return loaded.work(integrator->discretisation(), g0, integrator->poses()); };
  double work_error = 0, max_work = 0, W_prev = 0;
  const Balance b = run_balance(*integrator, std::lround(2 / dt), [&] {
    const double W = work();
    const double expected = scheme().centred_energy ? 0.5 * (W_prev + W) : W;
    W_prev = W;
    work_error = std::max(work_error, std::abs(integrator->diagnostics().external_work - expected));
    max_work = std::max(max_work, std::abs(W));
  });
  std::cout << "[ work     ] " << label() << ": |W − ΣF·Δr|/(max|W| + max(K+V)) "
            << work_error / (max_work + b.max_energy) << ", |ΔE|/max(K+V) "
            << b.max_abs_error / b.max_energy << "\n";
  EXPECT_GT(std::abs(work()), 1.0);  // the loads did work
  EXPECT_LT(work_error, 1e-12 * (max_work + b.max_energy));
  EXPECT_LT(b.max_abs_error, (scheme().exact_energy ? kExactEnergyTol : 1e-2) * b.max_energy);
}

// Pinned end, gravity, a ramped tip force and a moment pulse, over 200 s
// (long run): the energy balance K + V − W stays bounded with an O(Δt²)
// error and does not drift (variational), or holds to solver tolerance
// (energy–momentum).
TEST_P(SchemeConformance, LoadsWorkClosesTheBalanceWithAPinnedEnd) {
  double max_err[2];
  const int runs = scheme().exact_energy ? 1 : 2;
  for (int k = 0; k < runs; ++k) {
    BeamModel m = straight_beam(Vector3(1, 2, 3), Vector3(1, 1, 0), 10, 8);
    m.start = Support::kPinned;
    m.loads.push_back(Load{Load::Kind::kGravity, 0, Vector3(0, 0, -1), TimeProfile::constant()});
    m.loads.push_back(Load{Load::Kind::kForce, -1, Vector3(0, 3, 1), TimeProfile::ramp(0, 10)});
    m.loads.push_back(Load{Load::Kind::kMoment, 4, Vector3(0, 0, 2), TimeProfile::table({0, 5, 10}, {0, 1, 0})});
    const double dt = energy_dt(4e-3) / (1 << k);
    auto integrator = make_integrator(m, {}, options(dt));
    const auto out = run_steps(*integrator, std::lround(long_run(200) / dt));
    ASSERT_FALSE(out.result.failed) << out.result.failure;
    const auto& mon = out.monitor;
    std::cout << "[ pinned   ] " << label() << " dt " << dt << ": energy " << mon.max_rel_error()
              << " (first/last tenth " << mon.mean_rel_error_first_tenth() << " / "
              << mon.mean_rel_error_last_tenth() << "), W " << mon.last().external_work << "\n";
    EXPECT_GT(mon.last().external_work, 1.0);  // loads did work
    EXPECT_GT(mon.reference_energy(), 10.0);   // and the beam swings
    EXPECT_EQ(integrator->poses().front().r, m.reference.poses.front().r);
    if (scheme().exact_energy) {
      EXPECT_LT(mon.max_rel_error(), kExactEnergyTol);
    } else {
      EXPECT_LT(mon.max_rel_error(), 1e-2);  // bounded
      // No drift: errors late in the run are no larger than early ones.
      EXPECT_LT(mon.mean_rel_error_last_tenth(), 1.5 * mon.mean_rel_error_first_tenth() + 1e-6);
    }
    max_err[k] = mon.max_rel_error();
  }
  if (!scheme().exact_energy) {
    EXPECT_GE(max_err[0] / max_err[1], 3.5) << max_err[0] << " " << max_err[1];
    EXPECT_LE(max_err[0] / max_err[1], 4.5) << max_err[0] << " " << max_err[1];
  }
}

// ================================================================ the schemes

std::vector<SchemeCase> both_maps(SchemeCase c) {
  std::vector<SchemeCase> out;
  for (const RetractionKind map : {RetractionKind::kCayley, RetractionKind::kExp}) {
    c.map = map;
    out.push_back(c);
  }
  return out;
}

// The explicit scheme's 10 ms is near its stability limit on the driven
// beam; it converges faster than Δt² down to 2.5 ms (orders 2.6, 2.3–2.4).
const SchemeCase kExplicit{.scheme = Scheme::kExplicit,
                           .linear_rate = LinearRate::kExplicitCharacteristic,
                           .driven_asymptotic_refinement = 2};
const SchemeCase kImplicit{.scheme = Scheme::kImplicit,
                           .dt_factor = 5,
                           .long_run_share = 0.1,
                           .driven_node_starts_at_rest = true,
                           .damped_drive_start_first_order =
                               "the implicit scheme's first-step Kelvin–Voigt dissipation "
                               "(implicit_scheme.hpp (3.7)) is one-sided: a strain rate that jumps at "
                               "t = 0, a driver starting from rest, leaves an O(Δt) error of "
                               "K + V + D − W at that step (6.3e-5 of max(K + V) at 1 ms, 3.2e-5 at "
                               "0.5 ms; second order without Kelvin–Voigt damping)"};
const SchemeCase kEnergyMomentum{.scheme = Scheme::kEnergyMomentum,
                                 .dt_factor = 10,
                                 .long_run_share = 0.1,
                                 .chain_tolerance = 1e-10,
                                 .exact_energy = true,
                                 .centred_energy = false,
                                 .load_point = LoadPoint::kIncrement};

// A checkpoint is the whole state: an integrator built afresh and resumed
// from it takes the same steps, bit for bit, as the one that wrote it (damped,
// loaded, with a load vector changed between steps as a hammer does). A
// state of another mesh or scheme, or a cut one, is refused.
TEST_P(SchemeConformance, ResumedFromACheckpointContinuesBitForBit) {
  auto beam = random_curved_beam(5, 6, 1.0);
  beam.model.damping = damping_of(2e-3, 0.05);
  beam.model.loads.push_back(Load{Load::Kind::kForce, 3, Vector3(0.5, -1, 2), TimeProfile::constant()});
  const double dt = any_dt(1e-3);
  auto first = make_integrator(beam.model, beam.initial, options(dt));
  for (int k = 0; k < 40; ++k) first->step();
  first->set_load_vector(0, Vector3(-1, 0.25, 1));
  const std::string bytes = first->checkpoint();
  auto second = make_integrator(beam.model, beam.initial, options(dt));
  second->resume(bytes);
  ASSERT_EQ(second->steps(), first->steps());
  for (int k = 0; k < 60; ++k) {
    first->step();
    second->step();
  }
  for (int a = 0; a < beam.model.nodes(); ++a) {
    ASSERT_EQ(first->poses()[a].R, second->poses()[a].R) << "node " << a;
    ASSERT_EQ(first->poses()[a].r, second->poses()[a].r) << "node " << a;
    ASSERT_EQ(first->twists()[a], second->twists()[a]) << "node " << a;
  }
  const Diagnostics d1 = first->diagnostics(), d2 = second->diagnostics();
  EXPECT_EQ(d1.kinetic, d2.kinetic);
  EXPECT_EQ(d1.potential, d2.potential);
  EXPECT_EQ(d1.dissipated, d2.dissipated);
  EXPECT_EQ(d1.external_work, d2.external_work);
  EXPECT_EQ(d1.momentum, d2.momentum);
  EXPECT_GT(d1.dissipated, 0);  // the accumulators are part of what was resumed
  EXPECT_NE(d1.external_work, 0);

  auto coarse = random_curved_beam(5, 4, 1.0);
  auto other = make_integrator(coarse.model, coarse.initial, options(dt));
  EXPECT_THROW(other->resume(bytes), std::runtime_error);
  EXPECT_THROW(second->resume(bytes.substr(0, bytes.size() / 2)), std::runtime_error);
}


INSTANTIATE_TEST_SUITE_P(Explicit, SchemeConformance, ::testing::ValuesIn(both_maps(kExplicit)), case_name);
INSTANTIATE_TEST_SUITE_P(Implicit, SchemeConformance, ::testing::ValuesIn(both_maps(kImplicit)), case_name);
INSTANTIATE_TEST_SUITE_P(EnergyMomentum, SchemeConformance, ::testing::ValuesIn(both_maps(kEnergyMomentum)),
                         case_name);

}  // namespace
}  // namespace liebeam

