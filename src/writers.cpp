/// @file writers.cpp
/// File observers: energy.csv, trajectory.csv, summary.json (writers.hpp).

#include "liebeam/writers.hpp"

#include "liebeam/discretisation.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/json.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <algorithm>
#include <filesystem>
#include <stdexcept>

namespace liebeam {

namespace detail {

namespace {
/// Rows are gathered here and handed to the OS whole: a killed run leaves
/// complete lines. 256 KiB: rows then cost their formatting only.
constexpr size_t kBufferSize = size_t(256) << 10;
}

OutputFile::OutputFile(const std::string& path, bool resume) : path_(path) {
  file_ = std::fopen(path.c_str(), resume ? "ab" : "wb");
  if (!file_)
    throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  std::setvbuf(file_, nullptr, _IONBF, 0);  // buffer_ is the only buffer
  buffer_.reserve(kBufferSize);
}

OutputFile::~OutputFile() {
  if (file_) std::fclose(file_);
}

void OutputFile::write(const char* data, size_t size) {
  if (!file_ || !error_.empty()) return;
  if (buffer_.size() + size > kBufferSize) drain();
  if (size > kBufferSize) {
    put(data, size);
    return;
  }
  buffer_.append(data, size);  // within the reserved capacity: no allocation
}

void OutputFile::put(const char* data, size_t size) {
  if (!error_.empty()) return;
  if (std::fwrite(data, 1, size, file_) != size)
    error_ = "error writing " + path_ + ": " + std::strerror(errno);
  else
    written_ += size;
}

void OutputFile::truncate(std::uint64_t size) {
  buffer_.clear();
  if (::ftruncate(::fileno(file_), static_cast<off_t>(size)) != 0)
    throw std::runtime_error("cannot resume " + path_ + ": " + std::strerror(errno));
  written_ = size;  // "ab": the next writes land at the new end
}

void OutputFile::drain() {
  if (!file_) return;
  if (!buffer_.empty()) put(buffer_.data(), buffer_.size());
  buffer_.clear();
}

void OutputFile::flush() { drain(); }

void OutputFile::check() const {
  if (!error_.empty()) throw RunStop(RunStop::Cause::kOutput, error_);
}

}  // namespace detail

namespace {

/// x as "%.17g" would print it (17 significant digits: round-trips exactly),
/// via std::to_chars, which is several times faster than snprintf.
size_t format17(char* buf, size_t size, double x) {
  const auto r = std::to_chars(buf, buf + size, x, std::chars_format::general, 17);
  return static_cast<size_t>(r.ptr - buf);
}

/// Appends ",x" (or "x" when first) to a line buffer.
void append(std::string* line, double x, bool first = false) {
  char buf[40];
  if (!first) line->push_back(',');
  line->append(buf, format17(buf, sizeof buf, x));
}

long checked_every(long every) {
  if (every < 1)
    throw std::invalid_argument("every = " + std::to_string(every) + " violates every >= 1");
  return every;
}

}  // namespace

// ------------------------------------------------------------------ CSV files

CsvWriter::CsvWriter(const std::string& path, const char* header, long every, bool resume)
    : file_(path, resume), every_(checked_every(every)) {
  if (!resume) file_.write(std::string(header) + "\n");
}

void CsvWriter::write_record(const Integrator& integrator) {
  record(integrator);
  ++records_;
  file_.check();
}

void CsvWriter::begin(const Integrator& integrator, long) { write_record(integrator); }

void CsvWriter::observe(const Integrator& integrator) {
  if (integrator.steps() % every_ == 0) write_record(integrator);
}

void CsvWriter::flush() {
  file_.flush();
  file_.check();
}

void CsvWriter::end(const Integrator&, const RunResult&) { file_.flush(); }

void CsvWriter::save_state(detail::ByteWriter& out) const {
  out.put(file_.written());
  out.put(static_cast<std::int64_t>(records_));
}

void CsvWriter::load_state(detail::ByteReader& in) {
  std::uint64_t size = 0;
  std::int64_t records = 0;
  in.get(&size);
  in.get(&records);
  file_.truncate(size);
  records_ = records;
}

// ------------------------------------------------------------------ energy.csv

void EnergyCsvWriter::record(const Integrator& integrator) {
  const Diagnostics d = integrator.diagnostics();
  std::string line;
  line.reserve(256);
  append(&line, integrator.time(), true);
  append(&line, d.kinetic);
  append(&line, d.potential);
  append(&line, d.dissipated);
  append(&line, d.external_work);
  append(&line, d.total());
  for (int i = 3; i < 6; ++i) append(&line, d.momentum[i]);  // linear
  for (int i = 0; i < 3; ++i) append(&line, d.momentum[i]);  // angular
  line += '\n';
  file().write(line);
}

// ------------------------------------------------------------------ trajectory.csv

void TrajectoryCsvWriter::record(const Integrator& integrator) {
  const std::vector<Se3>& g = integrator.poses();
  const double t = integrator.time();
  std::string line;
  line.reserve(200);
  for (size_t a = 0; a < g.size(); ++a) {
    line.clear();
    append(&line, t, true);
    line += ',';
    line += std::to_string(a);
    for (int i = 0; i < 3; ++i) append(&line, g[a].r[i]);
    const Vector3 theta = so3_log<double>(g[a].R);
    for (int i = 0; i < 3; ++i) append(&line, theta[i]);
    line += '\n';
    file().write(line);
  }
}

// ------------------------------------------------------------------ summary.json

namespace {

/// "ok", "failed" (a step, a non-finite quantity or an output) or "interrupted".
const char* run_status(const RunResult& result) {
  if (result.failed || !result.output_error.empty()) return "failed";
  return result.interrupted_by ? "interrupted" : "ok";
}

/// The standard members of summary.json (an open block object in w).
void summary_members(JsonWriter& w, const Integrator& integrator, const EnergyMonitor& monitor,
                     const RunResult& result, double duration, const std::string& status) {
  const IntegratorOptions& o = integrator.options();
  w.member("status", status);
  w.key("failure");
  if (result.failed)
    w.value(result.failure);
  else if (!result.output_error.empty())
    w.value(result.output_error);
  else
    w.null();
  w.key("signal");
  if (result.interrupted_by) w.value(result.interrupted_by); else w.null();
  w.member("scheme", to_string(o.scheme));
  w.member("map", to_string(o.map));
  w.member("elements", integrator.discretisation().elements());
  w.member("nodes", integrator.discretisation().nodes());
  w.member("dt", o.dt);
  w.member("duration", duration);
  w.member("time", integrator.time());
  w.member("steps", result.steps);
  w.member("planned_steps", result.planned_steps);
  w.member("wall_seconds", result.wall_seconds);
  w.member("cpu_seconds", result.cpu_seconds);
  w.member("threads", o.threads);
  w.key("energy").begin_object();
  w.member("initial", monitor.initial_energy());
  w.member("final", monitor.final_energy());
  w.member("reference", monitor.reference_energy());
  w.member("max_rel_error", monitor.max_rel_error());
  w.member("mean_rel_error_first_tenth", monitor.mean_rel_error_first_tenth());
  w.member("mean_rel_error_last_tenth", monitor.mean_rel_error_last_tenth());
  w.member("final_dissipated", monitor.last().dissipated);
  w.member("final_external_work", monitor.last().external_work);
  w.end_object();
  const Vector6& j0 = monitor.initial_momentum();
  w.key("momentum").begin_object();
  w.member("linear_initial", Vector3(linear(j0)));
  w.member("angular_initial", Vector3(angular(j0)));
  w.member("linear_max_abs_change", monitor.linear_max_abs_change());
  w.member("angular_max_abs_change", monitor.angular_max_abs_change());
  w.end_object();
  w.key("solver").begin_object();
  w.member("name", to_string(o.solver));
  w.member("tolerance", o.tolerance);
  w.member("max_residual", result.max_residual);
  w.member("max_iterations", result.max_iterations);
  w.member("mean_iterations_per_step", result.iterations_per_step());
  w.member("solve_seconds", result.solve_seconds);
  w.member("solve_seconds_per_step", result.solve_seconds_per_step());
  w.member("subdivisions", result.subdivisions);
  w.member("jacobian_evaluations", result.jacobian_evaluations);
  w.member("failed_steps", result.failed ? 1 : 0);
  w.key("failed_step");
  if (result.failed_step >= 0) w.value(result.failed_step); else w.null();
  w.end_object();
  w.key("nodes_final").begin_array(JsonWriter::Layout::kBlock);
  for (const Se3& g : integrator.poses()) w.value(g.r);
  w.end_array();
}

}  // namespace

std::string summary_json(const Integrator& integrator, const EnergyMonitor& monitor,
                         const RunResult& result, double duration) {
  JsonWriter w;
  w.begin_object();
  summary_members(w, integrator, monitor, result, duration, run_status(result));
  w.end_object();
  return w.str();
}

SummaryJsonWriter::SummaryJsonWriter(std::string path, const EnergyMonitor& monitor,
                                     double duration)
    : path_(std::move(path)), monitor_(monitor), duration_(duration) {}

void SummaryJsonWriter::add_section(std::string key, Section write_value) {
  sections_.emplace_back(std::move(key), std::move(write_value));
}

void SummaryJsonWriter::begin(const Integrator& integrator, long planned_steps) {
  RunResult provisional;
  provisional.planned_steps = planned_steps;
  JsonWriter w;
  w.begin_object();
  summary_members(w, integrator, monitor_, provisional, duration_, "running");
  w.end_object();
  write(w.str());
  if (!error_.empty()) throw RunStop(RunStop::Cause::kOutput, error_);
}

void SummaryJsonWriter::end(const Integrator& integrator, const RunResult& result) {
  std::string section;
  try {
    JsonWriter w;
    w.begin_object();
    summary_members(w, integrator, monitor_, result, duration_, run_status(result));
    for (const auto& [key, write_value] : sections_) {
      section = key;
      w.key(key);
      write_value(w, result);
    }
    w.end_object();
    json_ = w.str();  // throws std::logic_error if a section wrote no value or left one open
  } catch (const std::exception& e) {
    error_ = path_ + ": section \"" + section + "\": " + e.what();
    return;  // the provisional file of begin() stays
  }
  write(json_);
}

/// Writes path.tmp and renames it over path: a reader never sees half a file.
void SummaryJsonWriter::write(const std::string& text) {
  try {
    write_text_file_atomically(path_, text);
  } catch (const std::runtime_error& e) {
    error_ = e.what();
  }
}

// ------------------------------------------------------------------ VTK

namespace {

/// A <DataArray> of Float64 with `components` per tuple.
void data_array(std::string* out, const char* name, int components, const std::vector<double>& v) {
  *out += "        <DataArray type=\"Float64\" Name=\"";
  *out += name;
  *out += "\" NumberOfComponents=\"";
  *out += std::to_string(components);
  *out += "\" format=\"ascii\">\n          ";
  char buf[40];
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i) *out += (i % components == 0) ? "\n          " : " ";
    out->append(buf, format17(buf, sizeof buf, v[i]));
  }
  *out += "\n        </DataArray>\n";
}

}  // namespace

