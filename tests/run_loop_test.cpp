/// @file run_loop_test.cpp
/// run()'s loop (observer.hpp): observers are flushed and progress is
/// reported about every RunOptions interval of wall time, whatever a step
/// costs.

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "liebeam/config.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/observer.hpp"

namespace liebeam {
namespace {

/// Stands for a slow step (a large model): every observation takes 20 ms of
/// wall time. Counts the flushes.
struct SlowObserver final : Observer {
  int flushes = 0;
  void begin(const Integrator&, long) override {}
  void observe(const Integrator&) override {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  void end(const Integrator&, const RunResult&) override {}
  void flush() override { ++flushes; }
};

// 60 steps of at least 20 ms: 1.2 s or more, so a 50 ms interval gives about
// 24 flushes and reports (more on a loaded machine, never fewer). Reading the
// clock only every 64 steps would give one of each.
TEST(RunLoop, SlowStepsAreFlushedAndReportedAboutEveryInterval) {
  const SimulationConfig cfg = parse_config(example_config("flying-beam"), "flying-beam");
  auto integrator = make_integrator(cfg.model, cfg.initial, cfg.integrator);
  SlowObserver slow;
  int reports = 0;
  RunOptions o;
  o.duration = 60 * cfg.integrator.dt;
  o.flush_interval = 0.05;
  o.progress_interval = 0.05;
  o.progress = [&](long, long, double) { ++reports; };
  const RunResult r = run(*integrator, o, {&slow});
  ASSERT_FALSE(r.failed) << r.failure;
  EXPECT_EQ(r.steps, 60);
  EXPECT_GE(slow.flushes, 12);
  EXPECT_GE(reports, 12);
  EXPECT_LE(slow.flushes, 61);
}

}  // namespace
}  // namespace liebeam
