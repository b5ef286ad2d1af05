#pragma once
/// @file sweep.hpp
/// `liebeam sweep SWEEP.toml [--out DIR] [--jobs K] [--quiet]`: a base
/// config plus parameter lists; every case is an ordinary run of this same
/// executable (`simulate`, `static`, `modes` or `synth`, with --set for its
/// parameters) in its own folder DIR/case-NNN, K at a time; the table of the
/// cases goes to DIR/sweep.csv and DIR/sweep.json.
///
/// <pre>
///   [sweep]
///   base = "flying-beam"          # an example name, or a config path relative to this file
///   command = "simulate"          # "simulate" (default) | "static" | "modes" | "synth"
///   combine = "grid"              # "grid" (every combination, last key fastest) | "zip"
///   [[sweep.parameter]]
///   key = "integrator.dt"
///   values = [1.0e-3, 5.0e-4]
/// </pre>
///
/// A case runs as a child process, so that a case that fails (exit 2 bad
/// input, 3 solver failure, a crash) is recorded with its reason (its
/// one-line error) and the others go on. A case whose folder holds
/// case.json (written when it ended) is not run again: an interrupted sweep
/// resumes. Exit: 0 all cases ok, 3 the table is complete but some cases
/// failed, 2 a bad sweep file or option, 1 an I/O error.

#include <string>

namespace liebeam_cli {

struct SweepArgs {
  std::string file;
  std::string out;  ///< default: the sweep file's name without .toml, beside it
  int jobs = 0;     ///< 0: the machine's cores
  bool quiet = false;
};

/// Runs the sweep; `self` is this executable (/proc/self/exe).
int run_sweep(const SweepArgs& args, const std::string& self);

}  // namespace liebeam_cli
