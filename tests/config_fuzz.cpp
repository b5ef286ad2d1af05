/// @file config_fuzz.cpp
/// A mutation fuzzer of liebeam's input path, in-process: each case takes a
/// built-in example, applies one to three mutations (drop or duplicate a
/// line; a number scaled by 0.5 … 2; a value of the wrong type, an extreme
/// number, NaN or ±inf; an array
/// one element short or long; an unknown table; non-UTF-8 bytes; truncation;
/// deep nesting; a long key or string; a `--set` override of any key of the
/// reference, at or past its bounds or of another type), reads it as the
/// subcommand of the case would — `simulate` (seven cases in ten), `static`,
/// `modes`, `synth` — and does its work: three steps (the string's driver
/// and the energy monitor observing), the equilibrium, the modes, the sound.
///
/// Every case must end as the CLI promises: accepted and run (exit 0), a
/// ConfigError or std::invalid_argument (exit 2), a std::runtime_error from
/// a set-up stage where the CLI reports one as bad input (exit 2: the
/// string's set-up, the modal basis), a failed step, an equilibrium not
/// found or a non-finite result (exit 3). Anything else — another exception
/// (a std::runtime_error from a run or from any other stage included: the
/// CLI calls it an internal error), a crash,
/// a case that takes more than 20 s — is a failure, printed with the case's
/// number; `liebeam_config_fuzz --case K` replays that case alone and writes
/// its text to fuzz-case-K.toml.
///
///   liebeam_config_fuzz [--cases N] [--seed S] [--case K] [--verbose]
///
/// The examples are taken on coarse meshes (coarse()); the same seed gives
/// the same cases (std::mt19937_64 seeded per case).

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <cstring>
#include <exception>
#include <fstream>
#include <memory>
#include <random>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <glog/logging.h>  // Ceres logs through glog: silenced, as in the CLI

#include "liebeam/config.hpp"
#include "liebeam/excitation.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/modes.hpp"
#include "liebeam/observer.hpp"
#include "liebeam/statics.hpp"
#include "liebeam/synthesis.hpp"

namespace {

using Rng = std::mt19937_64;

/// Elements of the examples in the fuzzer (coarse()).
constexpr int kFuzzElements = 12;

/// The case being run, for the crash and hang handlers (preformatted: they
/// may only write(2)).
char g_current[256] = "";

extern "C" void on_fatal(int signal) {
  const char* what = signal == SIGALRM ? "HANG (over 20 s)" : "CRASH";
  (void)!::write(2, "\nconfig_fuzz: ", 14);
  (void)!::write(2, what, std::strlen(what));
  (void)!::write(2, " in ", 4);
  (void)!::write(2, g_current, std::strlen(g_current));
  (void)!::write(2, "\n", 1);
  std::_Exit(1);
}

std::size_t pick(Rng& rng, std::size_t n) { return std::uniform_int_distribution<std::size_t>(0, n - 1)(rng); }

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t end = text.find('\n', start);
    if (end == std::string::npos) {
      if (start < text.size()) out.push_back(text.substr(start));
      break;
    }
    out.push_back(text.substr(start, end - start));
    start = end + 1;
  }
  return out;
}

std::string join(const std::vector<std::string>& lines) {
  std::string out;
  for (const std::string& l : lines) out += l + "\n";
  return out;
}

/// Indices of the lines "key = value" (not comments, not tables).
std::vector<std::size_t> assignments(const std::vector<std::string>& lines) {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string& l = lines[i];
    const std::size_t eq = l.find('=');
    if (!l.empty() && l[0] != '#' && l[0] != '[' && eq != std::string::npos) out.push_back(i);
  }
  return out;
}

const char* const kValues[] = {
    "0", "-1", "-0.0", "1e300", "-1e300", "1e-300", "1e308", "nan", "inf", "-inf", "1e7",
    "2147483648", "9223372036854775807", "1e16", "1e-16", "0.5", "\"text\"", "true", "[]",
    "[1, 2]", "[1, 2, 3]", "[[1, 2, 3]]", "{ a = 1 }", "\"\"", "1979-05-27", "\"explicit\"",
    "\"energy-momentum\"", "\"implicit\"", "\"exp\"", "\"cayley\"", "100000", "3", "1e-9"};

