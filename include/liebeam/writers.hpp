#pragma once
/// @file writers.hpp
/// Observers that write a run to files: energy.csv, trajectory.csv and
/// summary.json. They read the Integrator interface only (diagnostics(),
/// poses(), options()) and never know which scheme ran.
///
/// CSV rows are gathered in a 256 KiB buffer so that the stepping loop pays
/// only for the formatting, and handed to the OS whole lines at a time: when
/// the buffer is full, at flush() (run() calls it about once a second) and
/// in end(), which run() calls also after a failed or interrupted run. So
/// what was written is a valid CSV of complete rows even after a kill -9.
/// Numbers are written with 17 significant digits ("%.17g": doubles
/// round-trip exactly).
///
/// The first failed write (full disk, closed pipe) throws RunStop (kOutput,
/// "error writing <path>: <reason>") from begin(), observe() or flush(), which
/// stops the run; end() never throws, and ok() / error() report it too. The
/// constructors throw std::runtime_error when the file cannot be opened.

#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "liebeam/json.hpp"
#include "liebeam/observer.hpp"

namespace liebeam {

namespace detail {
/// A buffered output file that remembers its first error.
class OutputFile {
 public:
  /// Opens `path` for writing (resume: for appending, after truncate());
  /// throws std::runtime_error "cannot write <path>: <reason>".
  explicit OutputFile(const std::string& path, bool resume = false);
  ~OutputFile();
  OutputFile(const OutputFile&) = delete;
  OutputFile& operator=(const OutputFile&) = delete;

  /// Appends whole lines (callers write line by line).
  void write(const char* data, size_t size);
  void write(const std::string& s) { write(s.data(), s.size()); }
  /// Hands the buffered lines to the OS; records an error if that fails.
  void flush();
  /// Throws RunStop (kOutput) with error() if a write has failed.
  void check() const;
  /// Bytes handed to the OS so far (after flush(): the file's size).
  std::uint64_t written() const { return written_; }
  /// Cuts the file to `size` bytes (a checkpoint's written()); the writes
  /// that follow append there. Throws std::runtime_error.
  void truncate(std::uint64_t size);
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  const std::string& path() const { return path_; }

 private:
  void put(const char* data, size_t size);
  void drain();

  std::string path_;
  std::FILE* file_ = nullptr;  // unbuffered: buffer_ holds whole lines
  std::string buffer_;
  std::uint64_t written_ = 0;
  std::string error_;
};
}  // namespace detail

/// What energy.csv and trajectory.csv share: the header, written when the
/// file opens (a run stopped before its first row still has it; not when
/// resuming), a record at step 0 and every `every` steps (`every` ≥ 1,
/// std::invalid_argument otherwise), the first failed write a RunStop, and
/// in a checkpoint the bytes written and the records so far (resume: the
/// file is appended to from there).
class CsvWriter : public Observer {
 public:
  void begin(const Integrator& integrator, long planned_steps) override;
  void observe(const Integrator& integrator) override;
  void end(const Integrator& integrator, const RunResult& result) override;
  void flush() override;
  void save_state(detail::ByteWriter& out) const override;
  void load_state(detail::ByteReader& in) override;

  /// Records written (energy.csv: rows; trajectory.csv: time levels).
  long records() const { return records_; }
  bool ok() const { return file_.ok(); }
  const std::string& error() const { return file_.error(); }

 protected:
  CsvWriter(const std::string& path, const char* header, long every, bool resume);
  detail::OutputFile& file() { return file_; }

 private:
  /// Writes the rows of the integrator's current state.
  virtual void record(const Integrator& integrator) = 0;
  void write_record(const Integrator& integrator);

  detail::OutputFile file_;
  long every_;
  long records_ = 0;
};

/// energy.csv: one row at step 0 and every `every` steps,
/// <pre>
///   t,kinetic,potential,dissipated,external_work,total,linear_x,linear_y,linear_z,angular_x,angular_y,angular_z
/// </pre>
/// from Integrator::diagnostics(); total = kinetic + potential + dissipated − external_work
/// (dissipated: energy removed by damping; external_work includes a driven end's work),
/// momenta the discrete momentum map (angular about the origin).
class EnergyCsvWriter final : public CsvWriter {
 public:
  static constexpr const char* kHeader =
      "t,kinetic,potential,dissipated,external_work,total,linear_x,linear_y,linear_z,angular_x,"
      "angular_y,angular_z";

  EnergyCsvWriter(const std::string& path, long every, bool resume = false)
      : CsvWriter(path, kHeader, every, resume) {}
  long rows() const { return records(); }

 private:
  void record(const Integrator& integrator) override;
};

/// trajectory.csv: at step 0 and every `every` steps, one row per node,
/// <pre>  t,node,x,y,z,rx,ry,rz  </pre>
/// with (x, y, z) the node position r_a and (rx, ry, rz) its rotation vector
/// so3_log(R_a) (angle ≤ π), both in the spatial frame.
class TrajectoryCsvWriter final : public CsvWriter {
 public:
  static constexpr const char* kHeader = "t,node,x,y,z,rx,ry,rz";

  TrajectoryCsvWriter(const std::string& path, long every, bool resume = false)
      : CsvWriter(path, kHeader, every, resume) {}