std::string vtp_frame(const Integrator& integrator) {
  const std::vector<Se3>& g = integrator.poses();
  const std::vector<Vector6>& xi = integrator.twists();
  const Discretisation& d = integrator.discretisation();
  const int n = static_cast<int>(g.size()), N = d.elements();
  std::vector<double> points, d1, d2, d3, velocity, angular_velocity;
  for (int a = 0; a < n; ++a) {
    const Matrix3& R = g[a].R;
    const Vector3 v = R * linear(xi[a]), w = R * angular(xi[a]);
    for (int i = 0; i < 3; ++i) {
      points.push_back(g[a].r[i]);
      d1.push_back(R(i, 0));
      d2.push_back(R(i, 1));
      d3.push_back(R(i, 2));
      velocity.push_back(v[i]);
      angular_velocity.push_back(w[i]);
    }
  }
  std::vector<Vector6> eta;
  d.strains(g, &eta);
  std::vector<double> strain, stress;
  for (int e = 0; e < N; ++e) {
    const Vector6 lambda = d.stress(e, eta[e]);
    for (int i = 0; i < 6; ++i) {
      strain.push_back(eta[e][i]);
      stress.push_back(lambda[i]);
    }
  }
  std::string out;
  out.reserve(static_cast<std::size_t>(n) * 600);
  char buf[40];
  out += "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"0.1\" byte_order=\"LittleEndian\">\n";
  out += "  <PolyData>\n    <FieldData>\n";
  out += "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">";
  out.append(buf, format17(buf, sizeof buf, integrator.time()));
  out += "</DataArray>\n    </FieldData>\n";
  out += "    <Piece NumberOfPoints=\"";
  out += std::to_string(n);
  out += "\" NumberOfVerts=\"0\" NumberOfLines=\"";
  out += std::to_string(N);
  out += "\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">\n";
  out += "      <PointData Vectors=\"velocity\">\n";
  data_array(&out, "d1", 3, d1);
  data_array(&out, "d2", 3, d2);
  data_array(&out, "d3", 3, d3);
  data_array(&out, "velocity", 3, velocity);
  data_array(&out, "angular_velocity", 3, angular_velocity);
  out += "      </PointData>\n      <CellData>\n";
  data_array(&out, "strain", 6, strain);
  data_array(&out, "stress", 6, stress);
  out += "      </CellData>\n      <Points>\n";
  data_array(&out, "points", 3, points);
  out += "      </Points>\n      <Lines>\n";
  out += "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n         ";
  // Appended piece by piece (g++ 12 warns, wrongly, on " " + string chains).
  for (int e = 0; e < N; ++e) {
    out += ' ';
    out += std::to_string(e);
    out += ' ';
    out += std::to_string(e + 1);
  }
  out += "\n        </DataArray>\n        <DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n         ";
  for (int e = 0; e < N; ++e) {
    out += ' ';
    out += std::to_string(2 * (e + 1));
  }
  out += "\n        </DataArray>\n      </Lines>\n    </Piece>\n  </PolyData>\n</VTKFile>\n";
  return out;
}

