// The coupled schemes' solver layer (integrators/coupled_newton.hpp): the
// native block-tridiagonal Newton and the Ceres reference solve the same
// equations (same steps, same invariants) on the flying spaghetti and on the
// struck piano string; the element loops give bitwise the same steps on any
// thread count; and large steps on a soft cantilever released under gravity
// converge (line search, subdivision) to a solution within the scheme's time
// error of a fine explicit run.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "liebeam/beam_model.hpp"
#include "liebeam/config.hpp"
#include "liebeam/excitation.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/observer.hpp"
#include "testing/beams.hpp"

namespace liebeam {
namespace {

using testing::random_curved_beam;
using testing::spaghetti_properties;

/// max_a |r_a − r'_a| / scale and max_a ‖R_a − R'_a‖_max.
struct PoseDifference {
  double position = 0, rotation = 0;
};

PoseDifference pose_difference(const std::vector<Se3>& a, const std::vector<Se3>& b, double scale) {
  PoseDifference d;
  for (std::size_t i = 0; i < a.size(); ++i) {
    d.position = std::max(d.position, (a[i].r - b[i].r).norm() / scale);
    d.rotation = std::max(d.rotation, (a[i].R - b[i].R).cwiseAbs().maxCoeff());
  }
  return d;
}

// ---------------------------------------------------------------------------
// Native Newton and Ceres: the flying spaghetti (Simo & Vu-Quoc 1988: end
// force 8 and torque 80 for t ≤ 2.5, then free flight), 2000 steps of 2.5 ms,
// both coupled schemes. Same poses to 1e-10 of the beam's size, same momentum
// map (the loads' impulse, then constant), and for the energy–momentum scheme
// the same exact energy balance.

struct SpaghettiRun {
  std::vector<Se3> poses;
  Vector6 momentum_at_stop = Vector6::Zero(), momentum_end = Vector6::Zero();
  double momentum_drift = 0;  ///< max |J − J(stop)| / |J(stop)| in free flight
  double energy_drift = 0;    ///< max |E − E(stop)| / E(stop) in free flight
  long iterations = 0;
};

SpaghettiRun spaghetti(Scheme scheme, NonlinearSolver solver, int steps) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3(0, 8, 0), Vector3(6, -8, 0), 10, 10);
  m.properties = spaghetti_properties();
  const TimeProfile on = TimeProfile::table({0, 2.5, 2.5 + 1e-9}, {1, 1, 0});
  m.loads.push_back(Load{Load::Kind::kForce, -1, Vector3(8, 0, 0), on});
  m.loads.push_back(Load{Load::Kind::kMoment, -1, Vector3(0, 0, 80), on});
  IntegratorOptions o;
  o.scheme = scheme;
  o.solver = solver;
  o.dt = 2.5e-3;
  auto integrator = make_integrator(m, {}, o);
  SpaghettiRun out;
  double E_stop = 0;
  for (int k = 0; k < steps; ++k) {
    out.iterations += integrator->step().iterations;
    if (integrator->time() <= 2.5 + 1.5 * o.dt) continue;
    const Diagnostics d = integrator->diagnostics();
    if (E_stop == 0) {
      out.momentum_at_stop = d.momentum;
      E_stop = d.kinetic + d.potential;
    }
    out.momentum_drift = std::max(
        out.momentum_drift, (d.momentum - out.momentum_at_stop).norm() / out.momentum_at_stop.norm());
    out.energy_drift = std::max(out.energy_drift, std::abs(d.kinetic + d.potential - E_stop) / E_stop);
  }
  out.momentum_end = integrator->diagnostics().momentum;
  out.poses = integrator->poses();
  return out;
}

class NativeAndCeres : public ::testing::TestWithParam<Scheme> {};

