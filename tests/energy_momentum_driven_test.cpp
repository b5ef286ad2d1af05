// Driven ends in the energy–momentum scheme (energy_momentum_scheme.hpp,
// (3.13)): a uniformly translated clamp carries the beam rigidly with no
// strain and no driver work; a clamp shaken from rest and a driven pin keep
// K + V + D − W constant to solver tolerance (W including the reaction's
// work), land on their targets exactly, converge at every step, and the
// trajectory is second order against a fine-Δt reference.

#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <numbers>

#include "liebeam/integrator.hpp"
#include "testing/beams.hpp"

namespace liebeam {
namespace {

using testing::spaghetti_properties;

class EnergyMomentumDriven : public ::testing::TestWithParam<RetractionKind> {
 protected:
  IntegratorOptions options(double dt) const {
    IntegratorOptions o;
    o.scheme = Scheme::kEnergyMomentum;
    o.map = GetParam();
    o.dt = dt;
    return o;
  }
};

std::string map_name(const ::testing::TestParamInfo<RetractionKind>& info) {
  return to_string(info.param);
}

Damping some_damping(double tau, double c) {
  Damping d;
  d.kelvin_voigt.setConstant(tau);
  d.mass_proportional = c;
  return d;
}

/// Steps `steps` times (each step throws StepFailure unless its solve
/// converged); returns max_j |E_j − E_0| and max_j |E_{j+1} − E_j| with
/// E = K + V + D − W, max_j K + V, whether D never decreased, and the most
/// Newton iterations of a step.
struct Balance {
  double max_abs_error = 0;
  double max_step_error = 0;
  double max_energy = 0;
  bool monotone = true;
  int max_iterations = 0;
  Diagnostics first, last;
};
Balance run_balance(Integrator& integrator, long steps) {
  Balance b;
  b.first = integrator.diagnostics();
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
  }
  b.last = integrator.diagnostics();
  return b;
}

/// The spaghetti beam of length 10 along E1, 8 elements, start node driven.
BeamModel driven_beam(Support start, const EndMotion& motion) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), 10, 8);
  m.properties = spaghetti_properties();
  m.start = start;
  m.start_motion = motion;
  return m;
}

// A clamp translated uniformly, the beam given the same velocity: Galilean
// invariance, the beam moves rigidly with it and the driver does no work.
TEST_P(EnergyMomentumDriven, UniformlyTranslatedClampCarriesTheBeamRigidly) {
  BeamModel m;
  m.reference = ReferenceShape::straight(Vector3(1, 2, 3), Vector3(1, 1, 0), 10, 6);
  m.properties = spaghetti_properties();
  m.start = Support::kClamped;
  m.damping = some_damping(1e-3, 0);  // Kelvin–Voigt: no force on a rigid motion
  const Vector3 v(0.3, -1.2, 2.0);
  const double T = 1;
  EndMotion drive;
  drive.displacement = v * T;
  drive.displacement_profile = TimeProfile::ramp(0, T);
  m.start_motion = drive;
  InitialConditions ic;
  ic.velocity = v;
  auto integrator = make_integrator(m, ic, options(1e-3));
  while (integrator->time() < T - 1e-9) integrator->step();
  const double t = integrator->time();
  double worst = 0;
  for (int a = 0; a < m.nodes(); ++a) {
    const Se3& g0 = m.reference.poses[a];
    const Se3& g = integrator->poses()[a];
    worst = std::max({worst, (g.r - (g0.r + v * t)).norm(), (g.R - g0.R).norm()});
  }
  const Diagnostics d = integrator->diagnostics();
  std::cout << "[ rigid    ] " << to_string(GetParam()) << ": pose error " << worst
            << ", V " << d.potential << ", driver work/K " << d.external_work / d.kinetic << "\n";
  EXPECT_LT(worst, 1e-12);
  EXPECT_LT(d.potential, 1e-20);
  EXPECT_LT(std::abs(d.external_work), 1e-11 * d.kinetic);
  EXPECT_LT(d.dissipated, 1e-11 * d.kinetic);
}

/// The draft's failing case: a damped beam at rest swung and turned by its
/// clamp (velocity jumps at t = 0, 1, 1.5 s within the 1.5 s run).
EndMotion swing() {
  EndMotion s;
  s.displacement = Vector3(0, 1.0, 0.5);
  s.displacement_profile = TimeProfile::table({0, 1, 2, 3}, {0, 1, -1, 0});
  s.rotation = Vector3(0.3, 0, 0.4);
  s.rotation_profile = TimeProfile::table({0, 1.5, 3}, {0, 1, 0});
  return s;
}

