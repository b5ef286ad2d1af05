// Long invariant runs (ctest label "long"): 1e6 steps of free flight for
// both retractions. The momentum maps are exact; what moves them is round-off,
// which accumulates at most linearly: the 1e5-step bound of 1e-12 relative
// becomes 1e-11 over 1e6 steps (measured: ~3e-12, a random walk). The energy
// error shows no drift between the first and last tenths.

#include <gtest/gtest.h>

#include "liebeam/integrator.hpp"
#include "testing/beams.hpp"

namespace liebeam {
namespace {

class LongInvariants : public ::testing::TestWithParam<RetractionKind> {};

TEST_P(LongInvariants, FreeFlightOver1e6Steps) {
  auto beam = testing::random_curved_beam(/*seed=*/2026, /*elements=*/8);
  IntegratorOptions o;
  o.map = GetParam();
  o.dt = 1e-3;
  auto integrator = make_integrator(beam.model, beam.initial, o);
  const auto out = testing::run_steps(*integrator, 1000000);
  ASSERT_FALSE(out.result.failed) << out.result.failure;
  const auto& m = out.monitor;
  const Vector6 J0 = m.initial_momentum();
  constexpr double kRoundOffPer1e5Steps = 1e-12;
  const double bound = 10 * kRoundOffPer1e5Steps;
  EXPECT_LE(m.angular_max_abs_change(), bound * J0.head<3>().norm());
  EXPECT_LE(m.linear_max_abs_change(), bound * J0.tail<3>().norm());
  EXPECT_LT(m.max_rel_error(), 2e-3);
  EXPECT_NEAR(m.mean_rel_error_last_tenth(), m.mean_rel_error_first_tenth(),
              0.1 * m.mean_rel_error_first_tenth());
  RecordProperty("max_rel_energy_error", std::to_string(m.max_rel_error()));
}

INSTANTIATE_TEST_SUITE_P(BothMaps, LongInvariants,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp),
                         [](const auto& info) { return std::string(to_string(info.param)); });

}  // namespace
}  // namespace liebeam