/// One mutation of `text`; appends its description to `log`.
std::string mutate(const std::string& text, Rng& rng, std::string* log) {
  std::vector<std::string> lines = lines_of(text);
  const std::vector<std::size_t> assigned = assignments(lines);
  auto value_line = [&]() -> std::string* {
    return assigned.empty() ? nullptr : &lines[assigned[pick(rng, assigned.size())]];
  };
  switch (pick(rng, 14)) {
    case 12:
    case 13: {  // a number scaled by 0.5 … 2 (a config that should mostly run)
      if (std::string* l = value_line()) {
        const std::size_t eq = l->find('=');
        char* end = nullptr;
        const double x = std::strtod(l->c_str() + eq + 1, &end);
        if (end != l->c_str() + eq + 1 && std::isfinite(x)) {
          const double f = std::exp2(std::uniform_real_distribution<double>(-1, 1)(rng));
          char buf[40];
          std::snprintf(buf, sizeof buf, "%.17g", x * f);
          *l = l->substr(0, eq + 1) + " " + buf;
          *log += " scale " + *l + ";";
        }
      }
      return join(lines);
    }
    case 0:  // drop a line
      if (!lines.empty()) {
        const std::size_t i = pick(rng, lines.size());
        *log += " drop line " + std::to_string(i + 1) + ";";
        lines.erase(lines.begin() + static_cast<std::ptrdiff_t>(i));
      }
      return join(lines);
    case 1:  // duplicate a line
      if (!lines.empty()) {
        const std::size_t i = pick(rng, lines.size());
        *log += " duplicate line " + std::to_string(i + 1) + ";";
        lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(i), lines[i]);
      }
      return join(lines);
    case 2:
    case 3:
    case 4: {  // a value replaced: wrong type, extreme number, NaN, inf
      if (std::string* l = value_line()) {
        const std::string v = kValues[pick(rng, std::size(kValues))];
        *l = l->substr(0, l->find('=') + 1) + " " + v;
        *log += " set " + *l + ";";
      }
      return join(lines);
    }
    case 5: {  // an array one element short or long
      if (std::string* l = value_line()) {
        const std::size_t open = l->find('['), close = l->rfind(']');
        if (open != std::string::npos && close != std::string::npos && open < close) {
          std::string inner = l->substr(open + 1, close - open - 1);
          const std::size_t comma = inner.rfind(',');
          if (pick(rng, 2) == 0 && comma != std::string::npos)
            inner = inner.substr(0, comma);
          else
            inner += ", 0.5";
          *l = l->substr(0, open + 1) + inner + l->substr(close);
          *log += " array " + *l + ";";
        }
      }
      return join(lines);
    }
    case 6: {  // an unknown table or key
      const std::size_t i = pick(rng, lines.size() + 1);
      const char* what = pick(rng, 2) ? "[no_such_table]\nx = 1" : "no_such_key = 1";
      *log += what[0] == '[' ? " insert [no_such_table];" : " insert no_such_key = 1;";
      lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(i), what);
      return join(lines);
    }
    case 7: {  // non-UTF-8 bytes
      std::string out = text;
      const char* bytes[] = {"\xff", "\xc3\x28", "\xe2\x82", "\xf0\x28\x8c\xbc"};
      const std::size_t k = pick(rng, 5);
      const std::size_t at = pick(rng, out.size() + 1);
      if (k == 4)
        out.insert(at, 1, '\0');
      else
        out.insert(at, bytes[k]);
      *log += " bytes at " + std::to_string(at) + ";";
      return out;
    }
    case 8: {  // truncation
      const std::size_t at = pick(rng, text.size() + 1);
      *log += " truncate at " + std::to_string(at) + ";";
      return text.substr(0, at);
    }
    case 9: {  // deep nesting: a dotted key, an inline table or array
      // Mostly near the 64-level limit; one in 20 as deep as the stack
      // overflow that toml++'s recursive parser once had (100 000).
      const std::size_t depth = pick(rng, 20) == 0 ? 100000 : 1 + pick(rng, 200);
      std::string deep;
      switch (pick(rng, 3)) {
        case 0:
          for (std::size_t k = 0; k < depth; ++k) deep += "a.";
          deep += "b = 1";
          break;
        case 1:
          deep = "x = ";
          for (std::size_t k = 0; k < depth; ++k) deep += "{ a = ";
          deep += "1";
          for (std::size_t k = 0; k < depth; ++k) deep += " }";
          break;
        default:
          deep = "x = " + std::string(depth, '[') + "1" + std::string(depth, ']');
      }
      *log += " nesting " + std::to_string(depth) + ";";
      lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(pick(rng, lines.size() + 1)), deep);
      return join(lines);
    }
    case 10: {  // a long key
      const std::size_t n = 1000 + pick(rng, 100000);
      *log += " long key " + std::to_string(n) + ";";
      lines.insert(lines.begin() + static_cast<std::ptrdiff_t>(pick(rng, lines.size() + 1)),
                   std::string(n, 'k') + " = 1");
      return join(lines);
    }
    default: {  // a long string value
      if (std::string* l = value_line()) {
        const std::size_t n = 1000 + pick(rng, 1000000);
        *l = l->substr(0, l->find('=') + 1) + " \"" + std::string(n, 'x') + "\"";
        *log += " long value " + std::to_string(n) + ";";
      }
      return join(lines);
    }
  }
}