VtkWriter::VtkWriter(const std::string& dir, long every) : dir_(dir), every_(checked_every(every)) {
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(dir) / "vtk", ec);
  if (ec) throw std::runtime_error("cannot create " + (std::filesystem::path(dir) / "vtk").string() + ": " + ec.message());
}

void VtkWriter::begin(const Integrator& integrator, long) {
  frame(integrator);
  if (!error_.empty()) throw RunStop(RunStop::Cause::kOutput, error_);
}

void VtkWriter::observe(const Integrator& integrator) {
  if (integrator.steps() % every_ == 0) {
    frame(integrator);
    if (!error_.empty()) throw RunStop(RunStop::Cause::kOutput, error_);
  }
}

void VtkWriter::end(const Integrator&, const RunResult&) {
  if (error_.empty() && frames_.size() != written_) collection();
}

void VtkWriter::save_state(detail::ByteWriter& out) const {
  std::vector<double> times;
  std::vector<std::string> files;
  for (const auto& [t, f] : frames_) {
    times.push_back(t);
    files.push_back(f);
  }
  out.put(times);
  out.put(files);
}

void VtkWriter::load_state(detail::ByteReader& in) {
  std::vector<double> times;
  std::vector<std::string> files;
  in.get(&times);
  in.get(&files);
  if (times.size() != files.size()) throw std::runtime_error("checkpoint: VTK frames do not match");
  frames_.clear();
  for (std::size_t i = 0; i < times.size(); ++i) frames_.emplace_back(times[i], files[i]);
  written_ = 0;  // trajectory.pvd is rewritten at the end
}

