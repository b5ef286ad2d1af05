/// @file sweep.cpp
/// `liebeam sweep` (sweep.hpp): cases from a base config and parameter
/// lists, each run as a child process of this executable, K at a time.

#include "src/cli/sweep.hpp"

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include <toml++/toml.h>

#ifdef LIEBEAM_HAVE_MPI
#include <mpi.h>
#endif

#include "liebeam/config.hpp"
#include "liebeam/json.hpp"
#include "liebeam/writers.hpp"
#include "src/cli/errors.hpp"

namespace liebeam_cli {
namespace {

namespace fs = std::filesystem;


/// A bad sweep file or option (exit 2).
struct SweepError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// ------------------------------------------------------------ the sweep file

struct Parameter {
  std::string key;
  std::vector<std::string> values;  ///< TOML text of each value (for --set)
};

struct Sweep {
  std::string base_text_source;  ///< example name or resolved config path
  std::string base_path;         ///< the config file the cases read
  bool base_is_example = false;
  std::string command = "simulate";
  bool zip = false;
  std::vector<Parameter> parameters;
};

/// TOML text of a value node (numbers at full precision).
std::string toml_text(const toml::node& n, const std::string& where) {
  if (auto v = n.as_integer()) return std::to_string(v->get());
  if (auto v = n.as_floating_point()) {
    // Shortest text that reads back to the same double, kept a TOML float.
    const double x = v->get();
    if (std::isnan(x)) return "nan";
    if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
    char buf[64];
    std::string t(buf, std::to_chars(buf, buf + sizeof buf, x).ptr);
    if (t.find_first_of(".e") == std::string::npos) t += ".0";
    return t;
  }
  if (auto v = n.as_boolean()) return v->get() ? "true" : "false";
  if (auto v = n.as_string()) return liebeam::json_string(v->get());  // JSON escapes are TOML's
  if (auto a = n.as_array()) {
    std::string out = "[";
    for (std::size_t i = 0; i < a->size(); ++i) out += (i ? ", " : "") + toml_text(*a->get(i), where);
    return out + "]";
  }
  throw SweepError(where + ": a value must be a number, boolean, string or array");
}

/// The value as a CSV/JSON cell: strings without their quotes.
std::string cell_text(const std::string& toml) {
  if (toml.size() >= 2 && toml.front() == '"') {
    std::string out;
    for (std::size_t i = 1; i + 1 < toml.size(); ++i) {
      if (toml[i] == '\\' && i + 2 < toml.size()) ++i;
      out += toml[i];
    }
    return out;
  }
  return toml;
}

void check_keys(const toml::table& t, const std::string& where, std::initializer_list<const char*> known) {
  for (const auto& [k, v] : t) {
    bool ok = false;
    for (const char* name : known) ok = ok || k.str() == name;
    if (!ok) throw SweepError(where + "." + std::string(k.str()) + ": unknown key (known: " + [&] {
                                std::string s;
                                for (const char* name : known) s += (s.empty() ? "" : ", ") + std::string(name);
                                return s;
                              }() + ")");
  }
}

Sweep read_sweep(const std::string& file) {
  toml::table root;
  try {
    root = toml::parse_file(file);
  } catch (const toml::parse_error& e) {
    const auto& b = e.source().begin;
    throw SweepError(file + ":" + std::to_string(b.line) + ":" + std::to_string(b.column) + ": " +
                     std::string(e.description()));
  }
  check_keys(root, file + ": ", {"sweep"});
  const toml::table* s = root["sweep"].as_table();
  if (!s) throw SweepError(file + ": missing table [sweep]");
  const std::string where = file + ": sweep";
  check_keys(*s, where, {"base", "command", "combine", "parameter"});
  Sweep out;
  const auto base = (*s)["base"].value<std::string>();
  if (!base) throw SweepError(where + ".base: required (an example name or a config path)");
  const auto names = liebeam::example_names();
  if (std::find(names.begin(), names.end(), *base) != names.end()) {
    out.base_is_example = true;
    out.base_text_source = *base;
  } else {
    fs::path p(*base);
    if (p.is_relative()) p = fs::path(file).parent_path() / p;
    std::error_code ec;
    if (!fs::is_regular_file(p, ec))
      throw SweepError(where + ".base = \"" + *base + "\": neither an example (liebeam example --list) nor a readable file (" + p.string() + ")");
    out.base_path = fs::absolute(p).string();
    out.base_text_source = *base;
  }
  out.command = (*s)["command"].value_or(std::string("simulate"));
  if (out.command != "simulate" && out.command != "static" && out.command != "modes" && out.command != "synth")
    throw SweepError(where + ".command = \"" + out.command + "\" must be one of \"simulate\", \"static\", \"modes\", \"synth\"");
  const std::string combine = (*s)["combine"].value_or(std::string("grid"));
  if (combine != "grid" && combine != "zip")
    throw SweepError(where + ".combine = \"" + combine + "\" must be \"grid\" or \"zip\"");
  out.zip = combine == "zip";
  const toml::array* params = (*s)["parameter"].as_array();
  if (!params || params->empty()) throw SweepError(where + ": no [[sweep.parameter]]");
  for (std::size_t i = 0; i < params->size(); ++i) {
    const std::string pw = where + ".parameter[" + std::to_string(i) + "]";
    const toml::table* p = params->get(i)->as_table();
    if (!p) throw SweepError(pw + ": must be a table {key, values}");
    check_keys(*p, pw, {"key", "values"});
    Parameter par;
    par.key = (*p)["key"].value_or(std::string());
    if (par.key.empty()) throw SweepError(pw + ".key: required (a config key, e.g. \"integrator.dt\")");
    if (!liebeam::find_config_key(par.key))
      throw SweepError(pw + ".key = \"" + par.key + "\" is not a config key (liebeam keys lists them)");
    for (const auto& q : out.parameters)
      if (q.key == par.key) throw SweepError(pw + ".key = \"" + par.key + "\" is given twice");
    const toml::array* values = (*p)["values"].as_array();
    if (!values || values->empty()) throw SweepError(pw + ".values: a non-empty array is required");
    for (std::size_t j = 0; j < values->size(); ++j)
      par.values.push_back(toml_text(*values->get(j), pw + ".values[" + std::to_string(j) + "]"));
    out.parameters.push_back(std::move(par));
  }
  if (out.zip)
    for (const auto& p : out.parameters)
      if (p.values.size() != out.parameters[0].values.size())
        throw SweepError(where + ": combine = \"zip\" needs lists of one length (" + out.parameters[0].key + ": " +
                         std::to_string(out.parameters[0].values.size()) + ", " + p.key + ": " +
                         std::to_string(p.values.size()) + ")");
  return out;
}

/// The cases: per case, the index of each parameter's value.
std::vector<std::vector<std::size_t>> cases_of(const Sweep& s) {
  std::vector<std::vector<std::size_t>> cases;
  const std::size_t P = s.parameters.size();
  if (s.zip) {
    for (std::size_t j = 0; j < s.parameters[0].values.size(); ++j) cases.emplace_back(P, j);
    return cases;
  }
  std::vector<std::size_t> idx(P, 0);
  for (;;) {
    cases.push_back(idx);
    std::size_t k = P;
    while (k > 0 && ++idx[k - 1] == s.parameters[k - 1].values.size()) idx[--k] = 0;
    if (k == 0) break;
  }
  return cases;
}

// ------------------------------------------------------------ reading JSON back

/// A minimal JSON reader for the files liebeam itself writes (summary.json,
/// case.json): objects, arrays, numbers, strings, true/false/null.
struct Json {
  enum Kind { kNull, kBool, kNumber, kString, kArray, kObject } kind = kNull;
  double number = 0;
  bool boolean = false;
  std::string string;
  std::vector<Json> items;
  std::vector<std::pair<std::string, Json>> members;