/// A `--set key=value` from the key reference: a key of every kind, at its
/// bounds or past them, or a value of another type.
std::string random_override(Rng& rng) {
  const std::span<const liebeam::ConfigKey> keys = liebeam::config_keys();
  const liebeam::ConfigKey& k = keys[pick(rng, keys.size())];
  std::string value;
  const double bound = pick(rng, 2) ? k.min : k.max;
  if (pick(rng, 3) == 0 && std::isfinite(bound)) {
    char buf[40];
    std::snprintf(buf, sizeof buf, "%.17g", bound * (pick(rng, 2) ? 1 : 1 + 1e-9) + (pick(rng, 2) ? 0 : 1));
    value = buf;
  } else if (k.type == liebeam::ConfigKey::Type::kChoice && pick(rng, 2)) {
    const auto choices = k.choices();
    value = "\"" + std::string(choices[pick(rng, choices.size())]) + "\"";
  } else {
    value = kValues[pick(rng, std::size(kValues))];
  }
  return std::string(k.path) + "=" + value;
}

/// The subcommand a case goes through (as the CLI reads and runs its config).
enum class Command { kSimulate, kStatic, kModes, kSynth };
const char* name(Command c) {
  switch (c) {
    case Command::kSimulate: return "simulate";
    case Command::kStatic: return "static";
    case Command::kModes: return "modes";
    case Command::kSynth: return "synth";
  }
  return "?";
}

/// A set-up stage whose std::runtime_error the CLI reports as bad input
/// (exit 2): the exception becomes BadInput; others go up unchanged.
struct BadInput {};
template <typename F>
decltype(auto) bad_input_stage(F&& f) {
  try {
    return f();
  } catch (const std::runtime_error&) {
    throw BadInput{};
  }
}

/// `liebeam static`, `modes` or `synth`'s work: 0, or 3 for no equilibrium
/// or a non-finite sample.
int run_other(Command command, const liebeam::SimulationConfig& cfg) {
  if (command == Command::kStatic) {
    if (cfg.model.elements() > 2 * kFuzzElements) return 0;
    return liebeam::solve_static(cfg.model, cfg.statics, cfg.initial.poses).converged ? 0 : 3;
  }
  if (command == Command::kModes) {
    liebeam::config_modes(cfg, 6);
    return 0;
  }
  // As the CLI: the basis and the synthesizer's set-up (a force file, an
  // unstable equilibrium) are bad input; the synthesis itself is not.
  const liebeam::ModalBasis basis = bad_input_stage([&] { return liebeam::modal_basis(cfg); });
  const auto synthesizer = bad_input_stage([&] {
    return std::make_unique<liebeam::ModalSynthesizer>(basis, *cfg.excitation, *cfg.audio);
  });
  for (const auto& c : synthesizer->run().channels)
    for (double x : c)
      if (!std::isfinite(x)) return 3;
  return 0;
}

