// The library example of README.md, compiled and checked: a free arc
// spinning and vibrating keeps its momentum and bounds its energy error.
// Keep this in step with the README's "Using it as a library".

#include <gtest/gtest.h>

#include <liebeam/integrator.hpp>
#include <liebeam/observer.hpp>

TEST(ReadmeExample, CompilesAndConservesMomentum) {
  liebeam::BeamModel model;
  model.reference = liebeam::ReferenceShape::arc({0, 0, 0}, {1, 0, 0}, {0, 1, 0},
                                                  /*radius=*/2.0, /*angle=*/1.5, /*elements=*/16);
  model.properties = liebeam::BeamProperties::from_constants(
      /*EA=*/1e4, /*GA2=*/1e4, /*GA3=*/1e4, /*GJ=*/100, /*EI2=*/100, /*EI3=*/100,
      /*rhoA=*/1, /*rhoJ=*/{20, 10, 10});
  liebeam::InitialConditions initial;
  initial.angular_velocity = {0, 0, 0.5};
  liebeam::IntegratorOptions options;  // explicit scheme, Cayley map
  options.dt = 0.5 * liebeam::stable_time_step(model);
  auto integrator = liebeam::make_integrator(model, initial, options);

  liebeam::EnergyMonitor monitor;  // or your own Observer
  liebeam::RunOptions run_options;
  run_options.duration = 10.0;                    // simulated seconds
  liebeam::RunResult result = liebeam::run(*integrator, run_options, {&monitor});
  double drift = monitor.max_rel_error();
  liebeam::Vector6 J = integrator->diagnostics().momentum;  // (angular, linear)

  ASSERT_FALSE(result.failed) << result.failure;
  EXPECT_LT(drift, 1e-2);
  EXPECT_GT(monitor.initial_momentum().head<3>().norm(), 1.0);
  EXPECT_LT((J - monitor.initial_momentum()).norm(), 1e-12 * monitor.initial_momentum().norm());
}
