/// @file main.cpp
/// The liebeam command-line tool.
///
/// <pre>
///   liebeam simulate [CONFIG.toml] [--set key=value]... [--out DIR] [--json] [--quiet]
///   liebeam static [CONFIG.toml] [--set key=value]... [--out DIR] [--json] [--quiet]
///   liebeam modes [CONFIG.toml] [--count K] [--set key=value]... [--out DIR] [--json] [--quiet]
///   liebeam synth [CONFIG.toml] [--set key=value]... [--out DIR] [--json] [--quiet]
///   liebeam sweep SWEEP.toml [--out DIR] [--jobs K] [--quiet]   (sweep.hpp)
///   liebeam example [NAME] [--list]
///   liebeam keys                      (every config key: docs/config.md)
///   liebeam --version
/// </pre>
/// Exit codes: 0 success; 1 unexpected error (I/O failure while writing,
/// internal error); 2 bad input (config error, unknown option, a time step
/// above the stable estimate, an output folder that cannot be created);
/// 3 solver failure (a step did not converge: the files written so far stay
/// valid and summary.json says "failed"; `static`: no equilibrium found,
/// static.json is written with "converged": false; `modes`: no equilibrium, or an
/// unstable one; `synth`: a non-finite sample). Errors are one line on stderr,
/// starting "liebeam: error: ".

#include <malloc.h>
#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <iostream>
#include <iterator>
#include <fstream>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <glog/logging.h>  // Ceres logs through glog (libgoogle-glog-dev, with libceres-dev)

#include "liebeam/audio.hpp"
#include "liebeam/config.hpp"
#include "liebeam/excitation.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/modes.hpp"
#include "liebeam/observer.hpp"
#include "liebeam/reports.hpp"
#include "liebeam/statics.hpp"
#include "liebeam/synthesis.hpp"
#include "liebeam/version.hpp"
#include "liebeam/writers.hpp"
#include "src/cli/errors.hpp"
#include "src/cli/sweep.hpp"