TEST_P(NativeAndCeres, FlyingSpaghettiSameStepsAndInvariants) {
  const int steps = 2000;
  const SpaghettiRun n = spaghetti(GetParam(), NonlinearSolver::kNewton, steps);
  const SpaghettiRun c = spaghetti(GetParam(), NonlinearSolver::kCeres, steps);
  const PoseDifference d = pose_difference(n.poses, c.poses, 10.0);
  std::cout << to_string(GetParam()) << ": poses differ by " << d.position << " (r / 10 m), "
            << d.rotation << " (R); iterations native " << n.iterations << ", ceres "
            << c.iterations << "; momentum drift " << n.momentum_drift << " / "
            << c.momentum_drift << "; energy drift " << n.energy_drift << " / " << c.energy_drift
            << "\n";
  EXPECT_LE(d.position, 1e-10);
  EXPECT_LE(d.rotation, 1e-10);
  // The beam has moved and turned: the comparison is not between two rests.
  EXPECT_GT((n.poses.back().r - Vector3(6, -8, 0)).norm(), 1.0);
  EXPECT_LE(n.momentum_drift, 1e-12);
  EXPECT_LE(c.momentum_drift, 1e-12);
  EXPECT_LE((n.momentum_end - c.momentum_end).norm(), 1e-11 * c.momentum_end.norm());
  if (GetParam() == Scheme::kEnergyMomentum) {
    EXPECT_LE(n.energy_drift, 1e-11);
    EXPECT_LE(c.energy_drift, 1e-11);
  }
}

INSTANTIATE_TEST_SUITE_P(CoupledSchemes, NativeAndCeres,
                         ::testing::Values(Scheme::kImplicit, Scheme::kEnergyMomentum),
                         [](const auto& info) {
                           return info.param == Scheme::kImplicit ? std::string("Implicit")
                                                                  : std::string("EnergyMomentum");
                         });

// The struck piano C4 string (the default example: 25 elements, hammer,
// losses), 2000 steps of the energy–momentum scheme (through the hammer
// contact) with each solver at tolerance 1e-13: the same node positions to
// 1e-10 of the string's length and the same energy balance. The sections'
// rotations (≈ 5e-3 rad) are resolved by the stopping test only to ≈ 6e-9:
// the same solver at tolerance 1e-11 lands as far from its 1e-13 steps, so
// the two solvers' rotations are compared against that resolution.
struct StruckRun {
  std::vector<Se3> poses;
  std::vector<Vector3> equilibrium;
  double max_balance_error = 0;  ///< EnergyMonitor::max_rel_error: max |ΔE| / max(K + V)
  double max_displacement = 0;
  long steps = 0, jacobian_evaluations = 0;
};

StruckRun struck(NonlinearSolver solver, const std::string& tolerance, int steps) {
  SimulationConfig cfg = parse_config(example_config("piano-c4"), "<piano-c4>",
                                      {"integrator.tolerance=" + tolerance});
  cfg.integrator.solver = solver;
  const NonlinearString s = make_nonlinear_string(cfg);
  auto integrator = make_integrator(s.model, s.initial, cfg.integrator);
  StringDriver driver(*integrator, s);
  EnergyMonitor energy;
  RunOptions ro;
  ro.duration = steps * cfg.integrator.dt;
  const RunResult res = run(*integrator, ro, {&driver, &energy});
  EXPECT_FALSE(res.failed) << res.failure;
  StruckRun out;
  out.poses = integrator->poses();
  out.equilibrium = s.equilibrium;
  out.max_balance_error = energy.max_rel_error();
  out.steps = res.steps;
  out.jacobian_evaluations = res.jacobian_evaluations;
  for (int a = 0; a < s.elements() + 1; ++a)
    out.max_displacement = std::max(out.max_displacement, (out.poses[a].r - s.equilibrium[a]).norm());
  return out;
}