// The driver's work (3.13) closes the balance K + V + D − W to solver
// tolerance, every step's Newton solve converges (a StepFailure would throw),
// and the clamp follows EndMotion::pose exactly.
TEST_P(EnergyMomentumDriven, ShakenClampClosesTheBalance) {
  BeamModel m = driven_beam(Support::kClamped, swing());
  m.damping = some_damping(1e-3, 0.02);
  auto integrator = make_integrator(m, {}, options(1e-3));
  const Balance b = run_balance(*integrator, 1500);
  const Diagnostics& d = b.last;
  const Se3 target = swing().pose(m.reference.poses[0], integrator->time());
  std::cout << "[ shaken   ] " << to_string(GetParam()) << ": per step |ΔE|/max(K+V) "
            << b.max_step_error / b.max_energy << ", over the run " << b.max_abs_error / b.max_energy << ", W " << d.external_work << ", D "
            << d.dissipated << ", K+V " << d.kinetic + d.potential << ", max iterations "
            << b.max_iterations << "\n";
  EXPECT_TRUE(b.monotone);
  EXPECT_GT(d.external_work, 0);  // the driver put energy in (and damping took some out)
  EXPECT_GT(d.dissipated, 0.01 * d.external_work);
  // Per step to solver tolerance; the run's 3000 steps accumulate it (an
  // undriven free beam under similar stresses shows the same per-step floor).
  EXPECT_LT(b.max_step_error, 1e-12 * b.max_energy);
  EXPECT_LT(b.max_abs_error, 1e-10 * b.max_energy);
  EXPECT_LT((integrator->poses()[0].r - target.r).norm(), 1e-14);
  EXPECT_LT((integrator->poses()[0].R - target.R).norm(), 1e-14);
}

// A pin driven along a path: it lands on its position exactly, its rotation
// stays free (the beam swings about it), and the reaction's work closes the
// balance.
TEST_P(EnergyMomentumDriven, DrivenPinFollowsItsPathAndClosesTheBalance) {
  EndMotion path = swing();
  path.rotation.setZero();
  BeamModel m = driven_beam(Support::kPinned, path);
  m.damping = some_damping(1e-3, 0.02);
  auto integrator = make_integrator(m, {}, options(1e-3));
  const Balance b = run_balance(*integrator, 1500);
  const Diagnostics& d = b.last;
  const Se3 target = path.pose(m.reference.poses[0], integrator->time());
  const double turned = (integrator->poses()[0].R - Matrix3::Identity()).norm();
  std::cout << "[ pin      ] " << to_string(GetParam()) << ": per step |ΔE|/max(K+V) "
            << b.max_step_error / b.max_energy << ", over the run " << b.max_abs_error / b.max_energy << ", W " << d.external_work << ", D "
            << d.dissipated << ", |R_0 − I| " << turned << ", max iterations "
            << b.max_iterations << "\n";
  EXPECT_TRUE(b.monotone);
  EXPECT_GT(d.external_work, 0);
  // Per step to solver tolerance; the run's 3000 steps accumulate it (an
  // undriven free beam under similar stresses shows the same per-step floor).
  EXPECT_LT(b.max_step_error, 1e-12 * b.max_energy);
  EXPECT_LT(b.max_abs_error, 1e-10 * b.max_energy);
  EXPECT_LT((integrator->poses()[0].r - target.r).norm(), 1e-14);
  EXPECT_GT(turned, 1e-2);  // the pin's rotation is an unknown, not held
}

/// Distance between two configurations: max over nodes of |Δr| + ℓ|log(R₁ᵀR₂)|.
double distance(const std::vector<Se3>& a, const std::vector<Se3>& b, double ell) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    d = std::max(d, (a[i].r - b[i].r).norm() +
                        ell * so3_log<double>(Matrix3(a[i].R.transpose() * b[i].R)).norm());
  return d;
}

// Second order with a driven clamp and a driven pin: the error at T against
// a 32 times finer run falls by 4 when Δt halves. The driver is a sine
// sampled at knots every 0.02 s, a multiple of every Δt, so all runs see the
// same motion.
TEST_P(EnergyMomentumDriven, DrivenTrajectoriesAreSecondOrder) {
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
    const BeamModel m = driven_beam(support, motion);
    const double T = 0.5;
    auto final_poses = [&](double dt) {
      auto integrator = make_integrator(m, {}, options(dt));
      const long steps = std::lround(T / dt);
      for (long k = 0; k < steps; ++k) integrator->step();
      return integrator->poses();
    };
    const double dt0 = 1e-2;
    const auto ref = final_poses(dt0 / 32);
    double err[3];
    for (int k = 0; k < 3; ++k) err[k] = distance(final_poses(dt0 / (1 << k)), ref, 1.25);
    const double order1 = std::log2(err[0] / err[1]), order2 = std::log2(err[1] / err[2]);
    std::cout << "[ order    ] " << to_string(GetParam())
              << (support == Support::kClamped ? " clamp" : " pin") << ": errors " << err[0]
              << ", " << err[1] << ", " << err[2] << "; orders " << order1 << ", " << order2
              << "\n";
    EXPECT_NEAR(order2, 2.0, 0.2);
  }
}

INSTANTIATE_TEST_SUITE_P(BothMaps, EnergyMomentumDriven,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp), map_name);

}  // namespace
}  // namespace liebeam
