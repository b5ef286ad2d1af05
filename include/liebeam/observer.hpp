#pragma once
/// @file observer.hpp
/// Observers read an integrator after each step (energy, momentum, pickups,
/// writers). They never know which scheme ran; the scheme never knows them.

#include <csignal>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "liebeam/integrator.hpp"

namespace liebeam {

/// What a run did, and why it stopped.
struct RunResult {
  long steps = 0;              ///< steps taken
  long planned_steps = 0;      ///< steps the duration asked for
  /// A step did not converge, or the state or an observed quantity was not
  /// finite (RunStop::Cause::kNonFinite).
  bool failed = false;
  std::string failure;         ///< message of the failure (with numbers)
  long failed_step = -1;       ///< index of the failed step, −1 if none
  /// The failure is a quantity that is not finite (not a solve that failed).
  bool non_finite = false;
  /// An observer could not write its output (RunStop::Cause::kOutput): the
  /// run stopped there; the message names the path and the reason.
  std::string output_error;
  /// The run stopped on RunOptions::stop_signal (e.g. SIGINT, SIGTERM):
  /// the signal's number, 0 if none.
  int interrupted_by = 0;
  double wall_seconds = 0;     ///< wall time of the stepping loop
  /// Process CPU time of the stepping loop (all threads; std::clock): on a
  /// shared machine the measure of the work, where wall time is not.
  double cpu_seconds = 0;
  int max_iterations = 0;      ///< largest solver iteration count of any node
  double max_residual = 0;     ///< largest final relative residual of any node
  long total_iterations = 0;   ///< Σ over steps of StepStatus::iterations
  long subdivisions = 0;       ///< Σ over steps of StepStatus::subdivisions
  long jacobian_evaluations = 0;  ///< Σ over steps of StepStatus::jacobian_evaluations
  double solve_seconds = 0;    ///< Σ over steps of StepStatus::solve_seconds
  /// Mean solver iterations and solver time per step (0 before any step).
  double iterations_per_step() const { return steps ? double(total_iterations) / steps : 0; }
  double solve_seconds_per_step() const { return steps ? solve_seconds / steps : 0; }
};

/// Thrown by an observer's begin() or observe() to stop the run: run() ends
/// the run there, calls every observer's end(), and reports it in RunResult
/// (kOutput: output_error; kNonFinite: failed, failure).
class RunStop : public std::runtime_error {
 public:
  enum class Cause {
    kOutput,     ///< a write failed (full disk, a closed pipe, …)
    kNonFinite,  ///< a quantity to be recorded is NaN or ±inf
  };
  RunStop(Cause cause, const std::string& message) : std::runtime_error(message), cause_(cause) {}
  Cause cause() const { return cause_; }

 private:
  Cause cause_;
};

/// Receives the integrator before the first step, after every step, and at
/// the end (also after a failure, so that files stay valid). begin() and
/// observe() may throw RunStop; end() never throws.
class Observer {
 public:
  virtual ~Observer() = default;
  /// Called once with the initial state (steps() == 0).
  virtual void begin(const Integrator& integrator, long planned_steps) = 0;
  /// Called after every successful step.
  virtual void observe(const Integrator& integrator) = 0;
  /// Called once at the end, successful or not.
  virtual void end(const Integrator& integrator, const RunResult& result) = 0;
  /// Hands what is buffered to the operating system, whole lines only, so
  /// that a killed run leaves complete rows. run() calls it about every
  /// RunOptions::flush_interval seconds. May throw RunStop (kOutput).
  virtual void flush() {}
  /// What a checkpoint keeps of this observer (its accumulators, the rows
  /// and the bytes it has written), and its restoration in a resumed run,
  /// whose observers are built as the first run's were and get load_state()
  /// instead of begin(). flush() has been called before save_state().
  virtual void save_state(detail::ByteWriter&) const {}
  virtual void load_state(detail::ByteReader&) {}
};

/// Energy and momentum statistics over a run (feeds summary.json and the
/// invariant tests). Relative energy errors are |E_k − E_0| / E_ref with
/// E_ref = max_k (K_k + V_k), the largest mechanical energy of the run
/// (equal to |E_0| for a free system; meaningful also when E_0 = 0, e.g. a
/// beam starting at rest under loads). Throws RunStop (kNonFinite) from
/// begin() / observe() when an energy or momentum is not finite (magnitudes
/// that overflow double: a beam 1e300 m long), so no output records one.
class EnergyMonitor final : public Observer {
 public:
  void begin(const Integrator& integrator, long planned_steps) override;
  void observe(const Integrator& integrator) override;
  void end(const Integrator& integrator, const RunResult& result) override;
  void save_state(detail::ByteWriter& out) const override;
  void load_state(detail::ByteReader& in) override;