namespace {

using liebeam_cli::error;
using liebeam_cli::kExitBadInput;
using liebeam_cli::kExitInternal;
using liebeam_cli::kExitOk;
using liebeam_cli::kExitSolverFailure;
using liebeam_cli::one_line;

/// Writes `text` to stdout and flushes; false (errno set) when that fails, e.g.
/// a full disk or `> /dev/full`: the caller exits 1 saying so.
bool write_stdout(const std::string& text) {
  std::cout << text;
  std::cout.flush();
  return static_cast<bool>(std::cout);
}

/// Set by SIGINT / SIGTERM during `simulate`: the run stops after its step.
volatile std::sig_atomic_t g_stop_signal = 0;
extern "C" void on_stop_signal(int signal) { g_stop_signal = signal; }

/// SIGINT and SIGTERM stop the run cleanly once (a second one, the handler
/// reset, kills as usual).
void catch_stop_signals() {
  struct sigaction action {};
  action.sa_handler = on_stop_signal;
  action.sa_flags = SA_RESETHAND;
  sigemptyset(&action.sa_mask);
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

int stdout_error() { return error(std::string("cannot write to stdout: ") + std::strerror(errno), kExitInternal); }

std::string seconds_text(double s) {
  char buf[32];
  if (s < 100)
    std::snprintf(buf, sizeof buf, "%.1f s", s);
  else if (s < 6000)
    std::snprintf(buf, sizeof buf, "%.0f min %02.0f s", std::floor(s / 60), std::fmod(s, 60));
  else
    std::snprintf(buf, sizeof buf, "%.1f h", s / 3600);
  return buf;
}

/// Progress line on stderr: rewritten in place on a terminal, one line per
/// report otherwise (logs).
struct Progress {
  bool tty = isatty(STDERR_FILENO) != 0;
  bool printed = false;

  void report(long done, long planned, double elapsed) {
    const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0;
    const double eta = rate > 0 ? static_cast<double>(planned - done) / rate : 0;
    char buf[160];
    std::snprintf(buf, sizeof buf, "liebeam: step %ld/%ld (%.0f%%), %.0f steps/s, ETA %s", done,
                  planned, 100.0 * static_cast<double>(done) / static_cast<double>(planned),
                  rate, seconds_text(eta).c_str());
    if (tty)
      std::fprintf(stderr, "\r%-78s", buf);
    else
      std::fprintf(stderr, "%s\n", buf);
    std::fflush(stderr);
    printed = true;
  }
  void finish() {
    if (tty && printed) std::fprintf(stderr, "\r%-78s\r", "");
  }
};

struct SimulateArgs {
  std::string config;
  std::vector<std::string> sets;
  std::string out;
  bool json = false;
  bool quiet = false;
  std::string resume;  ///< simulate --resume DIR
};

/// DIR/checkpoint.bin: what `simulate --resume DIR` needs to go on bit for
/// bit — the config as read (its text, source and --set overrides), the
/// stale files listed at the start, the run's figures, the integrator's
/// state and each observer's, in the order of the observer list.
constexpr const char* kCheckpointFile = "checkpoint.bin";
constexpr const char* kCheckpointMagic = "liebeam-checkpoint-1";

/// The files `simulate` writes into its folder besides the sound (and vtk/).
constexpr const char* kRunOutputs[] = {"energy.csv", "trajectory.csv", "summary.json",
                                       "trajectory.pvd", kCheckpointFile};

/// A config as read: its text, where it came from, the --set overrides.
struct ConfigText {
  std::string source, text;
  std::vector<std::string> sets;
};

struct Checkpoint {
  ConfigText config;
  std::vector<std::string> stale;
  liebeam::RunResult so_far;
  std::string integrator;
  std::vector<std::string> observers;
};

Checkpoint read_checkpoint(const std::string& dir) {
  const std::string path = (std::filesystem::path(dir) / kCheckpointFile).string();
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("cannot resume from " + dir + ": no " + kCheckpointFile +
                                   " there (a run writes it with output.checkpoint_every > 0)");
  const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  liebeam::detail::ByteReader in(bytes);
  Checkpoint c;
  std::string magic;
  try {
    in.get(&magic);
    if (magic != kCheckpointMagic) throw std::runtime_error("not a liebeam checkpoint");
    in.get(&c.config.source);
    in.get(&c.config.text);
    in.get(&c.config.sets);
    in.get(&c.stale);
    liebeam::load_run_result(in, &c.so_far);
    in.get(&c.integrator);
    in.get(&c.observers);
    if (!in.done()) throw std::runtime_error("bytes after its end");
  } catch (const std::runtime_error& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  return c;
}

/// A subcommand's config as read: the file, or the built-in example
/// `default_example` when none is given (with `default_sets` applied before
/// the user's), and the --set overrides. Throws liebeam::ConfigError.
ConfigText config_text(const SimulateArgs& args, const char* default_example,
                       const std::vector<std::string>& default_sets = {}) {
  ConfigText t;
  if (args.config.empty()) {
    t.source = std::string(default_example) + " (built-in";
    for (const std::string& s : default_sets) t.source += ", " + s;
    t.source += ")";
    t.text = liebeam::example_config(default_example);
    t.sets = default_sets;
  } else {
    t.source = args.config;
    t.text = liebeam::read_config_file(args.config);
  }
  t.sets.insert(t.sets.end(), args.sets.begin(), args.sets.end());
  return t;
}

/// Reads a subcommand's config (config_text) and applies --out. Returns
/// kExitOk, or kExitBadInput after printing the error.
int read_config(const SimulateArgs& args, const char* default_example, liebeam::ConfigUse use,
                liebeam::SimulationConfig* cfg, std::string* source,
                const std::vector<std::string>& default_sets = {}) {
  try {
    const ConfigText t = config_text(args, default_example, default_sets);
    *source = t.source;
    *cfg = liebeam::parse_config(t.text, t.source, t.sets, use);
  } catch (const liebeam::ConfigError& e) {
    return error(e.what(), kExitBadInput);
  }
  if (!args.out.empty()) cfg->output.dir = args.out;
  return kExitOk;
}

/// What to try after a step that did not converge, with the values in use.
std::string failure_hint(const liebeam::IntegratorOptions& o) {
  char buf[400];
  const bool coupled = o.scheme != liebeam::Scheme::kExplicit;
  std::snprintf(buf, sizeof buf,
                "to try: a smaller integrator.dt (now %.6g s)%s, a larger "
                "integrator.max_iterations (now %d) or integrator.tolerance (now %.3g)%s",
                o.dt, coupled ? (" or a larger integrator.max_subdivisions (now " +
                                 std::to_string(o.max_subdivisions) + ")").c_str()
                              : "",
                o.max_iterations, o.tolerance,
                o.scheme == liebeam::Scheme::kImplicit
                    ? "; the implicit scheme is unstable on a prestressed string above "
                      "2√(ρJ₂/T) (docs/schemes.md): integrator.scheme = \"energy-momentum\" "
                      "is not"
                    : "");
  return buf;
}

int simulate(const SimulateArgs& args) {
  namespace fs = std::filesystem;

  // Config: a file, the built-in default, or (--resume) the checkpoint's.
  std::optional<Checkpoint> resume;
  if (!args.resume.empty()) {
    if (!args.config.empty() || !args.sets.empty() || !args.out.empty())
      return error("--resume DIR takes the config, its --set overrides and the folder from "
                   "DIR's checkpoint (give no CONFIG, --set or --out)",
                   kExitBadInput);
    try {
      resume = read_checkpoint(args.resume);
    } catch (const std::runtime_error& e) {
      return error(e.what(), kExitBadInput);
    }
  }
  liebeam::SimulationConfig cfg;
  ConfigText config;
  try {
    config = resume ? resume->config : config_text(args, liebeam::kDefaultExample);
    cfg = liebeam::parse_config(config.text, config.source, config.sets,
                                liebeam::ConfigUse::kSimulate);
  } catch (const liebeam::ConfigError& e) {
    return error(e.what(), kExitBadInput);
  }
  const std::string& source = config.source;
  if (resume)
    cfg.output.dir = args.resume;
  else if (!args.out.empty())
    cfg.output.dir = args.out;

  // Sound ([string] + [audio]): the excitation's loads, the losses and the
  // pluck's initial shape go into the model (excitation.hpp).
  const std::string hint = liebeam::extreme_inputs_hint(cfg.extreme_inputs);
  std::unique_ptr<liebeam::NonlinearString> string;
  if (cfg.audio) {
    try {
      string = std::make_unique<liebeam::NonlinearString>(liebeam::make_nonlinear_string(cfg));
    } catch (const std::exception& e) {
      return error(source + ": " + e.what() + hint, kExitBadInput);
    }
    cfg.model = string->model;
    cfg.initial = string->initial;
  }

  // The sound file must not be one of the run's other outputs.
  if (cfg.audio) {
    const std::string name = std::filesystem::path(cfg.audio->file).lexically_normal().string();
    for (const char* other : kRunOutputs)
      if (name == other)
        return error(source + ": audio.file = \"" + cfg.audio->file + "\" is the run's " + other +
                         " (name the sound something else)",
                     kExitBadInput);
  }

  // The model, checked once more by the integrator (stable time step).
  std::unique_ptr<liebeam::Integrator> integrator;
  try {
    integrator = liebeam::make_integrator(cfg.model, cfg.initial, cfg.integrator);
  } catch (const std::invalid_argument& e) {
    return error(source + ": " + e.what() + hint, kExitBadInput);
  }
  // The step count, before any file is written ([audio] sets dt and duration).
  long planned = 0;
  try {
    planned = liebeam::planned_steps(cfg.duration, cfg.integrator.dt);
  } catch (const std::invalid_argument& e) {
    return error(source + ": " +
                     (cfg.audio ? "audio.duration and audio.sample_rate · audio.oversampling: "
                                : "integrator.duration and integrator.dt: ") +
                     e.what(),
                 kExitBadInput);
  }

  // Output folder and files.
  const fs::path dir(cfg.output.dir);
  try {
    liebeam::ensure_output_dir(cfg.output.dir);
  } catch (const std::runtime_error& e) {
    return error(e.what(), kExitBadInput);
  }
  // An earlier run's VTK series is replaced, not mixed with this one's, and
  // its checkpoint is not this run's to resume; other files this run does
  // not write are listed in summary.json ("stale_files").
  if (!resume) {
    std::error_code ec;
    fs::remove(dir / "trajectory.pvd", ec);
    fs::remove(dir / kCheckpointFile, ec);
    for (fs::directory_iterator it(dir / "vtk", ec), end; !ec && it != end; it.increment(ec)) {
      const std::string name = it->path().filename().string();
      if (name.rfind("step-", 0) == 0 && it->path().extension() == ".vtp") {
        std::error_code rm;
        fs::remove(it->path(), rm);
      }
    }
  }
  std::vector<std::string> outputs(std::begin(kRunOutputs), std::end(kRunOutputs));
  if (cfg.audio) outputs.push_back(fs::path(cfg.audio->file).lexically_normal().string());
  const std::vector<std::string> stale =
      resume ? resume->stale : liebeam::other_files(cfg.output.dir, outputs);
  std::unique_ptr<liebeam::EnergyCsvWriter> energy;
  std::unique_ptr<liebeam::TrajectoryCsvWriter> trajectory;
  try {
    energy = std::make_unique<liebeam::EnergyCsvWriter>((dir / "energy.csv").string(),
                                                        cfg.output.every, resume.has_value());
    trajectory = std::make_unique<liebeam::TrajectoryCsvWriter>(
        (dir / "trajectory.csv").string(), cfg.output.every, resume.has_value());
  } catch (const std::runtime_error& e) {
    return error(e.what(), kExitBadInput);
  }
  std::unique_ptr<liebeam::VtkWriter> vtk;
  if (cfg.output.vtk) {
    try {
      vtk = std::make_unique<liebeam::VtkWriter>(cfg.output.dir, cfg.output.every);
    } catch (const std::runtime_error& e) {
      return error(e.what(), kExitBadInput);
    }
  }
  liebeam::EnergyMonitor monitor;
  liebeam::SummaryJsonWriter summary((dir / "summary.json").string(), monitor, cfg.duration);
  std::vector<liebeam::Observer*> observers{&monitor, energy.get(), trajectory.get()};
  if (vtk) observers.push_back(vtk.get());
  std::unique_ptr<liebeam::StringDriver> driver;
  std::unique_ptr<liebeam::AudioRecorder> recorder;
  double wav_scale = 0;
  std::string wav_problem;
  const fs::path wav_path = cfg.audio ? dir / cfg.audio->file : fs::path();
  if (string) {
    try {
      driver = std::make_unique<liebeam::StringDriver>(*integrator, *string);
    } catch (const std::exception& e) {  // unreadable force file
      return error(source + ": " + e.what(), kExitBadInput);
    }
    recorder = std::make_unique<liebeam::AudioRecorder>(*string, *cfg.audio);
    try {
      recorder->stream_to(wav_path.string());
    } catch (const std::runtime_error& e) {
      return error(e.what(), kExitBadInput);
    }
    observers.insert(observers.begin(), driver.get());
    observers.push_back(recorder.get());
    summary.add_section("audio", [&](liebeam::JsonWriter& w, const liebeam::RunResult& r) {
      std::optional<double> scale;
      try {
        wav_scale = liebeam::wav_scale(recorder->channels(), *cfg.audio);
        scale = wav_scale;
      } catch (const std::exception& e) {
        wav_problem = e.what();
      }
      liebeam::write_audio_report(w, *string, *cfg.audio, *driver, *recorder, scale, r.wall_seconds);
    });
  }
  summary.add_section("stale_files", [&stale](liebeam::JsonWriter& w, const liebeam::RunResult&) {
    w.begin_array();
    for (const std::string& f : stale) w.value(f);
    w.end_array();
  });
  observers.push_back(&summary);

  Progress progress;
  liebeam::RunOptions options;
  options.duration = cfg.duration;
  options.stop_signal = &g_stop_signal;
  options.checkpoint_every = cfg.output.checkpoint_every;
  const std::string checkpoint_path = (dir / kCheckpointFile).string();
  options.checkpoint = [&](liebeam::Integrator& in, const liebeam::RunResult& so_far) {
    liebeam::detail::ByteWriter w;
    w.put(std::string(kCheckpointMagic));
    w.put(config.source);
    w.put(config.text);
    w.put(config.sets);
    w.put(stale);
    liebeam::save_run_result(so_far, w);
    w.put(in.checkpoint());
    std::vector<std::string> states;
    for (const liebeam::Observer* o : observers) {
      liebeam::detail::ByteWriter ow;
      o->save_state(ow);
      states.push_back(ow.bytes());
    }
    w.put(states);
    try {
      liebeam::write_text_file_atomically(checkpoint_path, w.bytes(), /*durable=*/true);
    } catch (const std::runtime_error& e) {
      throw liebeam::RunStop(liebeam::RunStop::Cause::kOutput, e.what());
    }
  };
  catch_stop_signals();
  if (!args.quiet)
    options.progress = [&progress](long done, long planned, double elapsed) {
      progress.report(done, planned, elapsed);
    };
  liebeam::RunResult result;
  if (resume) {
    try {
      integrator->resume(resume->integrator);
      if (resume->observers.size() != observers.size())
        throw std::runtime_error("the checkpoint has " + std::to_string(resume->observers.size()) +
                                 " observers' states, this run " + std::to_string(observers.size()));
      for (std::size_t i = 0; i < observers.size(); ++i) {
        liebeam::detail::ByteReader in(resume->observers[i]);
        observers[i]->load_state(in);
        if (!in.done()) throw std::runtime_error("an observer's state is longer than it reads");
      }
    } catch (const std::runtime_error& e) {
      return error(checkpoint_path + ": cannot resume: " + e.what(), kExitBadInput);
    }
    result = liebeam::run_resumed(*integrator, options, observers, resume->so_far);
  } else {
    result = liebeam::run(*integrator, options, observers);
  }
  progress.finish();
  // A failed write stopped the run: nothing more is written.
  if (!result.output_error.empty())
    return error(result.output_error + "; the run stopped at step " + std::to_string(result.steps),
                 kExitInternal);
  // The WAV (also after a failed or interrupted run: the sound up to it).
  if (recorder) {
    if (!wav_problem.empty()) return error(wav_path.string() + ": " + wav_problem, kExitInternal);
    try {
      liebeam::write_wav_atomically(wav_path.string(), recorder->channels(),
                                    cfg.audio->sample_rate, cfg.audio->format, wav_scale);
    } catch (const std::exception& e) {
      return error(e.what(), kExitInternal);
    }
  }

  if (args.json) {
    if (!write_stdout(summary.json())) return stdout_error();
  }
  for (const std::string* e : {&energy->error(), &trajectory->error(), &summary.error()})
    if (!e->empty()) return error(*e, kExitInternal);
  if (vtk && !vtk->ok()) return error(vtk->error(), kExitInternal);

  if (result.interrupted_by)
    return error(std::string("interrupted by ") +
                     (result.interrupted_by == SIGINT ? "SIGINT" : "SIGTERM") + " at step " +
                     std::to_string(result.steps) + " (t = " + liebeam_cli::number(integrator->time()) +
                     " s); the files in " + cfg.output.dir + " are valid up to it",
                 128 + result.interrupted_by);
  if (result.failed && result.non_finite)
    return error("non-finite result: " + result.failure + hint + "; the files in " +
                     cfg.output.dir + " are valid up to step " + std::to_string(result.steps),
                 kExitSolverFailure);
  if (result.failed)
    return error("solver failure: " + result.failure + hint + "; the files in " + cfg.output.dir +
                     " are valid up to step " + std::to_string(result.steps) + "; " +
                     failure_hint(cfg.integrator),
                 kExitSolverFailure);

  if (!args.quiet) {
    const double rate =
        result.wall_seconds > 0 ? static_cast<double>(result.steps) / result.wall_seconds : 0;
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "liebeam: %ld steps (t = %.6g) in %.3g s (%.0f steps/s); energy max rel "
                  "error %.3g; momentum change linear %.3g, angular %.3g; solver %.3g "
                  "iterations/step, %.3g s/step; output in %s",
                  result.steps, integrator->time(), result.wall_seconds, rate,
                  monitor.max_rel_error(), monitor.linear_max_abs_change(),
                  monitor.angular_max_abs_change(), result.iterations_per_step(),
                  result.solve_seconds_per_step(), cfg.output.dir.c_str());
    std::cerr << buf << std::endl;
    const double end = static_cast<double>(planned) * cfg.integrator.dt;
    if (!result.failed && std::abs(end - cfg.duration) > 1e-9 * cfg.duration)
      std::fprintf(stderr,
                   "liebeam: note: %s = %.6g s is not a whole number of steps of %.6g s: the run "
                   "took %ld steps and ends at t = %.6g s\n",
                   cfg.audio ? "audio.duration" : "integrator.duration", cfg.duration,
                   cfg.integrator.dt, planned, end);
    if (recorder) {
      const double seconds =
          double(recorder->channels().empty() ? 0 : recorder->channels()[0].size()) /
          cfg.audio->sample_rate;
      std::snprintf(buf, sizeof buf, "liebeam: sound %s: %.3g s at %d Hz, real-time factor %.3g",
                    wav_path.string().c_str(), seconds, cfg.audio->sample_rate,
                    result.wall_seconds > 0 ? seconds / result.wall_seconds : 0.0);
      std::cerr << buf << std::endl;
    }
  }
  return kExitOk;
}

/// The built-in default of `liebeam static` with no config.
constexpr const char* kDefaultStaticExample = "roll-up";

/// liebeam static: solve_static on the config's model with its [static]
/// options; writes DIR/static.json (also when not converged).
int static_equilibrium(const SimulateArgs& args) {
  namespace fs = std::filesystem;
  liebeam::SimulationConfig cfg;
  std::string source;
  if (const int rc = read_config(args, kDefaultStaticExample, liebeam::ConfigUse::kStatic, &cfg, &source))
    return rc;
  const std::string hint = liebeam::extreme_inputs_hint(cfg.extreme_inputs);

  const auto start = std::chrono::steady_clock::now();
  liebeam::StaticResult result;
  try {
    result = liebeam::solve_static(cfg.model, cfg.statics, cfg.initial.poses);
  } catch (const std::invalid_argument& e) {
    return error(source + ": " + e.what() + hint, kExitBadInput);
  }
  const double wall =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  const fs::path dir(cfg.output.dir);
  try {
    liebeam::ensure_output_dir(cfg.output.dir);
  } catch (const std::runtime_error& e) {
    return error(e.what(), kExitBadInput);
  }
  const std::string json = liebeam::static_json(cfg.model, cfg.statics, result, wall);
  try {
    liebeam::write_text_file((dir / "static.json").string(), json);
  } catch (const std::runtime_error& e) {
    return error(e.what(), kExitInternal);
  }
  if (args.json) {
    if (!write_stdout(json)) return stdout_error();
  }
  if (!result.converged)
    return error("no static equilibrium: " + result.message + hint + "; " + cfg.output.dir +
                     "/static.json has \"converged\": false",
                 kExitSolverFailure);
  if (result.stability == "unstable")  // shown also with --quiet: the result needs a look
    std::cerr << "liebeam: warning: " << one_line(result.message) << std::endl;
  if (!args.quiet) {
    const int tip = cfg.model.start == liebeam::Support::kFree &&
                            cfg.model.end != liebeam::Support::kFree
                        ? 0
                        : cfg.model.elements();
    const liebeam::Vector3 r = result.poses[tip].r;
    char buf[320];
    std::snprintf(buf, sizeof buf,
                  "liebeam: static equilibrium (%s) in %zu load steps (%d halved), max "
                  "relative residual %.3g, %s, %.3g s; tip (%.10g, %.10g, %.10g); output in %s",
                  liebeam::to_string(cfg.statics.map),
                  result.load_factors.size(), result.rejected_steps, result.max_residual,
                  result.stability.c_str(), wall,
                  r.x(), r.y(), r.z(), cfg.output.dir.c_str());
    std::cerr << buf << std::endl;
  }
  return kExitOk;
}

/// The built-in default of `liebeam modes` with no config.
constexpr const char* kDefaultModesExample = "steel-string";

/// liebeam modes: static equilibrium from the initial poses ([string]: eq. 19
/// exactly), then the linearised modes (modes.hpp) with the discrete strain
/// of integrator.map; writes DIR/modes.json.
int modes(const SimulateArgs& args, int count) {
  namespace fs = std::filesystem;
  liebeam::SimulationConfig cfg;
  std::string source;
  if (const int rc = read_config(args, kDefaultModesExample, liebeam::ConfigUse::kStatic, &cfg, &source))
    return rc;
  const std::string hint = liebeam::extreme_inputs_hint(cfg.extreme_inputs);
  const liebeam::RetractionKind map = cfg.integrator.map;
  liebeam::ModesResult result;
  try {
    result = liebeam::config_modes(cfg, count);
  } catch (const liebeam::ModesFailure& e) {
    return error(e.what() + hint, kExitSolverFailure);
  } catch (const std::invalid_argument& e) {
    return error(source + ": " + e.what() + hint, kExitBadInput);
  }
  std::optional<liebeam::StringClosedForms> cf;
  if (cfg.string)
    cf = liebeam::StringClosedForms{cfg.model.properties, cfg.string->stretch,
                                    cfg.string->reference_length};
  const std::string json =
      liebeam::modes_json(cfg.model, map, result, cfg.string ? &*cfg.string : nullptr);
  const fs::path dir(cfg.output.dir);
  try {
    liebeam::ensure_output_dir(cfg.output.dir);
  } catch (const std::runtime_error& e) {
    return error(e.what(), kExitBadInput);
  }
  try {
    liebeam::write_text_file((dir / "modes.json").string(), json);
  } catch (const std::runtime_error& e) {
    return error(e.what(), kExitInternal);
  }
  if (args.json) {
    if (!write_stdout(json)) return stdout_error();
  }
  if (!args.quiet) {
    std::fprintf(stderr, "  #  frequency [Hz]  kind        plane   n%s\n",
                 cf ? "  closed form [Hz]  rel. error" : "");
    for (std::size_t i = 0; i < result.modes.size(); ++i) {
      const liebeam::Mode& m = result.modes[i];
      std::fprintf(stderr, "%3zu  %14.6f  %-10s  %-5s %3d", i + 1, m.frequency_hz, to_string(m.kind),
                   m.plane ? ("e" + std::to_string(m.plane)).c_str() : "-", m.n);
      if (cf) {
        const double c = cf->frequency_hz(m.kind, m.n, m.plane == 0 ? 2 : m.plane);
        std::fprintf(stderr, "  %16.6f  %10.2e", c, m.frequency_hz / c - 1);
      }
      std::fprintf(stderr, "\n");
    }
    std::fprintf(stderr,
                 "liebeam: %zu modes (%d dofs, %d rigid, %s) in %.3g s; output in %s\n",
                 result.modes.size(), result.dofs, result.rigid_modes, liebeam::to_string(map),
                 result.seconds, cfg.output.dir.c_str());
  }
  return kExitOk;
}

/// The built-in default of `liebeam synth` with no config: piano-c4 on a
/// finer mesh than its nonlinear run affords (its partials are the discrete
/// string's: at 25 elements only the lowest two are within 1 %, at 200 the
/// lowest ten within 0.2 %; the modes take well under a second).
constexpr const char* kDefaultSynthExample = "piano-c4";
const std::vector<std::string> kDefaultSynthSets = {"string.elements=200"};

/// liebeam synth: modal synthesis (synthesis.hpp) of the [string] config's
/// linearised string with its [excitation], [losses] and [audio]; writes
/// DIR/<audio.file> and DIR/synth.json. [integrator] is only validated
/// (its map is the discrete strain of the modes).
int synth(const SimulateArgs& args) {
  namespace fs = std::filesystem;
  liebeam::SimulationConfig cfg;
  std::string source;
  if (const int rc = read_config(args, kDefaultSynthExample, liebeam::ConfigUse::kSynth, &cfg,
                                 &source, kDefaultSynthSets))
    return rc;
  const std::string hint = liebeam::extreme_inputs_hint(cfg.extreme_inputs);
  const liebeam::AudioOptions& audio = *cfg.audio;
  const liebeam::Excitation& excitation = *cfg.excitation;
  if (std::filesystem::path(audio.file).lexically_normal() == "synth.json")
    return error(source + ": audio.file = \"synth.json\" is the run's synth.json (name the sound something else)",
                 kExitBadInput);
  liebeam::ModalBasis basis;
  std::unique_ptr<liebeam::ModalSynthesizer> synthesizer;
  try {
    basis = liebeam::modal_basis(cfg);
    synthesizer = std::make_unique<liebeam::ModalSynthesizer>(basis, excitation, audio);
  } catch (const std::invalid_argument& e) {
    return error(source + ": " + e.what() + hint, kExitBadInput);
  } catch (const std::runtime_error& e) {  // force file, unstable equilibrium
    return error(source + ": " + e.what() + hint, kExitBadInput);
  }
  const fs::path dir(cfg.output.dir);
  try {
    liebeam::ensure_output_dir(cfg.output.dir);
  } catch (const std::runtime_error& e) {
    return error(e.what(), kExitBadInput);
  }

  const liebeam::SynthesisResult r = synthesizer->run();
  for (const auto& c : r.channels)
    for (double x : c)
      if (!std::isfinite(x))
        return error("synthesis produced a non-finite sample" + hint,
                     kExitSolverFailure);
  double scale = 1;
  try {
    scale = liebeam::wav_scale(r.channels, audio);
  } catch (const std::runtime_error& e) {  // a 24-bit file that would clip
    return error(source + ": " + e.what(), kExitBadInput);
  }
  const double peak = liebeam::peak_of(r.channels);
  const int m = basis.size();
  const std::string json = liebeam::synth_json(basis, r, excitation, cfg.losses, audio,
                                               cfg.model.elements(), cfg.integrator.map, scale);
  try {
    liebeam::write_wav((dir / audio.file).string(), r.channels, audio.sample_rate, audio.format, scale);
    liebeam::write_text_file((dir / "synth.json").string(), json);
  } catch (const std::runtime_error& e) {
    return error(e.what(), kExitInternal);
  }
  if (args.json) {
    if (!write_stdout(json)) return stdout_error();
  }
  if (!args.quiet) {
    char buf[400];
    std::snprintf(buf, sizeof buf,
                  "liebeam: %d modes (%.6g to %.6g Hz, %d below Nyquist), %s, %ld samples "
                  "x %zu channel(s) at %d Hz (x%d internal) in %.3g s (%.3g x real time, setup "
                  "%.3g s); peak %.6g %s; output in %s",
                  m, basis.omega.front() / (2 * std::numbers::pi), basis.omega.back() / (2 * std::numbers::pi),
                  basis.available, liebeam::to_string(excitation.type), audio.samples(),
                  r.channels.size(), audio.sample_rate, audio.oversampling, r.wall_seconds,
                  r.real_time_factor, basis.setup_seconds, peak, liebeam::to_string(audio.quantity),
                  (dir / audio.file).string().c_str());
    std::cerr << buf << std::endl;
    if (basis.order == 2) {
      const liebeam::SecondOrderModes& s2 = basis.second;
      const long axial = std::count(s2.kind.begin(), s2.kind.end(), liebeam::ModeKind::kAxial);
      std::fprintf(stderr,
                   "liebeam: order 2: %d modes (%ld axial, %ld torsional) driven by %d pairs, %ld "
                   "source terms per internal step (setup %.3g s)\n",
                   s2.size(), axial, s2.size() - axial, s2.pairs, s2.source_terms(), s2.setup_seconds);
      const double top = 2 * basis.omega.back() / (2 * std::numbers::pi);
      const double internal_nyquist = 0.5 * audio.sample_rate * audio.oversampling;
      if (top > internal_nyquist)
        std::fprintf(stderr,
                     "liebeam: note: the order-2 source holds sum tones up to %.6g Hz, above the "
                     "internal Nyquist frequency %.6g Hz, where they alias; raise audio.oversampling "
                     "to %d\n",
                     top, internal_nyquist,
                     static_cast<int>(std::ceil(top / (0.5 * audio.sample_rate))));
    } else if (audio.quantity == liebeam::AudioOptions::Quantity::kAxialBridgeForce) {
      std::fprintf(stderr,
                   "liebeam: note: the axial bridge force is zero at order 1 (the straight "
                   "string's transverse modes exert no first-order axial force); set synth.order = 2\n");
    }
    if (basis.max_frequency_error() > 1e-2) {
      int within = 0;  // modes within 1 % of the continuum, lowest first
      while (within < m && std::abs(basis.omega[within] / basis.continuum_omega[within] - 1) <= 1e-2) ++within;
      std::fprintf(stderr,
                   "liebeam: note: with %d elements the highest partials are off their continuum "
                   "frequency by up to %.1f %% (the lowest %d within 1 %%); more string.elements "
                   "refine them\n",
                   cfg.model.elements(), 100 * basis.max_frequency_error(), within);
    }
  }
  return kExitOk;
}

int example(const std::string& name, bool list) {
  if (list || name.empty()) {
    std::string names;
    for (const std::string& n : liebeam::example_names()) names += n + "\n";
    return write_stdout(names) ? kExitOk : stdout_error();
  }
  std::string text;
  try {
    text = liebeam::example_config(name);
  } catch (const liebeam::ConfigError& e) {
    return error(e.what(), kExitBadInput);
  }
  return write_stdout(text) ? kExitOk : stdout_error();
}

/// The arguments every config-reading subcommand takes: CONFIG, --set,
/// --out, --json (printing `json_file`) and --quiet (silencing `quiet_what`).
void add_config_options(CLI::App* cmd, SimulateArgs* args, const std::string& json_file,
                        const std::string& quiet_what) {
  cmd->add_option("config", args->config, "TOML config file");
  cmd->add_option("--set", args->sets,
                  "Override a config key: key.path=value (a TOML value; bare words are "
                  "strings). Repeatable.")
      ->allow_extra_args(false)
      ->type_name("KEY=VALUE");
  cmd->add_option("--out", args->out, "Output directory (overrides output.dir)")
      ->type_name("DIR");
  cmd->add_flag("--json", args->json, "Print " + json_file + " to stdout");
  cmd->add_flag("--quiet,-q", args->quiet, "No " + quiet_what + " on stderr");
}

int run_cli(int argc, char** argv) {
  CLI::App app{"liebeam: geometrically exact beams and strings on SE(3)", "liebeam"};
  app.set_version_flag("--version", std::string("liebeam ") + LIEBEAM_VERSION_STRING);
  app.footer(
      "Exit codes: 0 success, 2 bad input (config, option, time step), 3 solver failure\n"
      "(simulate: a step did not converge; static: no equilibrium found;\n"
      "modes: no equilibrium, an unstable one or a linearisation that overflows;\n"
      "synth: a non-finite sample; sweep: some case failed, the table is complete),\n"
      "1 I/O or internal error. Built-in configs: liebeam example --list");

  SimulateArgs sim_args;
  CLI::App* sim = app.add_subcommand("simulate", "Run a simulation (no CONFIG: the built-in " +
                                                     std::string(liebeam::kDefaultExample) +
                                                     " example)");
  add_config_options(sim, &sim_args, "summary.json", "progress and no end report");
  sim->add_option("--resume", sim_args.resume,
                  "Continue the run in DIR from its checkpoint.bin ([output] checkpoint_every): "
                  "the files end as an uninterrupted run's")
      ->type_name("DIR");

  SimulateArgs static_args;
  CLI::App* stat = app.add_subcommand(
      "static", "Solve the static equilibrium under the config's loads, [static] options (no "
                "CONFIG: the built-in " + std::string(kDefaultStaticExample) + " example)");
  add_config_options(stat, &static_args, "static.json", "end report");

  SimulateArgs modes_args;
  int modes_count = 20;
  CLI::App* mod = app.add_subcommand(
      "modes", "Linearised modes about the static equilibrium (no CONFIG: the built-in " +
                   std::string(kDefaultModesExample) + " example)");
  add_config_options(mod, &modes_args, "modes.json", "table and no end report");
  mod->add_option("--count", modes_count, "Number of modes (lowest first; 0: all)")
      ->check(CLI::NonNegativeNumber)
      ->type_name("K");
  SimulateArgs synth_args;
  CLI::App* syn = app.add_subcommand(
      "synth", "Modal synthesis of a [string] config's excitation to a WAV file (no CONFIG: the "
               "built-in " + std::string(kDefaultSynthExample) + " example at string.elements=200)");
  add_config_options(syn, &synth_args, "synth.json", "end report");
  CLI::App* keys = app.add_subcommand(
      "keys", "Print every configuration key with its type, default and range (Markdown: "
              "docs/config.md)");
  liebeam_cli::SweepArgs sweep_args;
  CLI::App* swp = app.add_subcommand(
      "sweep", "Run every case of a parameter sweep (a base config and parameter lists; "
               "src/cli/sweep.hpp) into DIR/case-NNN, with the table DIR/sweep.csv and sweep.json");
  swp->add_option("sweep", sweep_args.file, "Sweep file (TOML with a [sweep] table)")
      ->required()
      ->type_name("SWEEP.toml");
  swp->add_option("--out", sweep_args.out, "Output folder (default: the sweep file's path without .toml)")
      ->type_name("DIR");
  swp->add_option("--jobs,-j", sweep_args.jobs, "Cases run at once (default 0: every core)")
      ->type_name("K");
  swp->add_flag("--quiet,-q", sweep_args.quiet, "No progress on stderr");
  std::string example_name;
  bool list = false;
  CLI::App* ex = app.add_subcommand("example", "Print a built-in config (runnable as printed)");
  ex->add_option("name", example_name, "Example name (see --list)");
  ex->add_flag("--list", list, "List the example names");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help, --version
    return error(std::string(e.what()) + " (run 'liebeam --help')", kExitBadInput);
  }
  if (sim->parsed()) return simulate(sim_args);
  if (stat->parsed()) return static_equilibrium(static_args);
  if (mod->parsed()) return modes(modes_args, modes_count);
  if (syn->parsed()) return synth(synth_args);
  if (ex->parsed()) return example(example_name, list);
  if (swp->parsed()) {
    std::error_code ec;
    const std::string self = std::filesystem::read_symlink("/proc/self/exe", ec).string();
    if (ec) return error("sweep: cannot find this executable (/proc/self/exe): " + ec.message(), kExitInternal);
    return liebeam_cli::run_sweep(sweep_args, self);
  }
  if (keys->parsed()) {
    return write_stdout(liebeam::config_reference()) ? kExitOk : stdout_error();
  }
  return error("a command is required: simulate, static, modes, synth, sweep, example or keys (run 'liebeam --help')",
               kExitBadInput);
}

}  // namespace

int main(int argc, char** argv) {
  // The Ceres reference solver (integrator.solver = "ceres") allocates and
  // frees its work arrays in every solve; without this glibc hands them back
  // to the system (mmap, trim) each time. Process-wide, so here in the
  // tool's main and not in the library; the native solver does not allocate
  // in a step and is unaffected.
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  // The tool's errors are its own one line: Ceres's glog messages (the
  // reference solver's "Terminating: Residual and Jacobian evaluation
  // failed", glog's "Logging before InitGoogleLogging()") stay off the
  // terminal, and glog writes no log files.
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = google::GLOG_FATAL;
  google::InitGoogleLogging(argc > 0 ? argv[0] : "liebeam");
  try {
    return run_cli(argc, argv);
  } catch (const liebeam::ConfigError& e) {
    return error(e.what(), kExitBadInput);
  } catch (const std::invalid_argument& e) {
    return error(e.what(), kExitBadInput);
  } catch (const std::exception& e) {
    return error(std::string("internal error: ") + e.what(), kExitInternal);
  } catch (...) {
    return error("internal error (unknown exception)", kExitInternal);
  }
}
