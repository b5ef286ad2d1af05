#include "liebeam/observer.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>

namespace liebeam {

void EnergyMonitor::begin(const Integrator& integrator, long planned_steps) {
  planned_ = planned_steps;
  last_ = integrator.diagnostics();
  e0_ = last_.total();
  j0_ = last_.momentum;
  e_ref_ = 0;
  max_abs_error_ = sum_first_ = sum_last_ = 0;
  n_first_ = n_last_ = 0;
  dj_angular_ = dj_linear_ = 0;
  record(integrator);
}

void EnergyMonitor::observe(const Integrator& integrator) {
  last_ = integrator.diagnostics();
  record(integrator);
}

namespace {
/// RunStop (kNonFinite) unless every figure of `d` is finite.
void check_finite(const Diagnostics& d, const Integrator& integrator) {
  const double figures[] = {d.kinetic, d.potential, d.dissipated, d.external_work};
  const char* names[] = {"kinetic energy", "potential energy", "dissipated energy",
                         "external work"};
  std::string what;
  double value = 0;
  for (int i = 0; i < 4 && what.empty(); ++i)
    if (!std::isfinite(figures[i])) {
      what = names[i];
      value = figures[i];
    }
  for (int i = 0; i < 6 && what.empty(); ++i)
    if (!std::isfinite(d.momentum[i])) {
      what = i < 3 ? "angular momentum" : "linear momentum";
      value = d.momentum[i];
    }
  if (!what.empty() || !std::isfinite(d.total())) {
    char buf[300];
    std::snprintf(buf, sizeof buf,
                  "the %s is %g at t = %.6g s (step %ld): the model's magnitudes overflow "
                  "double precision",
                  what.empty() ? "total energy" : what.c_str(), what.empty() ? d.total() : value,
                  integrator.time(), integrator.steps());
    throw RunStop(RunStop::Cause::kNonFinite, buf);
  }
}
}  // namespace

void EnergyMonitor::record(const Integrator& integrator) {
  check_finite(last_, integrator);
  const long k = integrator.steps();
  const double err = std::abs(last_.total() - e0_);
  e_ref_ = std::max(e_ref_, std::abs(last_.kinetic + last_.potential));
  max_abs_error_ = std::max(max_abs_error_, err);
  // Tenths of the planned run: rows 1..n/10 and the last n/10 rows.
  const long tenth = std::max(1L, planned_ / 10);
  if (k >= 1 && k <= tenth) {
    sum_first_ += err;
    ++n_first_;
  }
  if (k > planned_ - tenth) {
    sum_last_ += err;
    ++n_last_;
  }
  const Vector6 dj = last_.momentum - j0_;
  dj_angular_ = std::max(dj_angular_, angular(dj).norm());
  dj_linear_ = std::max(dj_linear_, linear(dj).norm());
}

void EnergyMonitor::end(const Integrator&, const RunResult&) {}

void EnergyMonitor::save_state(detail::ByteWriter& out) const {
  out.put(static_cast<std::int64_t>(planned_));
  for (double x : {e0_, e_ref_, max_abs_error_, sum_first_, sum_last_, dj_angular_, dj_linear_})
    out.put(x);
  out.put(static_cast<std::int64_t>(n_first_));
  out.put(static_cast<std::int64_t>(n_last_));
  out.put(j0_);
  for (double x : {last_.time, last_.kinetic, last_.potential, last_.external_work, last_.dissipated})
    out.put(x);
  out.put(last_.momentum);
}

void EnergyMonitor::load_state(detail::ByteReader& in) {
  std::int64_t planned = 0, n_first = 0, n_last = 0;
  in.get(&planned);
  for (double* x : {&e0_, &e_ref_, &max_abs_error_, &sum_first_, &sum_last_, &dj_angular_, &dj_linear_})
    in.get(x);
  in.get(&n_first);
  in.get(&n_last);
  planned_ = planned;
  n_first_ = n_first;
  n_last_ = n_last;
  in.get(&j0_);
  for (double* x : {&last_.time, &last_.kinetic, &last_.potential, &last_.external_work, &last_.dissipated})
    in.get(x);
  in.get(&last_.momentum);
}

void save_run_result(const RunResult& r, detail::ByteWriter& out) {
  for (long x : {r.steps, r.planned_steps, r.total_iterations, r.subdivisions, r.jacobian_evaluations})
    out.put(static_cast<std::int64_t>(x));
  out.put(static_cast<std::int64_t>(r.max_iterations));
  out.put(r.max_residual);
}

void load_run_result(detail::ByteReader& in, RunResult* r) {
  std::int64_t v[6];
  for (std::int64_t& x : v) in.get(&x);
  r->steps = v[0];
  r->planned_steps = v[1];
  r->total_iterations = v[2];
  r->subdivisions = v[3];
  r->jacobian_evaluations = v[4];
  r->max_iterations = static_cast<int>(v[5]);
  in.get(&r->max_residual);
}

double EnergyMonitor::mean_rel_error_first_tenth() const {
  return n_first_ ? sum_first_ / n_first_ / e_ref_ : std::nan("");
}
double EnergyMonitor::mean_rel_error_last_tenth() const {
  return n_last_ ? sum_last_ / n_last_ / e_ref_ : std::nan("");
}

long planned_steps(double duration, double dt) {
  if (!(std::isfinite(duration) && duration > 0))
    throw std::invalid_argument("duration = " + std::to_string(duration) + " violates duration > 0");
  if (!(std::isfinite(dt) && dt > 0))
    throw std::invalid_argument("dt = " + std::to_string(dt) + " violates dt > 0");
  const double steps = duration / dt;
  if (!(steps <= kMaxSteps)) {
    char buf[200];
    std::snprintf(buf, sizeof buf,
                  "duration / dt = %.6g / %.6g = %.3g steps exceeds the ceiling of %.0e steps",
                  duration, dt, steps, kMaxSteps);
    throw std::invalid_argument(buf);
  }
  return std::max(1L, std::lround(steps));
}

namespace {

/// An observer's RunStop: the run ends where it is (no exception leaves run()).
void record_stop(const RunStop& s, const Integrator& integrator, RunResult* result) {
  if (s.cause() == RunStop::Cause::kOutput) {
    result->output_error = s.what();
  } else {
    result->failed = true;
    result->non_finite = true;
    result->failure = s.what();
    result->failed_step = integrator.steps();
  }
}

/// The stepping loop of run() and run_resumed() (from integrator.steps()).
void step_loop(Integrator& integrator, const RunOptions& options,
               const std::vector<Observer*>& observers, RunResult* result, bool stop) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const std::clock_t cpu_start = std::clock();
  auto next_report = start + std::chrono::duration<double>(options.progress_interval);
  auto next_flush = start + std::chrono::duration<double>(options.flush_interval);
  // The clock is read every `stride` steps: doubled (up to 64) while reads
  // come less than 1 ms apart, halved (down to 1) when more than 10 ms, so
  // that a microsecond step does not pay for the clock and a second-long
  // one is flushed and reported on time, not 64 steps late.
  long stride = 1, countdown = 1;
  auto last_read = start;
  for (long k = integrator.steps(); k < result->planned_steps && !stop; ++k) {
    if (options.stop_signal && *options.stop_signal) {
      result->interrupted_by = *options.stop_signal;
      break;
    }
    try {
      const StepStatus& s = integrator.step();
      result->max_iterations = std::max(result->max_iterations, s.max_iterations);
      result->max_residual = std::max(result->max_residual, s.max_residual);
      result->total_iterations += s.iterations;
      result->subdivisions += s.subdivisions;
      result->jacobian_evaluations += s.jacobian_evaluations;
      result->solve_seconds += s.solve_seconds;
    } catch (const StepFailure& f) {
      result->failed = true;
      result->failure = f.what();
      result->non_finite = f.status().non_finite;
      result->failed_step = f.step();
      result->max_residual = std::max(result->max_residual, f.status().max_residual);
      break;
    }
    ++result->steps;
    try {
      for (Observer* o : observers) o->observe(integrator);
      const bool checkpoint =
          options.checkpoint_every > 0 && result->steps % options.checkpoint_every == 0 &&
          options.checkpoint;
      if (--countdown == 0 || checkpoint) {
        const auto now = Clock::now();
        const auto since = now - last_read;
        if (since < std::chrono::milliseconds(1) && stride < 64) stride *= 2;
        else if (since > std::chrono::milliseconds(10) && stride > 1) stride /= 2;
        last_read = now;
        countdown = stride;
        if (options.progress && now >= next_report) {
          options.progress(result->steps, result->planned_steps,
                           std::chrono::duration<double>(now - start).count());
          next_report = now + std::chrono::duration<double>(options.progress_interval);
        }
        if (now >= next_flush || checkpoint) {
          for (Observer* o : observers) o->flush();
          next_flush = now + std::chrono::duration<double>(options.flush_interval);
        }
      }
      if (checkpoint) options.checkpoint(integrator, *result);
    } catch (const RunStop& s) {
      record_stop(s, integrator, result);
      break;
    }
  }
  result->wall_seconds += std::chrono::duration<double>(Clock::now() - start).count();
  result->cpu_seconds += static_cast<double>(std::clock() - cpu_start) / CLOCKS_PER_SEC;
  for (Observer* o : observers) o->end(integrator, *result);
}

}  // namespace

RunResult run(Integrator& integrator, const RunOptions& options,
              const std::vector<Observer*>& observers) {
  RunResult result;
  result.planned_steps = planned_steps(options.duration, integrator.options().dt);
  bool stop = false;
  try {
    for (Observer* o : observers) o->begin(integrator, result.planned_steps);
  } catch (const RunStop& s) {
    record_stop(s, integrator, &result);
    stop = true;
  }
  step_loop(integrator, options, observers, &result, stop);
  return result;
}

RunResult run_resumed(Integrator& integrator, const RunOptions& options,
                      const std::vector<Observer*>& observers, const RunResult& so_far) {
  RunResult result = so_far;
  result.planned_steps = planned_steps(options.duration, integrator.options().dt);
  step_loop(integrator, options, observers, &result, false);
  return result;
}

}  // namespace liebeam