void VtkWriter::frame(const Integrator& integrator) {
  if (!error_.empty()) return;  // the first failure stops the series
  char name[40];
  std::snprintf(name, sizeof name, "vtk/step-%09ld.vtp", integrator.steps());
  try {
    write_text_file((std::filesystem::path(dir_) / name).string(), vtp_frame(integrator));
  } catch (const std::exception& e) {
    error_ = e.what();
    return;
  }
  frames_.emplace_back(integrator.time(), name);
  // The collection lists every frame; rewritten at 1, 2, 4, 8, … frames (and
  // at the end), so that its writes add up to O(frames), not O(frames²), and
  // an interrupted run still has one that lists at least half its frames.
  if ((frames_.size() & (frames_.size() - 1)) == 0) collection();
}

void VtkWriter::collection() {
  try {
    std::string pvd =
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" "
        "byte_order=\"LittleEndian\">\n  <Collection>\n";
    char buf[40];
    for (const auto& [t, file] : frames_) {
      pvd += "    <DataSet timestep=\"";
      pvd.append(buf, format17(buf, sizeof buf, t));
      pvd += "\" group=\"\" part=\"0\" file=\"";
      pvd += file;
      pvd += "\"/>\n";
    }
    pvd += "  </Collection>\n</VTKFile>\n";
    write_text_file_atomically((std::filesystem::path(dir_) / "trajectory.pvd").string(), pvd);
    written_ = frames_.size();
  } catch (const std::exception& e) {
    error_ = e.what();
  }
}