/// `liebeam simulate`'s work, three steps of it: 0, or 3 for a failed step.
int run_simulate(liebeam::SimulationConfig cfg) {
  std::unique_ptr<liebeam::NonlinearString> string;
  if (cfg.audio) {
    string = bad_input_stage([&] {  // the CLI: any std::exception here is bad input
      return std::make_unique<liebeam::NonlinearString>(liebeam::make_nonlinear_string(cfg));
    });
    cfg.model = string->model;
    cfg.initial = string->initial;
  }
  if (cfg.model.elements() > 400) return 0;  // accepted; too large to step here
  const auto integrator = liebeam::make_integrator(cfg.model, cfg.initial, cfg.integrator);
  liebeam::planned_steps(cfg.duration, cfg.integrator.dt);  // what simulate checks
  liebeam::EnergyMonitor monitor;
  std::vector<liebeam::Observer*> observers{&monitor};
  std::unique_ptr<liebeam::StringDriver> driver;
  if (string) {
    driver = std::make_unique<liebeam::StringDriver>(*integrator, *string);
    observers.insert(observers.begin(), driver.get());
  }
  liebeam::RunOptions options;
  options.duration = 3 * cfg.integrator.dt;
  const liebeam::RunResult r = liebeam::run(*integrator, options, observers);
  if (!r.output_error.empty()) throw std::logic_error("output error without outputs: " + r.output_error);
  return r.failed ? 3 : 0;
}

/// What the CLI would exit with, as it maps the exceptions (its stages and
/// its top level: ConfigError and std::invalid_argument anywhere are exit 2);
/// other exceptions go up.
int run_case(const std::string& text, const std::string& source, Command command,
             const std::vector<std::string>& overrides) {
  const liebeam::ConfigUse use = command == Command::kSimulate ? liebeam::ConfigUse::kSimulate
                                 : command == Command::kSynth  ? liebeam::ConfigUse::kSynth
                                                               : liebeam::ConfigUse::kStatic;
  try {
    const liebeam::SimulationConfig cfg = liebeam::parse_config(text, source, overrides, use);
    return command == Command::kSimulate ? run_simulate(cfg) : run_other(command, cfg);
  } catch (const BadInput&) {
    return 2;
  } catch (const liebeam::ConfigError&) {
    return 2;
  } catch (const liebeam::ModesFailure&) {
    if (command == Command::kModes) return 3;  // no equilibrium to linearise about
    throw;
  } catch (const std::invalid_argument&) {
    return 2;
  }
}

/// The example on at most kFuzzElements elements ("elements = N" lines), so
/// that a case costs milliseconds (a pluck's set-up solves a static
/// deflection with a dense Jacobian: seconds at 100 elements).
std::string coarse(const std::string& text) {
  std::vector<std::string> lines = lines_of(text);
  for (std::string& l : lines)
    if (l.rfind("elements", 0) == 0) {
      const std::size_t eq = l.find('=');
      if (eq != std::string::npos && std::atoi(l.c_str() + eq + 1) > kFuzzElements)
        l = "elements = " + std::to_string(kFuzzElements);
    }
  return join(lines);
}

}  // namespace