  double initial_energy() const { return e0_; }
  double final_energy() const { return last_.total(); }
  double reference_energy() const { return e_ref_; }
  double max_rel_error() const { return max_abs_error_ / e_ref_; }
  double mean_rel_error_first_tenth() const;
  double mean_rel_error_last_tenth() const;
  const Vector6& initial_momentum() const { return j0_; }
  /// max_k |J_k − J_0| of the angular (first 3) and linear (last 3) parts.
  double angular_max_abs_change() const { return dj_angular_; }
  double linear_max_abs_change() const { return dj_linear_; }
  const Diagnostics& last() const { return last_; }

 private:
  void record(const Integrator& integrator);

  long planned_ = 0;
  double e0_ = 0, e_ref_ = 0, max_abs_error_ = 0;
  double sum_first_ = 0, sum_last_ = 0;
  long n_first_ = 0, n_last_ = 0;
  Vector6 j0_ = Vector6::Zero();
  double dj_angular_ = 0, dj_linear_ = 0;
  Diagnostics last_;
};

/// Options of run().
struct RunOptions {
  /// Simulated time [s]; the run takes round(duration/dt) steps.
  double duration = 0;
  /// Called about every `progress_interval` seconds of wall time with
  /// (steps done, planned steps, elapsed wall seconds); empty = silent.
  std::function<void(long, long, double)> progress;
  double progress_interval = 2.0;
  /// Observer::flush() about every this many seconds of wall time.
  double flush_interval = 1.0;
  /// When set, read before every step: non-zero stops the run cleanly
  /// (RunResult::interrupted_by = its value, observers' end() called). A
  /// signal handler sets it (liebeam simulate: SIGINT, SIGTERM).
  const volatile std::sig_atomic_t* stop_signal = nullptr;
  /// Every this many steps (0: never), after the observers have seen the
  /// step and been flushed, `checkpoint` is called with the integrator and
  /// the run's figures so far (liebeam simulate writes checkpoint.bin); it
  /// may throw RunStop (kOutput) to stop the run.
  long checkpoint_every = 0;
  std::function<void(Integrator&, const RunResult&)> checkpoint;
};

/// The figures of a RunResult that a checkpoint keeps (not the times).
void save_run_result(const RunResult& r, detail::ByteWriter& out);
void load_run_result(detail::ByteReader& in, RunResult* r);

/// The most steps a run may plan (1e12: years of CPU at a microsecond a step).
inline constexpr double kMaxSteps = 1e12;

/// Steps of a run of `duration` at `dt`: round(duration / dt), at least 1 (a
/// duration that is not a whole number of steps ends at steps · dt, which
/// RunResult and summary.json's "time" report). Throws std::invalid_argument
/// unless duration and dt are finite and > 0 and duration / dt ≤ kMaxSteps
/// (the message gives both values; callers name the keys).
long planned_steps(double duration, double dt);

/// Steps the integrator for options.duration, feeding the observers. A step
/// that fails, an observer's RunStop or options.stop_signal ends the run
/// (result.failed / output_error / interrupted_by; observers' end() still
/// called); none is an exception here so that callers can flush what they
/// wrote.
RunResult run(Integrator& integrator, const RunOptions& options,
              const std::vector<Observer*>& observers);

/// run() continued from a checkpoint: the integrator resumed
/// (Integrator::resume), the observers' load_state() done, `so_far` the
/// figures saved with it. No begin(); steps from integrator.steps() to the
/// planned count.
RunResult run_resumed(Integrator& integrator, const RunOptions& options,
                      const std::vector<Observer*>& observers, const RunResult& so_far);

}  // namespace liebeam
