/// @file writers.cpp
/// File observers: energy.csv, trajectory.csv, summary.json (writers.hpp).

#include "liebeam/writers.hpp"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <stdexcept>

namespace liebeam {

namespace detail {

namespace {
constexpr size_t kBufferSize = size_t(1) << 20;  // 1 MiB: rows cost formatting only
}

OutputFile::OutputFile(const std::string& path) : path_(path) {
  file_ = std::fopen(path.c_str(), "wb");
  if (!file_)
    throw std::runtime_error("cannot write " + path + ": " + std::strerror(errno));
  buffer_ = std::make_unique<char[]>(kBufferSize);
  std::setvbuf(file_, buffer_.get(), _IOFBF, kBufferSize);
}

OutputFile::~OutputFile() {
  if (file_) std::fclose(file_);
}

void OutputFile::write(const char* data, size_t size) {
  if (!file_ || !error_.empty()) return;
  if (std::fwrite(data, 1, size, file_) != size)
    error_ = "error writing " + path_ + ": " + std::strerror(errno);
}

void OutputFile::flush() {
  if (!file_) return;
  if (std::fflush(file_) != 0 && error_.empty())
    error_ = "error writing " + path_ + ": " + std::strerror(errno);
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

// ------------------------------------------------------------------ energy.csv

EnergyCsvWriter::EnergyCsvWriter(const std::string& path, long every)
    : file_(path), every_(checked_every(every)) {}

void EnergyCsvWriter::begin(const Integrator& integrator, long) {
  file_.write(std::string(kHeader) + "\n");
  row(integrator);
}

void EnergyCsvWriter::observe(const Integrator& integrator) {
  if (integrator.steps() % every_ == 0) row(integrator);
}

void EnergyCsvWriter::end(const Integrator&, const RunResult&) { file_.flush(); }

void EnergyCsvWriter::row(const Integrator& integrator) {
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
  file_.write(line);
  ++rows_;
}

// ------------------------------------------------------------------ trajectory.csv

TrajectoryCsvWriter::TrajectoryCsvWriter(const std::string& path, long every)
    : file_(path), every_(checked_every(every)) {}

void TrajectoryCsvWriter::begin(const Integrator& integrator, long) {
  file_.write(std::string(kHeader) + "\n");
  rows(integrator);
}

void TrajectoryCsvWriter::observe(const Integrator& integrator) {
  if (integrator.steps() % every_ == 0) rows(integrator);
}

void TrajectoryCsvWriter::end(const Integrator&, const RunResult&) { file_.flush(); }

void TrajectoryCsvWriter::rows(const Integrator& integrator) {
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
    file_.write(line);
  }
}

// ------------------------------------------------------------------ summary.json

std::string json_quote(const std::string& s) {
  std::string out = "\"";
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\r': out += "\\r"; break;
      case '\t': out += "\\t"; break;
      case '\b': out += "\\b"; break;
      case '\f': out += "\\f"; break;
      default:
        if (u < 0x20 || u == 0x7f) {
          char buf[8];
          std::snprintf(buf, sizeof buf, "\\u%04x", u);
          out += buf;
        } else {
          out += c;  // UTF-8 passes through
        }
    }
  }
  return out + "\"";
}