int main(int argc, char** argv) {
  long cases = 10000, only = -1;
  unsigned long long seed = 20261224;
  bool verbose = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--cases" && i + 1 < argc) cases = std::atol(argv[++i]);
    else if (a == "--seed" && i + 1 < argc) seed = std::strtoull(argv[++i], nullptr, 10);
    else if (a == "--case" && i + 1 < argc) only = std::atol(argv[++i]);
    else if (a == "--verbose") verbose = true;
    else {
      std::fprintf(stderr, "usage: %s [--cases N] [--seed S] [--case K] [--verbose]\n", argv[0]);
      return 2;
    }
  }
  FLAGS_logtostderr = true;
  FLAGS_minloglevel = google::GLOG_FATAL;
  google::InitGoogleLogging(argv[0]);
  // The handler runs on its own stack: a stack overflow is reported too.
  static char alt_stack[1 << 16];
  stack_t ss{};
  ss.ss_sp = alt_stack;
  ss.ss_size = sizeof alt_stack;
  sigaltstack(&ss, nullptr);
  struct sigaction action {};
  action.sa_handler = on_fatal;
  action.sa_flags = SA_ONSTACK;
  sigemptyset(&action.sa_mask);
  for (int s : {SIGSEGV, SIGABRT, SIGFPE, SIGBUS, SIGILL, SIGALRM}) sigaction(s, &action, nullptr);
  const std::vector<std::string> names = liebeam::example_names();
  std::vector<std::string> texts;
  for (const std::string& n : names) texts.push_back(coarse(liebeam::example_config(n)));

  long counts[4] = {0, 0, 0, 0}, failures = 0;
  for (long k = only >= 0 ? only : 0; k < (only >= 0 ? only + 1 : cases); ++k) {
    Rng rng(seed + static_cast<unsigned long long>(k));
    const std::size_t e = pick(rng, texts.size());
    std::string log = names[e] + ":";
    std::string text = texts[e];
    // Mostly simulate; static, modes and synth one case in ten each.
    const std::size_t c = pick(rng, 10);
    const Command command = c == 0 ? Command::kStatic : c == 1 ? Command::kModes
                            : c == 2 ? Command::kSynth : Command::kSimulate;
    log = std::string(name(command)) + " " + log;
    const std::size_t n = 1 + pick(rng, 3);
    std::vector<std::string> overrides;
    for (std::size_t m = 0; m < n; ++m) {
      if (pick(rng, 4) == 0) {  // a --set override instead of an edit of the text
        overrides.push_back(random_override(rng));
        log += " --set " + overrides.back() + ";";
      } else {
        text = mutate(text, rng, &log);
      }
    }
    if (log.size() > 160) log = log.substr(0, 160) + "…";
    std::snprintf(g_current, sizeof g_current, "case %ld (--seed %llu --case %ld): %s", k, seed, k,
                  log.c_str());
    if (only >= 0) {
      const std::string file = "fuzz-case-" + std::to_string(k) + ".toml";
      std::ofstream(file, std::ios::binary) << text;
      std::fprintf(stderr, "config_fuzz: %s\nconfig_fuzz: text in %s\n", g_current, file.c_str());
    }
    alarm(20);
    const auto start = std::chrono::steady_clock::now();
    int outcome = -1;
    std::string why;
    try {
      outcome = run_case(text, "<case " + std::to_string(k) + ">", command, overrides);
    } catch (const std::exception& ex) {
      why = ex.what();
    } catch (...) {
      why = "unknown exception";
    }
    alarm(0);
    if (outcome < 0) {
      ++failures;
      if (why.size() > 300) why = why.substr(0, 300) + "…";
      std::fprintf(stderr, "config_fuzz: FAIL %s: exception outside {0, 2, 3}: %s\n", g_current,
                   why.c_str());
    } else {
      ++counts[outcome];
      if (verbose)
        std::fprintf(stderr, "config_fuzz: %.3f s exit %d %s\n",
                     std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), outcome,
                     g_current);
    }
  }
  std::printf("config_fuzz: %ld cases (seed %llu): %ld ran (0), %ld refused (2), %ld failed "
              "steps (3), %ld failures\n",
              only >= 0 ? 1 : cases, seed, counts[0], counts[2], counts[3], failures);
  return failures ? 1 : 0;
}