TEST(NativeAndCeresString, StruckPianoStringSameStepsAndEnergyBalance) {
  const StruckRun n = struck(NonlinearSolver::kNewton, "1e-13", 2000);
  const StruckRun c = struck(NonlinearSolver::kCeres, "1e-13", 2000);
  const StruckRun loose = struck(NonlinearSolver::kNewton, "1e-11", 2000);
  const double L = 0.62;
  const PoseDifference d = pose_difference(n.poses, c.poses, L);
  const PoseDifference resolution = pose_difference(n.poses, loose.poses, L);
  std::cout << "struck string: positions differ by " << d.position << " of L (largest displacement "
            << c.max_displacement << " m), rotations by " << d.rotation
            << " (tolerance 1e-11 vs 1e-13: " << resolution.rotation << "); energy balance native "
            << n.max_balance_error << ", ceres " << c.max_balance_error << "\n";
  EXPECT_GT(c.max_displacement, 1e-4);  // struck: the string moves
  // Same poses to ≤ 1e-10 (of L, and in rotation). Native Newton goes on
  // below the tolerance (to 8ε, CoupledSolveOptions::resolution) where
  // Levenberg–Marquardt stops at it, so the two differ by what 1e-13 resolves.
  EXPECT_LE(d.position, 1e-10);
  EXPECT_LE(d.rotation, 1e-10);
  EXPECT_LE(resolution.rotation, 1e-7);
  EXPECT_LE(n.max_balance_error, 1e-10);
  EXPECT_LE(c.max_balance_error, 1e-10);
  // A kept Jacobian serves most steps: no fresh one just to confirm a point
  // at its floor or at the resolution of its terms.
  std::cout << "struck string: " << n.jacobian_evaluations << " Jacobians in " << n.steps
            << " steps\n";
  EXPECT_LE(n.jacobian_evaluations, n.steps / 4);
}

// ---------------------------------------------------------------------------
// Threads: each element's terms are written to their own slots and summed in
// element order afterwards, so the steps are bitwise the same on 1 and 2
// threads (256 elements: 2 threads are used when OpenMP is available).

TEST(Threads, StepsAreBitwiseTheSameOnAnyThreadCount) {
#ifndef LIEBEAM_TEST_OPENMP
  GTEST_SKIP() << "built without OpenMP: the element loops are serial";
#endif
  for (Scheme scheme : {Scheme::kImplicit, Scheme::kEnergyMomentum}) {
    SCOPED_TRACE(to_string(scheme));
    auto beam = random_curved_beam(5, 256, 0.3);
    beam.model.loads.push_back(Load{Load::Kind::kGravity, 0, Vector3(0, 0, -1), TimeProfile::constant()});
    IntegratorOptions o;
    o.scheme = scheme;
    o.dt = 1e-3;
    auto one = make_integrator(beam.model, beam.initial, o);
    o.threads = 2;
    auto two = make_integrator(beam.model, beam.initial, o);
    for (int k = 0; k < 20; ++k) {
      ASSERT_TRUE(one->step().converged);
      ASSERT_TRUE(two->step().converged);
    }
    int differing = 0;
    for (std::size_t a = 0; a < one->poses().size(); ++a) {
      differing += (one->poses()[a].r.array() != two->poses()[a].r.array()).count();
      differing += (one->poses()[a].R.array() != two->poses()[a].R.array()).count();
      differing += (one->twists()[a].array() != two->twists()[a].array()).count();
    }
    EXPECT_EQ(differing, 0);
    EXPECT_EQ(one->diagnostics().total(), two->diagnostics().total());
  }
}

// ---------------------------------------------------------------------------
// Large steps: a soft cantilever (L = 1 m, radius 0.02 m, ρ = 2000, E = 1e6 Pa,
// G = E/3, 100 elements) clamped at one end, released from straight under
// gravity, 2 s. At 10× and 50× the explicit scheme's stable step the
// energy–momentum scheme runs to the end (line search, subdivision where a
// step fails), and the implicit scheme at 5×; the energy–momentum scheme balances energy with
// the work of gravity to its tolerance; the tip lies within the scheme's
// time error of a fine explicit run (the error estimated from the same
// scheme at half the step: e(h) ≈ 4/3 |x_h − x_{h/2}| at second order).

