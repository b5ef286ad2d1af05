// The energy–momentum scheme (integrators/energy_momentum_scheme.hpp): the
// discrete derivative's identities, exact energy and momentum in free flight,
// second order, supports, dead loads, a stiff steel wire at audio rate.

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <iostream>

#include "integrators/energy_momentum_scheme.hpp"
#include "liebeam/config.hpp"
#include "liebeam/integrator.hpp"
#include "testing/beams.hpp"
#include "testing/random.hpp"
#include "testing/scheme_fixtures.hpp"
#include "testing/steel_wire.hpp"

namespace liebeam {
namespace {

using testing::random_curved_beam;
using testing::run_steps;

using testing::map_name;

class EnergyMomentum : public testing::SchemeTest<Scheme::kEnergyMomentum> {};

TEST_P(EnergyMomentum, FreeFlightConservesEnergyAndMomentum) {
  auto beam = random_curved_beam(7, 6);
  auto integrator = make_integrator(beam.model, beam.initial, options(1e-3));
  const auto out = run_steps(*integrator, 2000);
  ASSERT_FALSE(out.result.failed) << out.result.failure;
  const auto& m = out.monitor;
  const Vector6 J0 = m.initial_momentum();
  std::cout << "[ free     ] " << to_string(GetParam()) << ": energy " << m.max_rel_error()
            << ", angular " << m.angular_max_abs_change() / J0.head<3>().norm() << ", linear "
            << m.linear_max_abs_change() / J0.tail<3>().norm() << ", iterations/step "
            << out.result.iterations_per_step() << ", "
            << 1e6 * out.result.wall_seconds / out.result.steps << " us/step\n";
  EXPECT_LT(m.max_rel_error(), 1e-12);
  EXPECT_LE(m.angular_max_abs_change(), 1e-12 * J0.head<3>().norm());
  EXPECT_LE(m.linear_max_abs_change(), 1e-12 * J0.tail<3>().norm());
}

// Second order: the error at T against a run with a 16 times smaller step
// falls by 4 when Δt halves.
TEST_P(EnergyMomentum, TrajectoryIsSecondOrder) {
  auto beam = random_curved_beam(19, 3, 1.0);
  const std::vector<double> err = testing::refinement_errors(
      beam.model, beam.initial, options(2e-3), /*T=*/0.064, /*dt0=*/2e-3, 3, 64, 1.25);
  const double order1 = std::log2(err[0] / err[1]), order2 = std::log2(err[1] / err[2]);
  std::cout << "[ order    ] " << to_string(GetParam()) << ": errors " << err[0] << ", " << err[1]
            << ", " << err[2] << "; orders " << order1 << ", " << order2 << "\n";
  EXPECT_NEAR(order2, 2.0, 0.15);
}

// The element's discrete derivative and gradient on random data, in the
// regimes the removable singularities guard: generic increments, tiny ones,
// exactly and nearly rigid ones, and none.
TEST_P(EnergyMomentum, DiscreteDerivativeIdentities) {
  test::Rng rng;
  auto beam = random_curved_beam(23, 2);
  const Discretisation disc(beam.model, GetParam());
  auto check = [&](const Vector6& za, const Vector6& zb, const Se3& h, const char* regime) {
    SCOPED_TRACE(regime);
    const EnergyMomentumElement el = with_retraction(GetParam(), [&](auto m) {
      return energy_momentum_element<decltype(m)>(disc, 0, h, za, zb);
    });
    Eigen::Matrix<double, 12, 1> z;
    z << za, zb;
    // B z = ρ, to the rounding of ρ (pose products round at ε times their
    // translations; ℓ ≈ 1.25 here, so the W-norm is about the 2-norm).
    const double nu = test::kEps * (1 + h.r.norm() + z.norm() + el.B.norm() * z.norm());
    EXPECT_LE((el.B * z - el.rho).norm(), 128 * nu);
    // B S = 0 for every rigid increment (c, Ad_{h⁻¹} c).
    const Matrix6 Ad_inv = h.inverse().Ad();
    for (int k = 0; k < 6; ++k) {
      Eigen::Matrix<double, 12, 1> s;
      s << Vector6::Unit(k), Ad_inv * Vector6::Unit(k);
      EXPECT_LE((el.B * s).norm(), 64 * test::kEps * el.B.norm() * s.norm()) << "k = " << k;
    }
    // ∇̄Φ·ρ = Φ(ρ) − Φ(0) and Σ F̄·ζ = ΔΦ.
    const double dphi = el.energy_new - el.energy_old;
    const double mag = std::abs(el.energy_new) + std::abs(el.energy_old) +
                       std::abs(el.gradient.dot(el.rho));
    EXPECT_LE(std::abs(el.gradient.dot(el.rho) - dphi), 256 * test::kEps * mag);
    EXPECT_LE(std::abs(el.force_a.dot(za) + el.force_b.dot(zb) - dphi),
              256 * test::kEps * (mag + el.force_a.norm() * za.norm() + el.force_b.norm() * zb.norm()));
    // Momentum: the two nodes' wrenches cancel in the spatial frame (g_a = I, g_b = h).
    const Vector6 net = el.force_a + coadjoint_inverse<double>(h, el.force_b);
    EXPECT_LE(net.norm(), 64 * test::kEps * (el.force_a.norm() + el.force_b.norm()) + 1e-300);
    return el;
  };
  for (int trial = 0; trial < 20; ++trial) {
    const Se3 h0 = beam.model.reference.poses[0].inverse() * beam.model.reference.poses[1];
    const Se3 h = h0 * ExpMap::tau<double>(rng.twist(0.05, 0.05));  // strained element
    const Vector6 c = rng.twist(0.3, 0.5);
    const Vector6 rigid_b = h.inverse().Ad() * c;
    check(rng.twist(0.3, 0.5), rng.twist(0.3, 0.5), h, "generic");
    check(1e-9 * rng.twist(1.0), 1e-9 * rng.twist(1.0), h, "tiny");
    check(c, rigid_b, h, "rigid");
    check(c + 1e-10 * rng.twist(1.0), rigid_b, h, "nearly rigid");
    // No increment: the static stress pair of the stored energy,
    // F_a = −dτ⁻¹_{ℓη}ᵀλ, F_b = Ad_hᵀ dτ⁻¹_{ℓη}ᵀλ (the explicit scheme's).
    const EnergyMomentumElement el = check(Vector6::Zero(), Vector6::Zero(), h, "zero");
    with_retraction(GetParam(), [&](auto m) {
      using Map = decltype(m);
      const double ell = disc.element_length(0);
      const Vector6 eta = Map::tau_inv(h) / ell;
      const Vector6 left = Map::dtau_inv_transpose_times(Vector6(ell * eta), disc.stress(0, eta));
      EXPECT_LE((el.force_a + left).norm(), 1e-12 * left.norm());
      EXPECT_LE((el.force_b - coadjoint<double>(h, left)).norm(), 1e-12 * left.norm());
    });
  }
}

// (3.6)'s defect c = Φ(ρ) − Φ(0) − ∇Φ(ρ/2)·ρ = O(|ρ|³) and Simpson's
// c_S = ρ·(∇Φ(0) + ∇Φ(ρ) − 2∇Φ(ρ/2))/6, which the scheme uses where c is
// below its rounding, differ by O(|ρ|⁵): at increments where c is resolved,
// |c_S − c|/|c| falls by 4 when z halves (measured orders 1.9–2.2; the dτ_ρ of
// ∇Φ(ρ) = dτ_ρᵀ… matters: without it Cayley's c_S is off at first order).
TEST_P(EnergyMomentum, SimpsonDefectIsTheDiscreteGradientsDefectToFifthOrder) {
  test::Rng rng;
  auto beam = random_curved_beam(23, 2);
  const Discretisation disc(beam.model, GetParam());
  const Se3 h0 = beam.model.reference.poses[0].inverse() * beam.model.reference.poses[1];
  for (int trial = 0; trial < 5; ++trial) {
    const Se3 h = h0 * ExpMap::tau<double>(rng.twist(0.05, 0.05));
    const Vector6 za = rng.twist(0.3, 0.5), zb = rng.twist(0.3, 0.5);
    std::vector<double> rel;
    for (const double t : {0.1, 0.05, 0.025}) {
      const EnergyMomentumElement el = with_retraction(GetParam(), [&](auto m) {
        return energy_momentum_element<decltype(m)>(disc, 0, h, Vector6(t * za), Vector6(t * zb));
      });
      ASSERT_NE(el.c, 0.0);
      rel.push_back(std::abs(el.c_simpson - el.c) / std::abs(el.c));
    }
    for (std::size_t k = 0; k + 1 < rel.size(); ++k) {
      const double order = std::log2(rel[k] / rel[k + 1]);
      SCOPED_TRACE("trial " + std::to_string(trial) + ", halving " + std::to_string(k));
      EXPECT_LT(rel[k], 1e-4);  // measured 9e-8 … 1.2e-5 at z/10
      EXPECT_NEAR(order, 2.0, 0.3) << rel[k] << " -> " << rel[k + 1];
    }
  }
}

// Supports: a pinned node keeps its position, a clamped one its pose; the
// reactions do no work, so the energy stays exact.
TEST_P(EnergyMomentum, SupportsHoldTheirNodesAndEnergyStaysExact) {
  auto beam = random_curved_beam(11, 6);
  beam.model.start = Support::kPinned;
  beam.model.end = Support::kClamped;
  auto integrator = make_integrator(beam.model, beam.initial, options(1e-3));
  const auto out = run_steps(*integrator, 1000);
  ASSERT_FALSE(out.result.failed) << out.result.failure;
  const Se3& g0 = beam.model.reference.poses.front();
  const Se3& gN = beam.model.reference.poses.back();
  EXPECT_EQ(integrator->poses().front().r, g0.r);
  EXPECT_GT((integrator->poses().front().R - g0.R).norm(), 1e-3);  // it does rotate
  EXPECT_LT(orthonormality_error(integrator->poses().front().R), 1e-14);
  EXPECT_EQ(integrator->poses().back().r, gN.r);
  EXPECT_EQ(integrator->poses().back().R, gN.R);
  EXPECT_EQ(integrator->twists().front().tail<3>(), Vector3::Zero());
  EXPECT_GT((integrator->poses()[3].r - beam.model.reference.poses[3].r).norm(), 1e-3);
  EXPECT_LT(out.monitor.max_rel_error(), 1e-12);
}

// Dead loads (a point force and gravity): K + V − W is conserved to solver
// tolerance with W = Σ F·(r − r₀) measured here from the positions alone, and
// the linear momentum grows by the impulse (F + M g) t exactly.
TEST_P(EnergyMomentum, DeadLoadsBalanceEnergyWithTheirWorkAndMomentumWithTheirImpulse) {
  const testing::DeadLoadedBeam loaded = testing::dead_loaded_beam();
  const Vector3 F = loaded.force, gacc = loaded.gravity;
  auto integrator = make_integrator(loaded.beam.model, loaded.beam.initial, options(1e-3));
  const Discretisation& d = integrator->discretisation();
  const std::vector<Se3> g0 = integrator->poses();
  const Diagnostics D0 = integrator->diagnostics();
  auto work = [&] { return loaded.work(d, g0, integrator->poses()); };
  double max_err = 0, max_energy = 0;
  for (int k = 0; k < 2000; ++k) {
    integrator->step();
    const Diagnostics D = integrator->diagnostics();
    const double W = work();
    max_err = std::max(max_err, std::abs(D.kinetic + D.potential - W - (D0.kinetic + D0.potential)));
    max_energy = std::max(max_energy, D.kinetic + D.potential);
    ASSERT_NEAR(D.external_work, W, 1e-12 * (std::abs(W) + max_energy));
  }
  EXPECT_GT(std::abs(work()), 1.0);  // the loads did work
  EXPECT_LT(max_err, 1e-12 * max_energy);
  const double mass = d.inertia()[3] * loaded.beam.model.reference.length();
  const Vector3 p = integrator->diagnostics().momentum.tail<3>();
  const Vector3 expected = D0.momentum.tail<3>() + (F + mass * gacc) * integrator->time();
  EXPECT_LT((p - expected).norm(), 1e-12 * expected.norm());
}

// A uniform velocity of an unstressed beam is an exact rigid translation
// (exercises the rigid-increment branches: ρ ≈ 0 and Qz ≈ 0).
TEST_P(EnergyMomentum, UniformVelocityIsAnExactRigidTranslation) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3(1, 2, 3), Vector3(1, 1, 0), 10, 6);
  m.properties = testing::spaghetti_properties();
  InitialConditions ic;
  ic.velocity = Vector3(0.3, -1.2, 2.0);
  auto integrator = make_integrator(m, ic, options(1e-2));
  for (int k = 0; k < 500; ++k) integrator->step();
  const double t = integrator->time();
  for (int a = 0; a < m.nodes(); ++a) {
    const Se3& g0 = m.reference.poses[a];
    const Se3& g = integrator->poses()[a];
    EXPECT_LT((g.r - (g0.r + ic.velocity * t)).norm(), 1e-12 * (g0.r.norm() + ic.velocity.norm() * t));
    EXPECT_LT((g.R - g0.R).cwiseAbs().maxCoeff(), 1e-12);
  }
  EXPECT_LT(integrator->diagnostics().potential, 1e-20);
}