  const Json* get(std::string_view k) const {
    for (const auto& [name, v] : members)
      if (name == k) return &v;
    return nullptr;
  }
};

struct JsonReader {
  std::string_view t;
  std::size_t i = 0;
  void ws() {
    while (i < t.size() && std::isspace(static_cast<unsigned char>(t[i]))) ++i;
  }
  bool eat(char c) {
    ws();
    if (i < t.size() && t[i] == c) {
      ++i;
      return true;
    }
    return false;
  }
  std::string str() {
    if (!eat('"')) throw std::runtime_error("JSON: string expected");
    std::string out;
    while (i < t.size() && t[i] != '"') {
      if (t[i] == '\\' && i + 1 < t.size()) {
        const char e = t[++i];
        if (e == 'n') out += '\n';
        else if (e == 't') out += '\t';
        else if (e == 'r') out += '\r';
        else if (e == 'u' && i + 4 < t.size()) {  // \u00XX only (liebeam escapes controls)
          out += static_cast<char>(std::stoi(std::string(t.substr(i + 1, 4)), nullptr, 16));
          i += 4;
        } else out += e;
        ++i;
      } else {
        out += t[i++];
      }
    }
    if (!eat('"')) throw std::runtime_error("JSON: unterminated string");
    return out;
  }
  Json value(int depth = 0) {
    if (depth > 64) throw std::runtime_error("JSON: nested too deep");
    ws();
    Json j;
    if (i >= t.size()) throw std::runtime_error("JSON: unexpected end");
    const char c = t[i];
    if (c == '{') {
      ++i;
      j.kind = Json::kObject;
      if (eat('}')) return j;
      do {
        std::string k = str();
        if (!eat(':')) throw std::runtime_error("JSON: ':' expected");
        j.members.emplace_back(std::move(k), value(depth + 1));
      } while (eat(','));
      if (!eat('}')) throw std::runtime_error("JSON: '}' expected");
    } else if (c == '[') {
      ++i;
      j.kind = Json::kArray;
      if (eat(']')) return j;
      do j.items.push_back(value(depth + 1));
      while (eat(','));
      if (!eat(']')) throw std::runtime_error("JSON: ']' expected");
    } else if (c == '"') {
      j.kind = Json::kString;
      j.string = str();
    } else if (t.substr(i, 4) == "true" || t.substr(i, 5) == "false") {
      j.kind = Json::kBool;
      j.boolean = t[i] == 't';
      i += j.boolean ? 4 : 5;
    } else if (t.substr(i, 4) == "null") {
      i += 4;
    } else {
      j.kind = Json::kNumber;
      std::size_t used = 0;
      j.number = std::stod(std::string(t.substr(i, 40)), &used);
      i += used;
    }
    return j;
  }
};

std::optional<Json> read_json(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  try {
    JsonReader r{text};
    return r.value();
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

std::optional<double> number_at(const Json* j, std::initializer_list<std::string_view> path) {
  for (std::string_view k : path) {
    if (!j || j->kind != Json::kObject) return std::nullopt;
    j = j->get(k);
  }
  if (!j || j->kind != Json::kNumber) return std::nullopt;
  return j->number;
}

// ------------------------------------------------------------ running the cases

/// The figures of one case (a row of the table); NaN: not available.
struct Row {
  int index = 0;
  std::string dir;
  std::vector<std::string> values;  ///< TOML text per parameter
  std::string status = "pending";   ///< ok | bad-input | solver-failure | error | crashed
  int exit_code = -1;
  std::string reason;
  double steps = NAN, energy_error = NAN, linear_change = NAN, angular_change = NAN,
         iterations = NAN, jacobians = NAN, subdivisions = NAN, wall = NAN, cpu = NAN;
};

/// Numbers of the table: (name, member); the same order in CSV and JSON.
const std::vector<std::pair<const char*, double Row::*>>& metrics() {
  static const std::vector<std::pair<const char*, double Row::*>> m = {
      {"steps", &Row::steps},
      {"energy_max_rel_error", &Row::energy_error},
      {"momentum_linear_max_abs_change", &Row::linear_change},
      {"momentum_angular_max_abs_change", &Row::angular_change},
      {"mean_iterations_per_step", &Row::iterations},
      {"jacobian_evaluations", &Row::jacobians},
      {"subdivisions", &Row::subdivisions},
      {"wall_seconds", &Row::wall},
      {"cpu_seconds", &Row::cpu}};
  return m;
}

/// One row as a JSON object (case.json, and each entry of sweep.json's cases).
void write_row(liebeam::JsonWriter& w, const Row& r, const Sweep& s, liebeam::JsonWriter::Layout layout) {
  w.begin_object(layout);
  w.member("case", r.index);
  w.member("dir", r.dir);
  w.key("parameters").begin_object(liebeam::JsonWriter::Layout::kInline);
  for (std::size_t p = 0; p < s.parameters.size(); ++p) w.member(s.parameters[p].key, cell_text(r.values[p]));
  w.end_object();
  w.member("status", r.status);
  w.member("exit_code", r.exit_code);
  w.member("reason", r.reason);
  for (const auto& [name, field] : metrics()) w.member(name, r.*field);
  w.end_object();
}

std::string row_json(const Row& r, const Sweep& s) {
  liebeam::JsonWriter w;
  write_row(w, r, s, liebeam::JsonWriter::Layout::kBlock);
  return w.str();
}

/// The row of case.json written by an earlier run (resume).
std::optional<Row> row_from(const Json& j, const Row& fresh) {
  const Json* st = j.get("status");
  const Json* code = j.get("exit_code");
  if (!st || st->kind != Json::kString || !code || code->kind != Json::kNumber) return std::nullopt;
  Row r = fresh;
  r.status = st->string;
  r.exit_code = static_cast<int>(code->number);
  if (const Json* why = j.get("reason"); why && why->kind == Json::kString) r.reason = why->string;
  for (const auto& [name, field] : metrics())
    if (auto x = number_at(&j, {name})) r.*field = *x;
  return r;
}

/// The last line of a file (a case's one-line error), without the prefix.
std::string last_line(const fs::path& p) {
  std::ifstream in(p);
  std::string line, last;
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  const std::string prefix = "liebeam: error: ";
  if (last.rfind(prefix, 0) == 0) last = last.substr(prefix.size());
  if (last.size() > 400) last = last.substr(0, 400) + "…";
  return last;
}

/// Fills the row from the case's exit and files.
void finish_row(Row* r, int wait_status, const rusage& ru, double wall, const fs::path& dir,
                const std::string& command) {
  r->wall = wall;
  r->cpu = static_cast<double>(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
           1e-6 * static_cast<double>(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
  if (WIFEXITED(wait_status)) {
    r->exit_code = WEXITSTATUS(wait_status);
    r->status = r->exit_code == kExitOk             ? "ok"
                : r->exit_code == kExitBadInput      ? "bad-input"
                : r->exit_code == kExitSolverFailure ? "solver-failure"
                                                     : "error";
    if (r->exit_code != kExitOk) r->reason = last_line(dir / "stderr.txt");
  } else {
    r->exit_code = -1;
    r->status = "crashed";
    r->reason = WIFSIGNALED(wait_status) ? "killed by signal " + std::to_string(WTERMSIG(wait_status)) +
                                               " (" + strsignal(WTERMSIG(wait_status)) + ")"
                                         : "ended abnormally";
  }
  if (command == "simulate") {
    if (auto j = read_json(dir / "summary.json")) {
      r->steps = number_at(&*j, {"steps"}).value_or(NAN);
      r->energy_error = number_at(&*j, {"energy", "max_rel_error"}).value_or(NAN);
      r->linear_change = number_at(&*j, {"momentum", "linear_max_abs_change"}).value_or(NAN);
      r->angular_change = number_at(&*j, {"momentum", "angular_max_abs_change"}).value_or(NAN);
      r->iterations = number_at(&*j, {"solver", "mean_iterations_per_step"}).value_or(NAN);
      r->jacobians = number_at(&*j, {"solver", "jacobian_evaluations"}).value_or(NAN);
      r->subdivisions = number_at(&*j, {"solver", "subdivisions"}).value_or(NAN);
    }
  }
}

std::string csv_cell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string out = "\"";
  for (char c : s) out += c == '"' ? std::string("\"\"") : std::string(1, c == '\n' ? ' ' : c);
  return out + "\"";
}

std::string table_csv(const Sweep& s, const std::vector<Row>& rows) {
  std::string out = "case";
  for (const auto& p : s.parameters) out += "," + csv_cell(p.key);
  out += ",status,exit_code,reason";
  for (const auto& [name, field] : metrics()) out += std::string(",") + name;
  out += ",dir\n";
  // Appended piece by piece (g++ 12 warns, wrongly, on "," + string chains).
  auto cell = [&out](const std::string& text) {
    out += ',';
    out += text;
  };
  for (const Row& r : rows) {
    out += std::to_string(r.index);
    for (const std::string& v : r.values) cell(csv_cell(cell_text(v)));
    cell(r.status);
    cell(std::to_string(r.exit_code));
    cell(csv_cell(r.reason));
    for (const auto& [name, field] : metrics())
      cell(std::isfinite(r.*field) ? liebeam::json_number(r.*field) : std::string());
    cell(r.dir);
    out += '\n';
  }
  return out;
}

std::string table_json(const Sweep& s, const std::vector<Row>& rows) {
  liebeam::JsonWriter w;
  w.begin_object();
  w.member("base", s.base_text_source);
  w.member("command", s.command);
  w.member("combine", s.zip ? "zip" : "grid");
  w.key("parameters").begin_array(liebeam::JsonWriter::Layout::kBlock);
  for (const auto& p : s.parameters) {
    w.begin_object(liebeam::JsonWriter::Layout::kInline);
    w.member("key", p.key);
    w.key("values").begin_array();
    for (const auto& v : p.values) w.value(cell_text(v));
    w.end_array();
    w.end_object();
  }
  w.end_array();
  w.key("cases").begin_array(liebeam::JsonWriter::Layout::kBlock);
  for (const Row& r : rows) write_row(w, r, s, liebeam::JsonWriter::Layout::kInline);
  w.end_array();
  w.end_object();
  return w.str();
}

/// What a sweep will do: its cases, their rows, those still to run.
struct Plan {
  Sweep sweep;
  fs::path out;
  std::string base;  ///< the config file every case reads
  std::vector<Row> rows;
  std::vector<std::size_t> pending;
  int resumed = 0;
};

/// Reads the sweep, prepares DIR (and DIR/base.toml for an example) and the
/// rows, resuming finished cases. Throws SweepError (exit 2) or
/// std::runtime_error (I/O, exit 1).
Plan make_plan(const SweepArgs& args) {
  Plan plan;
  plan.sweep = read_sweep(args.file);
  fs::path out = args.out.empty() ? fs::path(args.file).replace_extension("") : fs::path(args.out);
  if (out == fs::path(args.file)) out += ".out";
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out))
    throw SweepError(out.string() + ": cannot create the output folder (" + ec.message() + ")");
  plan.out = fs::absolute(out);
  plan.base = plan.sweep.base_path;
  if (plan.sweep.base_is_example) {
    plan.base = (plan.out / "base.toml").string();
    liebeam::write_text_file_atomically(plan.base, liebeam::example_config(plan.sweep.base_text_source));
  }
  const Sweep& sweep = plan.sweep;
  const auto cases = cases_of(sweep);
  plan.rows.resize(cases.size());
  char name[32];
  for (std::size_t c = 0; c < cases.size(); ++c) {
    Row& r = plan.rows[c];
    r.index = static_cast<int>(c);
    std::snprintf(name, sizeof name, "case-%03zu", c);
    r.dir = name;
    for (std::size_t p = 0; p < sweep.parameters.size(); ++p) r.values.push_back(sweep.parameters[p].values[cases[c][p]]);
    if (auto j = read_json(plan.out / r.dir / "case.json")) {
      // Resumed only if it was the same case (the same parameter values).
      const Json* params = j->get("parameters");
      bool same = params && params->kind == Json::kObject;
      for (std::size_t p = 0; same && p < sweep.parameters.size(); ++p) {
        const Json* v = params->get(sweep.parameters[p].key);
        same = v && v->kind == Json::kString && v->string == cell_text(r.values[p]);
      }
      if (same)
        if (auto old = row_from(*j, r)) {
          r = *old;
          ++plan.resumed;
          continue;
        }
    }
    plan.pending.push_back(c);
  }
  return plan;
}

/// Starts case r as a child process of `self` (its folder emptied first);
/// returns its pid, or −1 with *why.
pid_t start_case(const Plan& plan, const Row& r, const std::string& self, std::string* why) {
  const fs::path dir = plan.out / r.dir;
  std::error_code ec;
  fs::remove_all(dir, ec);
  fs::create_directories(dir, ec);
  if (ec) {
    *why = dir.string() + ": cannot create (" + ec.message() + ")";
    return -1;
  }
  std::vector<std::string> argv_s = {self, plan.sweep.command, plan.base};
  for (std::size_t p = 0; p < plan.sweep.parameters.size(); ++p) {
    argv_s.push_back("--set");
    argv_s.push_back(plan.sweep.parameters[p].key + "=" + r.values[p]);
  }
  argv_s.insert(argv_s.end(), {"--out", dir.string(), "--quiet"});
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  const std::string so = (dir / "stdout.txt").string(), se = (dir / "stderr.txt").string();
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid < 0) {
    *why = std::string("fork: ") + std::strerror(errno);
    return -1;
  }
  if (pid == 0) {  // the case
    const int fo = open(so.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int fe = open(se.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fo < 0 || fe < 0) _exit(kExitInternal);
    dup2(fo, STDOUT_FILENO);
    dup2(fe, STDERR_FILENO);
    execv(self.c_str(), argv.data());
    _exit(127);
  }
  return pid;
}

/// The case ended: its row from the exit and its files, written to case.json.
void end_case(const Plan& plan, Row* r, int status, const rusage& ru, double wall) {
  finish_row(r, status, ru, wall, plan.out / r->dir, plan.sweep.command);
  liebeam::write_text_file_atomically((plan.out / r->dir / "case.json").string(), row_json(*r, plan.sweep));
}

void report_case(const SweepArgs& args, const Row& r, std::size_t done, std::size_t total) {
  if (!args.quiet)
    std::fprintf(stderr, "liebeam: sweep: case %d (%zu/%zu) %s%s%s\n", r.index, done, total,
                 r.status.c_str(), r.reason.empty() ? "" : ": ", r.reason.c_str());
}

/// Runs the pending cases here, `jobs` at a time. Returns an I/O failure's
/// message (empty if none).
std::string run_local(Plan& plan, const SweepArgs& args, const std::string& self, int jobs) {
  struct Running {
    std::size_t c;
    std::chrono::steady_clock::time_point start;
  };
  std::map<pid_t, Running> running;
  std::size_t next = 0, done = 0;
  std::string why;
  while (done < plan.pending.size()) {
    while (running.size() < static_cast<std::size_t>(jobs) && next < plan.pending.size() && why.empty()) {
      const std::size_t c = plan.pending[next++];
      const pid_t pid = start_case(plan, plan.rows[c], self, &why);
      if (pid < 0) break;
      running[pid] = Running{c, std::chrono::steady_clock::now()};
    }
    if (running.empty()) break;  // a start failed and nothing runs
    int status = 0;
    rusage ru{};
    const pid_t pid = wait4(-1, &status, 0, &ru);
    if (pid < 0) {
      if (errno == EINTR) continue;
      why = std::string("wait: ") + std::strerror(errno);
      break;
    }
    const auto it = running.find(pid);
    if (it == running.end()) continue;
    const std::size_t c = it->second.c;
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - it->second.start).count();
    running.erase(it);
    try {
      end_case(plan, &plan.rows[c], status, ru, wall);
    } catch (const std::exception& e) {
      why = e.what();
    }
    report_case(args, plan.rows[c], ++done, plan.pending.size());
  }
  while (!running.empty()) {  // after an I/O failure: let the running cases end
    int status = 0;
    const pid_t pid = wait(&status);
    if (pid < 0 && errno != EINTR) break;
    running.erase(pid);
  }
  return why;
}

#ifdef LIEBEAM_HAVE_MPI
/// Runs one case here and waits for it (an MPI worker's).
std::string run_one(Plan& plan, std::size_t c, const std::string& self) {
  std::string why;
  const auto start = std::chrono::steady_clock::now();
  const pid_t pid = start_case(plan, plan.rows[c], self, &why);
  if (pid < 0) return why;
  int status = 0;
  rusage ru{};
  while (wait4(pid, &status, 0, &ru) < 0)
    if (errno != EINTR) return std::string("wait: ") + std::strerror(errno);
  try {
    end_case(plan, &plan.rows[c], status, ru,
             std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
  } catch (const std::exception& e) {
    return e.what();
  }
  return {};
}

/// Under mpirun (OpenMPI's, or a PMI launcher): its environment says so.
bool launched_by_mpi() {
  return std::getenv("OMPI_COMM_WORLD_SIZE") || std::getenv("PMI_SIZE") || std::getenv("PMIX_RANK");
}

constexpr int kTagDone = 1, kTagRow = 2, kTagWork = 3;

/// Rank 0 hands the pending cases out one at a time to ranks 1…P−1 as they
/// ask, and gathers their rows (case.json's text); the workers run them.
std::string run_mpi(Plan& plan, const SweepArgs& args, const std::string& self, int rank, int size) {
  if (rank == 0) {
    std::size_t next = 0, done = 0;
    int stopped = 0;
    std::string why;
    while (stopped < size - 1) {
      int finished = -1;
      MPI_Status st;
      MPI_Recv(&finished, 1, MPI_INT, MPI_ANY_SOURCE, kTagDone, MPI_COMM_WORLD, &st);
      const int worker = st.MPI_SOURCE;
      if (finished >= 0) {
        MPI_Status ps;
        MPI_Probe(worker, kTagRow, MPI_COMM_WORLD, &ps);
        int n = 0;
        MPI_Get_count(&ps, MPI_CHAR, &n);
        std::string text(static_cast<std::size_t>(n), '\0');
        MPI_Recv(text.data(), n, MPI_CHAR, worker, kTagRow, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
        Row& r = plan.rows[static_cast<std::size_t>(finished)];
        JsonReader reader{text};
        std::optional<Row> row;
        try {
          row = row_from(reader.value(), r);
        } catch (const std::exception&) {
        }
        if (row) r = *row;
        else why = "sweep: rank " + std::to_string(worker) + " sent an unreadable row for case " + std::to_string(finished);
        report_case(args, r, ++done, plan.pending.size());
      }
      int work = next < plan.pending.size() && why.empty() ? static_cast<int>(plan.pending[next++]) : -1;
      MPI_Send(&work, 1, MPI_INT, worker, kTagWork, MPI_COMM_WORLD);
      if (work < 0) ++stopped;
    }
    return why;
  }
  int finished = -1;
  std::string why;
  for (;;) {
    MPI_Send(&finished, 1, MPI_INT, 0, kTagDone, MPI_COMM_WORLD);
    if (finished >= 0) {
      std::string text = row_json(plan.rows[static_cast<std::size_t>(finished)], plan.sweep);
      MPI_Send(text.data(), static_cast<int>(text.size()), MPI_CHAR, 0, kTagRow, MPI_COMM_WORLD);
    }
    int work = -1;
    MPI_Recv(&work, 1, MPI_INT, 0, kTagWork, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (work < 0) return why;
    const std::string w = run_one(plan, static_cast<std::size_t>(work), self);
    if (!w.empty() && why.empty()) why = w;
    finished = work;
  }
}
#endif

}  // namespace

int run_sweep(const SweepArgs& args, const std::string& self) {
  if (args.jobs < 0) return error("--jobs " + std::to_string(args.jobs) + " violates jobs >= 0", kExitBadInput);
  const int jobs = args.jobs > 0 ? args.jobs : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  int rank = 0, size = 1;
#ifdef LIEBEAM_HAVE_MPI
  const bool mpi = launched_by_mpi();
  if (mpi) {
    MPI_Init(nullptr, nullptr);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &size);
  }
  struct Finalize {
    bool on;
    ~Finalize() {
      if (on) MPI_Finalize();
    }
  } finalize{mpi};
#endif
  SweepArgs quiet_args = args;
  if (rank != 0) quiet_args.quiet = true;  // rank 0 speaks for the sweep
  Plan plan;
  int code = kExitOk;
  std::string message;
  try {
    plan = make_plan(args);
  } catch (const SweepError& e) {
    code = kExitBadInput;
    message = e.what();
  } catch (const std::exception& e) {
    code = kExitInternal;
    message = e.what();
  }
#ifdef LIEBEAM_HAVE_MPI
  if (size > 1) {  // every rank must have its plan, or none goes on
    int worst = code;
    MPI_Allreduce(&code, &worst, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    if (worst != kExitOk && code == kExitOk) {
      code = worst;
      message = "sweep: another MPI rank could not prepare the sweep";
    }
  }
#endif
  if (code != kExitOk) return rank == 0 || size == 1 ? error(message, code) : code;
  if (!quiet_args.quiet) {
    char how[64];
    if (size > 1) std::snprintf(how, sizeof how, "on %d MPI ranks (%d workers)", size, size - 1);
    else std::snprintf(how, sizeof how, "%d at a time", jobs);
    std::fprintf(stderr, "liebeam: sweep: %zu cases (%s of %zu parameters), %zu to run, %d resumed, %s; output in %s\n",
                 plan.rows.size(), plan.sweep.zip ? "zip" : "grid", plan.sweep.parameters.size(),
                 plan.pending.size(), plan.resumed, how, plan.out.string().c_str());
  }
  std::string why;
#ifdef LIEBEAM_HAVE_MPI
  if (size > 1) why = run_mpi(plan, quiet_args, self, rank, size);
  else
#endif
    why = run_local(plan, quiet_args, self, jobs);
  if (rank != 0) return why.empty() ? kExitOk : error(why, kExitInternal);
  try {
    liebeam::write_text_file_atomically((plan.out / "sweep.csv").string(), table_csv(plan.sweep, plan.rows));
    liebeam::write_text_file_atomically((plan.out / "sweep.json").string(), table_json(plan.sweep, plan.rows));
  } catch (const std::exception& e) {
    return error(e.what(), kExitInternal);
  }
  if (!why.empty()) return error(why, kExitInternal);
  const auto failed = std::count_if(plan.rows.begin(), plan.rows.end(), [](const Row& r) { return r.status != "ok"; });
  if (!args.quiet)
    std::fprintf(stderr, "liebeam: sweep: %zu cases, %ld ok, %ld failed; table in %s/sweep.csv\n", plan.rows.size(),
                 static_cast<long>(plan.rows.size()) - static_cast<long>(failed), static_cast<long>(failed),
                 plan.out.string().c_str());
  return failed > 0 ? kExitSolverFailure : kExitOk;
}

}  // namespace liebeam_cli