BeamModel soft_cantilever() {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3(0, 0, 0), Vector3(1, 0, 0), 1.0, 100);
  Material mat;
  mat.density = 2000;
  mat.young = 1e6;
  mat.shear = 1e6 / 3;
  m.properties = BeamProperties::from_section(Section::circle(0.02), mat);
  m.start = Support::kClamped;
  m.loads.push_back(Load{Load::Kind::kGravity, 0, Vector3(0, 0, -9.81), TimeProfile::constant()});
  return m;
}

struct CantileverRun {
  Vector3 tip = Vector3::Zero();
  double energy_error = 0;  ///< EnergyMonitor::max_rel_error: max |ΔE| / max(K + V)
  long subdivisions = 0;
  bool failed = false;
  std::string failure;
};

CantileverRun cantilever(Scheme scheme, double dt) {
  const BeamModel m = soft_cantilever();
  IntegratorOptions o;
  o.scheme = scheme;
  o.dt = dt;
  auto integrator = make_integrator(m, {}, o);
  EnergyMonitor energy;
  RunOptions ro;
  ro.duration = 2.0;
  const RunResult res = run(*integrator, ro, {&energy});
  CantileverRun out;
  out.failed = res.failed;
  out.failure = res.failure;
  out.tip = integrator->poses().back().r;
  out.energy_error = energy.max_rel_error();
  out.subdivisions = res.subdivisions;
  return out;
}

TEST(LargeSteps, SoftCantileverUnderGravityAtManyTimesTheExplicitStep) {
  const double dt_explicit = stable_time_step(soft_cantilever());
  const CantileverRun fine = cantilever(Scheme::kExplicit, dt_explicit / 4);
  ASSERT_FALSE(fine.failed) << fine.failure;
  ASSERT_LT(fine.tip.z(), -0.1);  // it has fallen
  struct Case {
    Scheme scheme;
    double factor;
  };
  // The implicit scheme is conditionally stable (README, "Implicit"): here
  // it runs at 5× and its energy grows without bound at 10×, where no solver
  // can help; it is tested at 5×.
  for (const Case& k : {Case{Scheme::kEnergyMomentum, 10.0}, Case{Scheme::kEnergyMomentum, 50.0},
                        Case{Scheme::kImplicit, 5.0}}) {
    const Scheme scheme = k.scheme;
    const double factor = k.factor;
    {
      SCOPED_TRACE(std::string(to_string(scheme)) + " at " + std::to_string(factor) + "x");
      const CantileverRun big = cantilever(scheme, factor * dt_explicit);
      ASSERT_FALSE(big.failed) << big.failure;
      const CantileverRun half = cantilever(scheme, 0.5 * factor * dt_explicit);
      ASSERT_FALSE(half.failed) << half.failure;
      const double time_error = 4.0 / 3.0 * (big.tip - half.tip).norm();
      const double error = (big.tip - fine.tip).norm();
      std::cout << to_string(scheme) << " " << factor << "x (dt " << factor * dt_explicit
                << " s): tip error " << error << " m, estimated time error " << time_error
                << " m, energy error " << big.energy_error << ", subdivisions "
                << big.subdivisions << "\n";
      // The estimate is of the leading term, and these steps are past the
      // asymptotic range (the errors at 5×, 10× and 50× are 1.1, 1.8 and
      // 2.3–5.9 cm: phase errors of a large swing, at 50× also depending on
      // round-off-level acceptances); allow it a factor 3, plus the
      // fine run's own error (≈ 3e-4 m: second order at Δt/4 of the explicit step).
      EXPECT_LE(error, 3 * time_error + 1e-3);
      if (scheme == Scheme::kEnergyMomentum) {
        EXPECT_LE(big.energy_error, 1e-9);
      }
    }
  }
}

}  // namespace
}  // namespace liebeam