// A solve that cannot converge in the allowed iterations is reported with
// its numbers: the round-off acceptance (3.14) does not pass a step that one
// Newton iteration left far from its solution.
TEST_P(EnergyMomentum, ReportsFailures) {
  auto beam = random_curved_beam(3, 4);
  IntegratorOptions o = options(2e-2);
  o.max_iterations = 1;
  auto integrator = make_integrator(beam.model, beam.initial, o);
  try {
    for (int k = 0; k < 10; ++k) integrator->step();
    FAIL() << "expected a StepFailure";
  } catch (const StepFailure& f) {
    EXPECT_FALSE(f.status().converged);
    EXPECT_GT(f.status().max_residual, o.tolerance);
    EXPECT_NE(std::string(f.what()).find("relative residual"), std::string::npos) << f.what();
    EXPECT_NE(std::string(f.what()).find("after 1 iterations"), std::string::npos) << f.what();
  }
}

// The round-off acceptance (3.14) on the stiff first step of the flying
// spaghetti from rest at Δt = 0.05 s (where (3.10) stalls near 6e-13): the
// step is accepted at tolerance 1e-13, its increments pass (3.14), and the
// same increments perturbed by 1e-9 of their size at one node are rejected by
// both tests.
TEST_P(EnergyMomentum, RoundOffAcceptanceRejectsPerturbedIncrements) {
  const SimulationConfig c =
      parse_config(example_config("flying-spaghetti-3d"), "<em>",
                   {"integrator.scheme=\"energy-momentum\"", "integrator.dt=0.05",
                    "integrator.tolerance=1e-13", std::string("integrator.map=\"") + to_string(GetParam()) + "\""});
  auto solved = make_integrator(c.model, c.initial, c.integrator);
  const StepStatus status = solved->step();
  const std::vector<Vector6> zeta = energy_momentum_increments(*solved);
  auto fresh = make_integrator(c.model, c.initial, c.integrator);
  const EnergyMomentumAcceptance at = energy_momentum_acceptance(*fresh, zeta);
  std::vector<Vector6> off = zeta;
  const int a = static_cast<int>(zeta.size()) / 2;
  off[a] += 1e-9 * zeta[a].norm() * Vector6::Ones();
  const EnergyMomentumAcceptance bad = energy_momentum_acceptance(*fresh, off);
  std::cout << "[ noise    ] " << to_string(GetParam()) << ": step residual " << status.max_residual
            << " (" << status.max_iterations << " iterations); at the solution " << at.scaled_residual
            << " within noise " << at.within_noise << "; perturbed " << bad.scaled_residual
            << " within noise " << bad.within_noise << "\n";
  EXPECT_TRUE(at.scaled_residual <= c.integrator.tolerance || at.within_noise);
  EXPECT_FALSE(bad.within_noise);
  EXPECT_GT(bad.scaled_residual, 100 * c.integrator.tolerance);
  EXPECT_THROW(energy_momentum_acceptance(*fresh, std::vector<Vector6>(3)), std::invalid_argument);
}

