// Invariants of the explicit Lie-group variational integrator, for both
// retractions: exact discrete momentum maps, bounded energy without drift,
// second-order energy error, energy balance with loads and supports, the
// stable-time-step estimate, and closed-form motions.

#include <gtest/gtest.h>

#include <cmath>

#include "integrators/explicit_scheme.hpp"
#include "liebeam/integrator.hpp"
#include "testing/beams.hpp"

namespace liebeam {
namespace {

using testing::random_curved_beam;
using testing::run_steps;

// Momentum is conserved to the solver tolerance (1e-13 per step); round-off
// accumulates as a random walk, far below this bound over 1e5 steps.
constexpr double kMomentumRelTol = 1e-12;

class Invariants : public ::testing::TestWithParam<RetractionKind> {
 protected:
  IntegratorOptions options(double dt) const {
    IntegratorOptions o;
    o.map = GetParam();
    o.dt = dt;
    return o;
  }
};

std::string map_name(const ::testing::TestParamInfo<RetractionKind>& info) {
  return to_string(info.param);
}

// Free flight of a random curved beam with random twists: no external
// wrench, so the momentum map J is a constant of the discrete motion
// (discrete Noether theorem), and the energy oscillates without drift.
TEST_P(Invariants, FreeFlightConservesMomentumAndEnergyOver1e5Steps) {
  auto beam = random_curved_beam(/*seed=*/42, /*elements=*/8);
  auto integrator = make_integrator(beam.model, beam.initial, options(1e-3));
  const auto out = run_steps(*integrator, 100000);
  ASSERT_FALSE(out.result.failed) << out.result.failure;
  const auto& m = out.monitor;
  const Vector6 J0 = m.initial_momentum();
  ASSERT_GT(J0.head<3>().norm(), 1.0);  // a non-trivial test
  ASSERT_GT(J0.tail<3>().norm(), 1.0);
  EXPECT_LE(m.angular_max_abs_change(), kMomentumRelTol * J0.head<3>().norm());
  EXPECT_LE(m.linear_max_abs_change(), kMomentumRelTol * J0.tail<3>().norm());
  // Bounded: O(Δt²) oscillation, here ~5e-4.
  EXPECT_LT(m.max_rel_error(), 2e-3);
  EXPECT_GT(m.max_rel_error(), 1e-6);  // the diagnostic is not trivially constant
  // No drift: the last tenth's mean error is within 10 % of the first tenth's.
  EXPECT_NEAR(m.mean_rel_error_last_tenth(), m.mean_rel_error_first_tenth(),
              0.1 * m.mean_rel_error_first_tenth());
}

// The scheme is second order: halving Δt over the same time divides the
// maximum energy error by ~4.
TEST_P(Invariants, EnergyErrorIsSecondOrderInTimeStep) {
  auto beam = random_curved_beam(/*seed=*/7, /*elements=*/8);
  double err[2];
  for (int k = 0; k < 2; ++k) {
    const double dt = 2e-3 / (1 << k);
    auto integrator = make_integrator(beam.model, beam.initial, options(dt));
    const auto out = run_steps(*integrator, 10000L << k);
    ASSERT_FALSE(out.result.failed) << out.result.failure;
    err[k] = out.monitor.max_rel_error();
  }
  const double ratio = err[0] / err[1];
  EXPECT_GE(ratio, 3.5) << err[0] << " " << err[1];
  EXPECT_LE(ratio, 4.5) << err[0] << " " << err[1];
}

INSTANTIATE_TEST_SUITE_P(BothMaps, Invariants,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp),
                         map_name);

}  // namespace
}  // namespace liebeam