std::string json_number(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

namespace {

std::string json_vec3(const Vector3& v) {
  std::string out = "[";  // appends: avoids GCC 12's -Wrestrict false positive on "[" + s
  for (int i = 0; i < 3; ++i) {
    if (i) out += ", ";
    out += json_number(v[i]);
  }
  out += ']';
  return out;
}

std::string summary_with_status(const Integrator& integrator, const EnergyMonitor& monitor,
                                const RunResult& result, double duration,
                                const std::string& status) {
  const IntegratorOptions& o = integrator.options();
  std::string j;
  j.reserve(1024 + 80 * integrator.poses().size());
  const auto field = [&j](const char* name, const std::string& value, bool last = false) {
    j += "  \"";
    j += name;
    j += "\": ";
    j += value;
    j += last ? "\n" : ",\n";
  };
  const auto sub = [](const char* name, const std::string& value, bool last = false) {
    return std::string("    \"") + name + "\": " + value + (last ? "\n" : ",\n");
  };
  j += "{\n";
  field("status", json_quote(status));
  field("failure", result.failed ? json_quote(result.failure) : "null");
  field("scheme", json_quote(to_string(o.scheme)));
  field("map", json_quote(to_string(o.map)));
  field("elements", std::to_string(integrator.discretisation().elements()));
  field("nodes", std::to_string(integrator.discretisation().nodes()));
  field("dt", json_number(o.dt));
  field("duration", json_number(duration));
  field("time", json_number(integrator.time()));
  field("steps", std::to_string(result.steps));
  field("planned_steps", std::to_string(result.planned_steps));
  field("wall_seconds", json_number(result.wall_seconds));
  field("energy", "{\n" + sub("initial", json_number(monitor.initial_energy())) +
                      sub("final", json_number(monitor.final_energy())) +
                      sub("reference", json_number(monitor.reference_energy())) +
                      sub("max_rel_error", json_number(monitor.max_rel_error())) +
                      sub("mean_rel_error_first_tenth",
                          json_number(monitor.mean_rel_error_first_tenth())) +
                      sub("mean_rel_error_last_tenth",
                          json_number(monitor.mean_rel_error_last_tenth())) +
                      sub("final_dissipated", json_number(monitor.last().dissipated)) +
                      sub("final_external_work", json_number(monitor.last().external_work), true) +
                      "  }");
  const Vector6& j0 = monitor.initial_momentum();
  field("momentum",
        "{\n" + sub("linear_initial", json_vec3(j0.tail<3>())) +
            sub("angular_initial", json_vec3(j0.head<3>())) +
            sub("linear_max_abs_change", json_number(monitor.linear_max_abs_change())) +
            sub("angular_max_abs_change", json_number(monitor.angular_max_abs_change()), true) +
            "  }");
  field("solver", "{\n" + sub("name", std::string("\"") + to_string(o.solver) + "\"") +
                      sub("tolerance", json_number(o.tolerance)) +
                      sub("max_residual", json_number(result.max_residual)) +
                      sub("max_iterations", std::to_string(result.max_iterations)) +
                      sub("mean_iterations_per_step", json_number(result.iterations_per_step())) +
                      sub("solve_seconds", json_number(result.solve_seconds)) +
                      sub("solve_seconds_per_step", json_number(result.solve_seconds_per_step())) +
                      sub("subdivisions", std::to_string(result.subdivisions)) +
                      sub("jacobian_evaluations", std::to_string(result.jacobian_evaluations)) +
                      sub("failed_steps", result.failed ? "1" : "0") +
                      sub("failed_step", result.failed_step >= 0
                                             ? std::to_string(result.failed_step)
                                             : std::string("null"),
                          true) +
                      "  }");
  std::string nodes = "[";
  const std::vector<Se3>& g = integrator.poses();
  for (size_t a = 0; a < g.size(); ++a) {
    nodes += a ? ",\n    " : "\n    ";
    nodes += json_vec3(g[a].r);
  }
  nodes += g.empty() ? "]" : "\n  ]";
  field("nodes_final", nodes, true);
  j += "}\n";
  return j;
}

}  // namespace

std::string summary_json(const Integrator& integrator, const EnergyMonitor& monitor,
                         const RunResult& result, double duration) {
  return summary_with_status(integrator, monitor, result, duration,
                             result.failed ? "failed" : "ok");
}

SummaryJsonWriter::SummaryJsonWriter(std::string path, const EnergyMonitor& monitor,
                                     double duration)
    : path_(std::move(path)), monitor_(monitor), duration_(duration) {}

void SummaryJsonWriter::add_section(std::string key,
                                    std::function<std::string(const RunResult&)> json_of) {
  sections_.emplace_back(std::move(key), std::move(json_of));
}

void SummaryJsonWriter::begin(const Integrator& integrator, long planned_steps) {
  RunResult provisional;
  provisional.planned_steps = planned_steps;
  write(summary_with_status(integrator, monitor_, provisional, duration_, "running"));
}

void SummaryJsonWriter::end(const Integrator& integrator, const RunResult& result) {
  json_ = summary_json(integrator, monitor_, result, duration_);
  // summary_json ends "\n}\n": the sections go before the closing brace.
  for (const auto& [key, json_of] : sections_) {
    json_.resize(json_.size() - 3);
    json_ += ",\n  " + json_quote(key) + ": " + json_of(result) + "\n}\n";
  }
  write(json_);
}

/// Writes path.tmp and renames it over path: a reader never sees half a file.
void SummaryJsonWriter::write(const std::string& text) {
  const std::string tmp = path_ + ".tmp";
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f) {
    error_ = "cannot write " + tmp + ": " + std::strerror(errno);
    return;
  }
  const bool written = std::fwrite(text.data(), 1, text.size(), f) == text.size();
  const bool closed = std::fclose(f) == 0;
  if (!written || !closed) {
    error_ = "error writing " + tmp + ": " + std::strerror(errno);
    return;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path_, ec);
  if (ec) error_ = "cannot rename " + tmp + " to " + path_ + ": " + ec.message();
}

}  // namespace liebeam