 private:
  void record(const Integrator& integrator) override;
};

/// summary.json of a run (JsonWriter: numbers with 17 significant digits,
/// NaN and ±inf as null):
/// <pre>
/// { "status": "ok" | "failed" | "interrupted", "failure": null | "message"
///   (a step that failed, a non-finite quantity, a failed write),
///   "signal": null | the number of the signal that interrupted the run,
///   "scheme", "map", "elements", "nodes", "dt", "duration", "time",
///   "steps", "planned_steps", "wall_seconds", "cpu_seconds" (process CPU
///   time, all threads), "threads" (integrator.threads),
///   "energy":   { "initial", "final", "reference", "max_rel_error",
///                 "mean_rel_error_first_tenth", "mean_rel_error_last_tenth" },
///   "momentum": { "linear_initial": [3], "angular_initial": [3],
///                 "linear_max_abs_change", "angular_max_abs_change" },
///   "energy" also has "final_dissipated", "final_external_work" (last diagnostics),
///   "solver":   { "name" ("newton" | "ceres"), "tolerance", "max_residual", "max_iterations",
///                 "mean_iterations_per_step", "solve_seconds", "solve_seconds_per_step",
///                 "subdivisions" (steps halved to converge), "failed_steps", "failed_step" },
///   "nodes_final": [[x, y, z], ...] }
/// </pre>
/// `duration` is the requested simulated time, `time` the time reached.
/// Energy and momentum come from `monitor` (which must have observed the
/// same run), the solver figures from `result`.
std::string summary_json(const Integrator& integrator, const EnergyMonitor& monitor,
                         const RunResult& result, double duration);

/// Writes summary.json at end() (and a provisional one with
/// "status": "running" at begin(), so that the folder is never without one).
/// Put it after `monitor` in the observer list: it reads the monitor's
/// figures in end().
class SummaryJsonWriter final : public Observer {
 public:
  SummaryJsonWriter(std::string path, const EnergyMonitor& monitor, double duration);

  void begin(const Integrator& integrator, long planned_steps) override;
  void observe(const Integrator&) override {}
  void end(const Integrator& integrator, const RunResult& result) override;

  /// Writes `key`'s value: exactly one JSON value (an object, usually) into
  /// the writer, from the run's result.
  using Section = std::function<void(JsonWriter& writer, const RunResult& result)>;
  /// Adds a top-level member "key" to the summary written by end(), after
  /// the standard ones. For what only the caller knows, e.g. the "audio"
  /// object of `liebeam simulate` (write_audio_report, reports.hpp). A
  /// section that throws, or writes no value or more than one, is reported
  /// by error() and the file keeps its provisional content.
  void add_section(std::string key, Section write_value);

  /// The JSON written by end() (empty before).
  const std::string& json() const { return json_; }
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }

 private:
  void write(const std::string& text);

  std::string path_;
  const EnergyMonitor& monitor_;
  double duration_;
  std::vector<std::pair<std::string, Section>> sections_;
  std::string json_;
  std::string error_;
};

/// One frame of the beam for ParaView/VTK: a VTK XML PolyData (.vtp) text,
/// ASCII, numbers with 17 significant digits. Points are the nodes r_a, the
/// cells the N elements (2-point lines). Point data: the section frame's
/// directors d1, d2, d3 (the columns of R_a), the spatial velocity R_a v_a
/// and angular velocity R_a ω_a. Cell data: the discrete strain η_e and the
/// stress λ_e = ℂ(η_e − η0_e), 6 components each (body frame, moment or
/// curvature rows first). Field data: the time t.
std::string vtp_frame(const Integrator& integrator);

/// [output] vtk = true: at step 0 and every `every` steps, DIR/vtk/step-NNNNNNNNN.vtp
/// (vtp_frame), and DIR/trajectory.pvd, the ParaView collection of those
/// frames with their times (written atomically at 1, 2, 4, … frames and at
/// the end of the run).
class VtkWriter final : public Observer {
 public:
  /// `dir` is the output folder; throws std::runtime_error if DIR/vtk
  /// cannot be created.
  VtkWriter(const std::string& dir, long every);

  void begin(const Integrator& integrator, long planned_steps) override;
  void observe(const Integrator& integrator) override;
  void end(const Integrator& integrator, const RunResult& result) override;
  /// The frames listed so far (a resumed run rewrites the collection).
  void save_state(detail::ByteWriter& out) const override;
  void load_state(detail::ByteReader& in) override;

  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }

 private:
  void frame(const Integrator& integrator);
  /// Writes trajectory.pvd listing frames_.
  void collection();

  std::string dir_;
  long every_;
  std::vector<std::pair<double, std::string>> frames_;  ///< (t, file relative to dir_)
  std::size_t written_ = 0;  ///< frames listed by the last trajectory.pvd
  std::string error_;
};

/// Writes `text` to `path` (replacing it); throws std::runtime_error
/// "cannot write <path>: <reason>".
void write_text_file(const std::string& path, const std::string& text);

/// Writes `path` through `write(temporary)`: into `path`.<pid>.tmp, renamed
/// onto `path`, so a reader (or a process killed while writing) never sees
/// half a file; the temporary file is removed when the write fails (what
/// `write` throws is passed on). `durable`: the temporary is fsync'd before
/// the rename and the folder after it (a checkpoint survives a power cut).
void write_file_atomically(const std::string& path,
                           const std::function<void(const std::string& temporary)>& write,
                           bool durable = false);

/// write_text_file, atomically (write_file_atomically).
void write_text_file_atomically(const std::string& path, const std::string& text,
                                bool durable = false);

/// Creates the output folder `dir` (and its parents) if missing; throws
/// std::runtime_error "cannot create output directory '<dir>': <reason>"
/// when that fails or `dir` names something that is not a folder, and
/// "cannot write in output directory '<dir>': <reason>" when a file cannot
/// be created in it (every subcommand: exit 2, before any work).
void ensure_output_dir(const std::string& dir);

/// The regular files in `dir` and in `dir`/vtk (as "vtk/name") that are not
/// in `outputs` (paths relative to `dir`), sorted: what an earlier run left
/// that this one will not overwrite (summary.json "stale_files").
std::vector<std::string> other_files(const std::string& dir, const std::vector<std::string>& outputs);

}  // namespace liebeam