// A beam thrown against its clamp (spaghetti constants, Δt = 1e-3 s): during
// the run elements' c of (3.6) cross the removable-singularity threshold
// (element 4 at step 354 sits at 0.99999 of it). With a hard switch Newton
// stalled there at 4.6e-12; with the C¹ blend every step converges at the
// default tolerance, and K + V stays at its initial value to within the
// tolerance per step (600 steps × 1e-13).
TEST_P(EnergyMomentum, ThrownAgainstAClampConvergesEveryStep) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 10, 8);
  m.properties = testing::spaghetti_properties();
  m.start = Support::kClamped;
  InitialConditions ic;
  ic.velocity = Vector3(0, 2, 1);
  auto integrator = make_integrator(m, ic, options(1e-3));
  const auto out = run_steps(*integrator, 600);
  ASSERT_FALSE(out.result.failed) << out.result.failure;
  std::cout << "[ thrown   ] " << to_string(GetParam()) << ": energy " << out.monitor.max_rel_error()
            << ", iterations/step " << out.result.iterations_per_step() << "\n";
  EXPECT_LT(out.monitor.max_rel_error(), 600 * 1e-13);
}

/// What a steel-wire run measured.
struct WireRun {
  RunResult result;
  double max_rel_energy = 0;      ///< |E − E₀| / max(K + V)
  double max_rel_to_kinetic = 0;  ///< |E − E₀| / max K
  double omega_first = 0, omega_last = 0;  ///< max |Ω| over the first / last quarter
  double frequency = 0;           ///< from the mid node's upward zero crossings [Hz]
};

