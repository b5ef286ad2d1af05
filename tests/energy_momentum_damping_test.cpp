// Damping in the energy–momentum scheme (energy_momentum_scheme.hpp,
// (3.11)–(3.12)) where only it can run: the stiff steel wire at audio rate,
// whose balance K + V + D − W holds to solver tolerance with D
// non-decreasing. The balance, momentum and decay rates every scheme shares
// are in scheme_conformance_test.cpp.

#include <gtest/gtest.h>

#include <iostream>

#include "liebeam/integrator.hpp"
#include "testing/scheme_fixtures.hpp"
#include "testing/steel_wire.hpp"

namespace liebeam {
namespace {

using testing::map_name;

class EnergyMomentumDamping : public testing::SchemeTest<Scheme::kEnergyMomentum> {};

// The steel wire at Δt = 1/44100 s with both kinds of damping: every step
// converges and K + V + D stays constant to the undamped scheme's accuracy.
TEST_P(EnergyMomentumDamping, SteelWireBalanceIsExact) {
  auto wire = testing::steel_wire();
  wire.model.damping = testing::damping_of(1e-6, 20);
  IntegratorOptions o = options(1.0 / 44100);
  o.tolerance = 1e-13;
  auto integrator = make_integrator(wire.model, wire.initial, o);
  const testing::Balance b = testing::run_balance(*integrator, 2000);
  const double scale = b.first.kinetic + b.first.potential;
  std::cout << "[ wire     ] " << to_string(GetParam()) << ": |ΔE|/(K+V) " << b.max_abs_error / scale
            << ", |ΔE|/K0 " << b.max_abs_error / b.first.kinetic << ", D/K0 "
            << b.last.dissipated / b.first.kinetic << "\n";
  EXPECT_TRUE(b.monotone);
  EXPECT_GT(b.last.dissipated, 0.2 * b.first.kinetic);
  EXPECT_LT(b.max_abs_error, 1e-12 * scale);
}

INSTANTIATE_TEST_SUITE_P(BothMaps, EnergyMomentumDamping,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp), map_name);

}  // namespace
}  // namespace liebeam