void write_text_file(const std::string& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  const bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  const int err = errno;
  if (std::fclose(f) != 0 || !ok)
    throw std::runtime_error("cannot write " + path + ": " + std::strerror(ok ? errno : err));
}

void write_file_atomically(const std::string& path,
                           const std::function<void(const std::string& temporary)>& write,
                           bool durable) {
  const std::string tmp = path + "." + std::to_string(::getpid()) + ".tmp";
  try {
    write(tmp);
  } catch (const std::runtime_error&) {
    std::remove(tmp.c_str());
    throw;
  }
  if (durable) {
    const int fd = ::open(tmp.c_str(), O_RDONLY);
    if (fd < 0 || ::fsync(fd) != 0) {
      const std::string why = std::strerror(errno);
      if (fd >= 0) ::close(fd);
      std::remove(tmp.c_str());
      throw std::runtime_error("cannot write " + path + ": " + why);
    }
    ::close(fd);
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot rename " + tmp + " to " + path + ": " + ec.message());
  }
  if (durable) {  // the rename itself reaches the disk
    const std::string dir = std::filesystem::path(path).parent_path().string();
    const int fd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY);
    if (fd >= 0) {
      ::fsync(fd);
      ::close(fd);
    }
  }
}

void write_text_file_atomically(const std::string& path, const std::string& text, bool durable) {
  write_file_atomically(path, [&](const std::string& tmp) { write_text_file(tmp, text); }, durable);
}

void ensure_output_dir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw std::runtime_error("cannot create output directory '" + dir + "'" +
                             (ec ? ": " + ec.message() : std::string(": not a directory")));
  // A folder that exists but takes no files (read-only, /proc): found here,
  // before any work, by writing and removing a probe (root passes access()).
  const std::string probe =
      (std::filesystem::path(dir) / (".liebeam-probe-" + std::to_string(::getpid()))).string();
  std::FILE* f = std::fopen(probe.c_str(), "wb");
  if (!f)
    throw std::runtime_error("cannot write in output directory '" + dir + "': " +
                             std::strerror(errno));
  std::fclose(f);
  std::remove(probe.c_str());
}

std::vector<std::string> other_files(const std::string& dir, const std::vector<std::string>& outputs) {
  namespace fs = std::filesystem;
  std::vector<std::string> out;
  for (const char* sub : {"", "vtk"}) {
    std::error_code ec;
    const fs::path folder = fs::path(dir) / sub;
    for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
      if (!it->is_regular_file(ec)) continue;
      const std::string name = (fs::path(sub) / it->path().filename()).lexically_normal().string();
      if (name.rfind(".liebeam-probe-", 0) == 0) continue;
      if (std::find(outputs.begin(), outputs.end(), name) == outputs.end()) out.push_back(name);
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

}  // namespace liebeam