WireRun run_wire(RetractionKind map, long steps, double tolerance = 1e-13) {
  const auto wire = testing::steel_wire();
  IntegratorOptions o;
  o.scheme = Scheme::kEnergyMomentum;
  o.map = map;
  o.dt = 1.0 / 44100;
  o.tolerance = tolerance;
  auto integrator = make_integrator(wire.model, wire.initial, o);
  WireRun w;
  const Diagnostics D0 = integrator->diagnostics();
  const int mid = wire.model.nodes() / 2;
  double max_err = 0, max_e = 0, max_k = 0, y_prev = 0, t_first = -1, t_last = 0;
  int crossings = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (long k = 0; k < steps; ++k) {
    const StepStatus s = integrator->step();  // throws StepFailure if a solve did not converge
    w.result.total_iterations += s.max_iterations;
    w.result.max_iterations = std::max(w.result.max_iterations, s.max_iterations);
    w.result.max_residual = std::max(w.result.max_residual, s.max_residual);
    w.result.solve_seconds += s.solve_seconds;
    const Diagnostics D = integrator->diagnostics();
    max_err = std::max(max_err, std::abs(D.total() - D0.total()));
    max_e = std::max(max_e, D.kinetic + D.potential);
    max_k = std::max(max_k, D.kinetic);
    double omega = 0;
    for (const Vector6& xi : integrator->twists()) omega = std::max(omega, xi.head<3>().norm());
    if (k < steps / 4) w.omega_first = std::max(w.omega_first, omega);
    if (k >= steps - steps / 4) w.omega_last = std::max(w.omega_last, omega);
    const double y = integrator->poses()[mid].r.y();
    if (k > 0 && y_prev < 0 && y >= 0) {
      const double t = integrator->time() - o.dt * y / (y - y_prev);
      if (t_first < 0) t_first = t;
      t_last = t;
      ++crossings;
    }
    y_prev = y;
  }
  w.result.steps = steps;
  w.result.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  w.max_rel_energy = max_err / max_e;
  w.max_rel_to_kinetic = max_err / max_k;
  w.frequency = (crossings - 1) / (t_last - t_first);
  std::cout << "[ wire     ] " << to_string(map) << " " << steps << " steps: |ΔE|/max(K+V) "
            << w.max_rel_energy << ", |ΔE|/max K " << w.max_rel_to_kinetic << ", max|Ω| first/last quarter "
            << w.omega_first << " / " << w.omega_last << " rad/s, f1 " << w.frequency << " Hz (linear "
            << wire.linear_frequency() << "), iterations/step " << w.result.iterations_per_step()
            << " (max " << w.result.max_iterations << "), " << 1e6 * w.result.wall_seconds / steps
            << " us/step (ceres " << 1e6 * w.result.solve_seconds_per_step() << ")\n";
  return w;
}

// The steel wire at Δt = 1/44100 s, where the explicit scheme would need
// ~1e-7 s: every step converges, the energy stays exact, the angular
// velocities of the unresolved shear–rotation branch do not grow, and the
// fundamental is the linearised Reissner string's to within the 8-element
// discretisation (measured: exp +0.00 %, Cayley +1.3 %).
TEST_P(EnergyMomentum, SteelWireAtAudioRate) {
  const WireRun w = run_wire(GetParam(), 2000);
  const double f_lin = testing::steel_wire().linear_frequency();
  // Measured 1.0e-13 (Cayley), 1.2e-13 (exp) of K + V, 8e-9–1e-8 of K.
  EXPECT_LT(w.max_rel_energy, 1e-12);
  EXPECT_LT(w.max_rel_to_kinetic, 1e-7);
  EXPECT_LT(w.omega_last, 1.5 * w.omega_first);
  EXPECT_LT(w.omega_last, 2.0);  // the slope rate is ~ v₀π/L ≈ 0.5 rad/s
  EXPECT_NEAR(w.frequency / f_lin, 1.0, 0.02);
}

INSTANTIATE_TEST_SUITE_P(BothMaps, EnergyMomentum,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp), map_name);

}  // namespace
}  // namespace liebeam
