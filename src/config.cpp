/// @file config.cpp
/// TOML configuration → SimulationConfig (include/liebeam/config.hpp).
///
/// Every table and key is checked against a fixed schema (schema() below);
/// every value is type-checked, range-checked and must be finite; a key that
/// the chosen variant does not use (beam.radius with shape = "straight", say)
/// is an error, not silently ignored. Every error is one line,
/// "file:line:column: message naming the key", thrown as ConfigError.
///
/// The keys, their types, defaults, bounds and documentation are listed once,
/// in src/config_keys.cpp (config_keys()): the schema below is built from
/// that list, the readers take defaults and bounds from it (View::number_key,
/// integer_key, choice_key, vector_key, …), and docs/config.md is generated
/// from it (`liebeam keys`). What stays in the readers is what one key's
/// description cannot say: which keys go together or exclude each other,
/// and checks across keys (an arc's length against radius × angle). Names
/// are interface.

#include "liebeam/config.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <toml++/toml.h>

namespace liebeam {
namespace {

// ------------------------------------------------------------------ schema

/// The known tables and keys. kArrayOfTables: [[loads]], beam.nodes.
struct Schema {
  enum Kind { kValue, kTable, kArrayOfTables };
  Kind kind = kValue;
  std::vector<std::pair<std::string, Schema>> children;

  const Schema* find(std::string_view name) const {
    for (const auto& [k, s] : children)
      if (k == name) return &s;
    return nullptr;
  }
};

/// The schema of config_keys() (config_keys.cpp): tables, arrays of tables, values.
const Schema& schema() {
  static const Schema root = [] {
    Schema r;
    r.kind = Schema::kTable;
    for (const ConfigKey& key : config_keys()) {
      Schema* s = &r;
      std::string_view rest = key.path;
      for (;;) {
        const std::size_t dot = rest.find('.');
        const std::string part(rest.substr(0, dot));
        Schema* child = nullptr;
        for (auto& [k, c] : s->children)
          if (k == part) child = &c;
        if (!child) {
          s->children.emplace_back(part, Schema{});
          child = &s->children.back().second;
          child->kind = Schema::kTable;  // until its own entry says otherwise
        }
        if (dot == std::string_view::npos) {
          child->kind = key.type == ConfigKey::Type::kTable    ? Schema::kTable
                        : key.type == ConfigKey::Type::kTables ? Schema::kArrayOfTables
                                                               : Schema::kValue;
          break;
        }
        s = child;
        rest = rest.substr(dot + 1);
      }
    }
    return r;
  }();
  return root;
}

/// Optimal-string-alignment distance (Levenshtein + adjacent transposition),
/// case-insensitive: "lenght" → "length" is 1.
int edit_distance(std::string_view a, std::string_view b) {
  const auto low = [](char c) {
    return static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  };
  const size_t n = a.size(), m = b.size();
  std::vector<std::vector<int>> d(n + 1, std::vector<int>(m + 1));
  for (size_t i = 0; i <= n; ++i) d[i][0] = static_cast<int>(i);
  for (size_t j = 0; j <= m; ++j) d[0][j] = static_cast<int>(j);
  for (size_t i = 1; i <= n; ++i)
    for (size_t j = 1; j <= m; ++j) {
      const int cost = low(a[i - 1]) == low(b[j - 1]) ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && low(a[i - 1]) == low(b[j - 2]) && low(a[i - 2]) == low(b[j - 1]))
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  return d[n][m];
}

void all_paths(const Schema& s, const std::string& prefix,
               std::vector<std::pair<std::string, std::string>>* out) {
  for (const auto& [k, c] : s.children) {
    const std::string p = prefix.empty() ? k : prefix + "." + k;
    out->emplace_back(k, p);
    if (c.kind == Schema::kTable) all_paths(c, p, out);
  }
}

/// " (did you mean 'beam.length'?)" or "".
std::string suggestion(const Schema& parent, const std::string& parent_path,
                       std::string_view name) {
  const auto join = [&](const std::string& k) {
    return parent_path.empty() ? k : parent_path + "." + k;
  };
  const int limit = name.size() <= 3 ? 1 : 2;
  int best = limit + 1;
  std::string best_key;
  for (const auto& [k, c] : parent.children) {
    // Lengths that differ by more than the limit cannot be within it: the
    // quadratic distance is only computed for keys of a like length (a
    // 100 kB key took 21 s).
    if (std::abs(static_cast<long>(name.size()) - static_cast<long>(k.size())) > limit) continue;
    const int d = edit_distance(name, k);
    if (d < best) {
      best = d;
      best_key = join(k);
    }
  }
  if (best_key.empty()) {
    // The same key in another table ("beam.dt" → "integrator.dt").
    std::vector<std::pair<std::string, std::string>> paths;
    all_paths(schema(), "", &paths);
    for (const auto& [leaf, path] : paths)
      if (leaf.size() == name.size() && edit_distance(name, leaf) == 0) {
        best_key = path;
        break;
      }
  }
  return best_key.empty() ? std::string() : " (did you mean '" + best_key + "'?)";
}

// ------------------------------------------------------------------ messages

std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r' || c == '\t') c = ' ';
  return s;
}

/// Messages quote what the user wrote; a 10 MB value must not become a 10 MB
/// line. Longer messages keep their start and their end (where the rule is).
constexpr std::size_t kMaxMessage = 600;

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  std::string m = one_line(where.empty() ? what : where + ": " + what);
  if (m.size() > kMaxMessage) {
    // Cut between UTF-8 characters (not before a continuation byte).
    auto boundary = [&m](std::size_t i) {
      while (i > 0 && (static_cast<unsigned char>(m[i]) & 0xC0) == 0x80) --i;
      return i;
    };
    const std::size_t head = boundary(kMaxMessage - 200), tail = boundary(m.size() - 190);
    m = m.substr(0, head) + " […" + std::to_string(tail - head) + " bytes…] " + m.substr(tail);
  }
  throw ConfigError(m);
}

std::string number_text(double x) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, x);
  return std::string(buf, r.ptr);
}

/// TOML basic-string literal of s (always parses back to s).
std::string toml_quote(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (u < 0x20 || u == 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04X", u);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

/// A value as it would be written in TOML (short).
std::string show(const toml::node& n) {
  if (const auto* s = n.as_string()) return toml_quote(s->get());
  if (const auto* i = n.as_integer()) return std::to_string(i->get());
  if (const auto* f = n.as_floating_point()) return number_text(f->get());
  if (const auto* b = n.as_boolean()) return b->get() ? "true" : "false";
  if (const auto* a = n.as_array()) {
    std::string out = "[";
    for (size_t i = 0; i < a->size(); ++i) {
      if (i) out += ", ";
      out += show(*a->get(i));
      if (out.size() > 60) return out + ", ...]";
    }
    return out + "]";
  }
  if (n.is_table()) return "{...}";
  std::ostringstream os;  // dates and times
  n.visit([&os](const auto& v) { os << v; });
  return one_line(os.str());
}

std::string show_vector(const Vector3& v) {
  std::string out = "[";
  for (int i = 0; i < 3; ++i) {
    if (i) out += ", ";
    out += number_text(v[i]);
  }
  out += ']';
  return out;
}

// ------------------------------------------------------------------ reading

struct Context {
  std::string source;                  ///< file name or "<example>"
  std::set<const toml::node*> used;    ///< every value that was read
  ConfigUse use = ConfigUse::kSimulate;  ///< kStatic: integrator.duration optional
};

/// Where a source region is: "file:line:col", or "--set key=value" for a
/// value that came from an override (empty if unknown).
std::string location(const toml::source_region& src) {
  if (!src.path || src.path->empty()) return {};
  const std::string& p = *src.path;
  if (p.rfind("--set ", 0) == 0) return p;
  if (src.begin.line == 0) return p;
  return p + ":" + std::to_string(src.begin.line) + ":" + std::to_string(src.begin.column);
}

bool from_override(const toml::node& n) {
  return n.source().path && n.source().path->rfind("--set ", 0) == 0;
}

/// A table (possibly absent) with its dotted path, and typed, checked
/// accessors that name the key in every message.
class View {
 public:
  View(const toml::table* t, std::string path, Context* ctx, std::string fallback_where)
      : t_(t), path_(std::move(path)), ctx_(ctx), fallback_(std::move(fallback_where)) {}

  bool present() const { return t_ != nullptr; }
  bool has(std::string_view k) const { return t_ && t_->contains(k); }
  const std::string& path() const { return path_; }
  std::string key(std::string_view k) const {
    return path_.empty() ? std::string(k) : path_ + "." + std::string(k);
  }

  /// Location of this table (its header), else of the config.
  std::string where() const {
    if (t_) {
      const std::string w = location(t_->source());
      if (!w.empty()) return w;
    }
    return fallback_.empty() ? ctx_->source : fallback_;
  }
  /// Location of key k: an override names itself; otherwise the key's line.
  std::string where(std::string_view k) const {
    if (!t_) return where();
    const auto it = t_->find(k);
    if (it == t_->end()) return where();
    if (from_override(it->second)) return location(it->second.source());
    std::string w = location(it->first.source());
    if (w.empty()) w = location(it->second.source());
    return w.empty() ? where() : w;
  }

  const toml::node* find(std::string_view k) const {
    if (!t_) return nullptr;
    const toml::node* n = t_->get(k);
    if (n) ctx_->used.insert(n);
    return n;
  }

  [[noreturn]] void fail_key(std::string_view k, const std::string& what) const {
    fail(where(k), what);
  }
  [[noreturn]] void missing(std::string_view k, const std::string& note = "") const {
    fail(where(), "missing key '" + key(k) + "'" + note);
  }
  [[noreturn]] void violates(std::string_view k, const std::string& constraint) const {
    const toml::node* n = find(k);
    fail_key(k, key(k) + " = " + (n ? show(*n) : std::string("?")) + " violates " + constraint);
  }
  [[noreturn]] void wrong_type(std::string_view k, const char* expected) const {
    fail_key(k, key(k) + " = " + show(*find(k)) + " must be " + expected);
  }
  [[noreturn]] void unused(std::string_view k, const std::string& why) const {
    fail_key(k, "key '" + key(k) + "' " + why);
  }

  /// Keys of this table that must not be present here (with the reason).
  void forbid(std::initializer_list<const char*> keys, const std::string& why) const {
    for (const char* k : keys)
      if (has(k)) unused(k, why);
  }

  static std::optional<double> as_number(const toml::node& n) {
    if (const auto* i = n.as_integer()) return static_cast<double>(i->get());
    if (const auto* f = n.as_floating_point()) return f->get();
    return std::nullopt;
  }

  std::optional<double> opt_number(std::string_view k) const {
    const toml::node* n = find(k);
    if (!n) return std::nullopt;
    const auto v = as_number(*n);
    if (!v) wrong_type(k, "a number");
    if (!std::isfinite(*v)) wrong_type(k, "finite");
    return v;
  }

  std::optional<long> opt_integer(std::string_view k) const {
    const toml::node* n = find(k);
    if (!n) return std::nullopt;
    const auto* i = n->as_integer();
    if (!i) wrong_type(k, "an integer");
    return static_cast<long>(i->get());
  }

  std::optional<std::string> opt_string(std::string_view k) const {
    const toml::node* n = find(k);
    if (!n) return std::nullopt;
    const auto* s = n->as_string();
    if (!s) wrong_type(k, "a string");
    return s->get();
  }
  /// One of `choices`; `def` when absent (required when def is empty).
  std::string choice(std::string_view k, const char* def,
                     std::initializer_list<const char*> choices) const {
    const auto v = opt_string(k);
    if (!v) {
      if (!def) missing(k);
      return def;
    }
    for (const char* c : choices)
      if (*v == c) return *v;
    std::string list;
    for (const char* c : choices) list += (list.empty() ? "" : ", ") + toml_quote(c);
    fail_key(k, key(k) + " = " + toml_quote(*v) + " must be one of " + list);
  }

  bool boolean_or(std::string_view k, bool def) const {
    const toml::node* n = find(k);
    if (!n) return def;
    const auto* b = n->as_boolean();
    if (!b) wrong_type(k, "a boolean (true or false)");
    return b->get();
  }

  /// An array of numbers (all finite), of size `size` if size ≥ 0.
  std::optional<std::vector<double>> opt_numbers(std::string_view k, int size = -1) const {
    const toml::node* n = find(k);
    if (!n) return std::nullopt;
    return numbers_of(*n, k, size);
  }
  std::vector<double> numbers_of(const toml::node& n, std::string_view k, int size,
                                 const std::string& label = "") const {
    const std::string name = label.empty() ? key(k) : label;
    const std::string expected = size >= 0 ? "an array of " + std::to_string(size) + " numbers"
                                           : std::string("an array of numbers");
    const auto* a = n.as_array();
    if (!a || (size >= 0 && static_cast<int>(a->size()) != size))
      fail_key(k, name + " = " + show(n) + " must be " + expected);
    std::vector<double> out;
    for (const toml::node& e : *a) {
      const auto v = as_number(e);
      if (!v) fail_key(k, name + " = " + show(n) + " must be " + expected);
      if (!std::isfinite(*v)) fail_key(k, name + " = " + show(n) + " must be finite");
      out.push_back(*v);
    }
    return out;
  }
  std::optional<Vector3> opt_vec3(std::string_view k) const {
    const auto v = opt_numbers(k, 3);
    if (!v) return std::nullopt;
    return Vector3((*v)[0], (*v)[1], (*v)[2]);
  }
  Vector3 vec3_or(std::string_view k, const Vector3& def) const {
    return opt_vec3(k).value_or(def);
  }

  // ---- keys described in config_keys(): default and bounds from there

  /// The description of key k of this table (an entry "a[i]" of an array of
  /// tables is described as "a").
  const ConfigKey& spec(std::string_view k) const {
    std::string p = key(k);
    for (std::size_t b; (b = p.find('[')) != std::string::npos;) p.erase(b, p.find(']', b) - b + 1);
    const ConfigKey* c = find_config_key(p);
    if (!c) throw std::logic_error("config key '" + p + "' is not described in config_keys()");
    return *c;
  }
  /// The default of k as a TOML node (null when k has none).
  static toml::table parsed_default(const ConfigKey& c) {
    const std::string text = "x = " + std::string(c.default_value);
    return toml::parse(std::string_view(text), std::string_view("config_keys()"));
  }
  /// A number or integer key: its value, else its default (missing when it
  /// has none), checked against its bounds.
  double number_key(std::string_view k) const {
    const ConfigKey& c = spec(k);
    std::optional<double> v;
    if (c.type != ConfigKey::Type::kInteger) {
      v = opt_number(k);
    } else if (const auto i = opt_integer(k)) {
      v = static_cast<double>(*i);
    }
    if (!v) {
      if (c.default_value.empty()) missing(k);
      v = as_number(*parsed_default(c).get("x"));
    }
    const bool below = c.min_open ? !(*v > c.min) : !(*v >= c.min);
    const bool above = c.max_open ? !(*v < c.max) : !(*v <= c.max);
    if (below || above) violates(k, bound_text(c, k));
    return *v;
  }
  long integer_key(std::string_view k) const { return static_cast<long>(number_key(k)); }
  /// A boolean key, else its default (missing when it has none).
  bool boolean_key(std::string_view k) const {
    const ConfigKey& c = spec(k);
    if (has(k)) return boolean_or(k, false);  // the value, type-checked
    if (c.default_value.empty()) missing(k);
    return parsed_default(c).get("x")->value_or(false);
  }
  /// A choice key: one of its values; its default when absent.
  std::string choice_key(std::string_view k) const {
    const ConfigKey& c = spec(k);
    const std::vector<std::string_view> choices = c.choices();
    const auto v = opt_string(k);
    if (!v) {
      if (c.default_value.empty()) missing(k);
      return std::string(*parsed_default(c).get("x")->value<std::string>());
    }
    for (const std::string_view choice : choices)
      if (*v == choice) return *v;
    std::string list;
    for (const std::string_view choice : choices) list += (list.empty() ? "" : ", ") + toml_quote(choice);
    fail_key(k, key(k) + " = " + toml_quote(*v) + " must be one of " + list);
  }
  /// A string key, else its default.
  std::string string_key(std::string_view k) const {
    const ConfigKey& c = spec(k);
    if (const auto v = opt_string(k)) return *v;
    if (c.default_value.empty()) missing(k);
    return std::string(*parsed_default(c).get("x")->value<std::string>());
  }
  /// A number key that has no default: its value if present (checked
  /// against its bounds), else none.
  std::optional<double> opt_number_key(std::string_view k) const {
    if (!has(k)) return std::nullopt;
    return number_key(k);
  }
  /// A 3-vector key: its value, else its default (missing when it has none).
  Vector3 vector_key(std::string_view k) const {
    const ConfigKey& c = spec(k);
    if (const auto v = opt_vec3(k)) return *v;
    if (c.default_value.empty()) missing(k);
    const auto d = numbers_of(*parsed_default(c).get("x"), k, 3);
    return Vector3(d[0], d[1], d[2]);
  }
  /// A direction key: vector_key with non-zero norm, normalised.
  Vector3 direction_key(std::string_view k) const {
    const Vector3 v = vector_key(k);
    if (!(v.norm() > 0)) violates(k, "|" + std::string(k) + "| > 0");
    return v.normalized();
  }
  /// "0 < tolerance < 1", "dt > 0", "1 ≤ every ≤ 1000000000000".
  static std::string bound_text(const ConfigKey& c, std::string_view k) {
    const auto num = [&](double x) {
      return c.type == ConfigKey::Type::kInteger ? std::to_string(static_cast<long long>(x))
                                                 : number_text(x);
    };
    const bool lo = std::isfinite(c.min), hi = std::isfinite(c.max);
    if (lo && hi) return num(c.min) + (c.min_open ? " < " : " ≤ ") + std::string(k) +
                         (c.max_open ? " < " : " ≤ ") + num(c.max);
    if (lo) return std::string(k) + (c.min_open ? " > " : " ≥ ") + num(c.min);
    if (hi) return std::string(k) + (c.max_open ? " < " : " ≤ ") + num(c.max);
    return std::string(k) + " in range";
  }

  View table(std::string_view k) const {
    const toml::node* n = t_ ? t_->get(k) : nullptr;
    if (n && !n->is_table()) wrong_type(k, "a table");
    return View(n ? n->as_table() : nullptr, key(k), ctx_, where(k));
  }
  /// Array of tables (schema-checked already): entries as views "path[i]".
  std::vector<View> tables(std::string_view k) const {
    std::vector<View> out;
    const toml::node* n = t_ ? t_->get(k) : nullptr;
    if (!n) return out;
    const auto* a = n->as_array();
    for (size_t i = 0; i < a->size(); ++i) {
      const toml::table* t = a->get(i)->as_table();
      out.emplace_back(t, key(k) + "[" + std::to_string(i) + "]", ctx_, where(k));
    }
    return out;
  }

 private:
  const toml::table* t_;
  std::string path_;
  Context* ctx_;
  std::string fallback_;
};

/// Unknown keys and mis-typed tables, recursively.
void check_keys(const toml::table& t, const Schema& s, const std::string& path, Context* ctx) {
  View view(&t, path, ctx, "");
  for (const auto& [k, node] : t) {
    const std::string name(k.str());
    const Schema* c = s.find(name);
    if (!c) view.fail_key(name, "unknown key '" + view.key(name) + "'" + suggestion(s, path, name));
    if (c->kind == Schema::kTable) {
      if (!node.is_table()) view.wrong_type(name, "a table");
      check_keys(*node.as_table(), *c, view.key(name), ctx);
    } else if (c->kind == Schema::kArrayOfTables) {
      const auto* a = node.as_array();
      if (!a || (!a->empty() && !a->is_array_of_tables()))
        view.fail_key(name, view.key(name) + " must be an array of tables ([[" + view.key(name) +
                                "]] or [{...}, ...])");
      for (size_t i = 0; i < a->size(); ++i)
        check_keys(*a->get(i)->as_table(), *c, view.key(name) + "[" + std::to_string(i) + "]",
                   ctx);
    } else if (node.is_table()) {
      view.wrong_type(name, "a value, not a table");
    }
  }
}

/// Backstop: every value present must have been read.
void check_used(const toml::table& t, const Schema& s, const std::string& path,
                Context* ctx) {
  View view(&t, path, ctx, "");
  for (const auto& [k, node] : t) {
    const std::string name(k.str());
    const Schema* c = s.find(name);
    if (c->kind == Schema::kTable) {
      check_used(*node.as_table(), *c, view.key(name), ctx);
    } else if (c->kind == Schema::kArrayOfTables) {
      const auto* a = node.as_array();
      for (size_t i = 0; i < a->size(); ++i)
        check_used(*a->get(i)->as_table(), *c, view.key(name) + "[" + std::to_string(i) + "]",
                   ctx);
    } else if (!ctx->used.count(&node)) {
      view.unused(name, "is not used by this configuration");
    }
  }
}

/// The inputs of extreme magnitude of the config being built (build()).
thread_local const std::vector<std::string>* t_extreme_inputs = nullptr;

/// Runs a library validate() and turns std::invalid_argument into ConfigError.
/// Its rules are on derived quantities (GJ, a load vector, …): the message
/// then also names the inputs of extreme magnitude that may have made them.
template <typename F>
void library_check(const std::string& where, F&& f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    fail(where, e.what() + (t_extreme_inputs ? extreme_inputs_hint(*t_extreme_inputs) : ""));
  }
}

/// "key = value" of every number in the tree with |x| ≥ kExtremeHigh or
/// 0 < |x| ≤ kExtremeLow (arrays as key[i]).
void collect_extreme(const toml::node& n, const std::string& key, std::vector<std::string>* out) {
  if (const auto* t = n.as_table()) {
    for (auto&& [k, v] : *t)
      collect_extreme(v, key.empty() ? std::string(k.str()) : key + "." + std::string(k.str()), out);
  } else if (const auto* a = n.as_array()) {
    for (std::size_t i = 0; i < a->size(); ++i)
      collect_extreme(*a->get(i), key + "[" + std::to_string(i) + "]", out);
  } else if (auto x = n.value<double>(); x && n.is_number()) {
    const double m = std::abs(*x);
    if (m >= kExtremeHigh || (m > 0 && m <= kExtremeLow))
      out->push_back(key + " = " + number_text(*x));
  }
}

// ------------------------------------------------------------------ overrides

bool is_bare_key(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-';
  });
}

std::string trim(std::string_view s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string_view::npos) return {};
  const auto e = s.find_last_not_of(" \t");
  return std::string(s.substr(b, e - b + 1));
}

/// Limits checked before toml++ parses a text: its parser recurses once per
/// level of nesting and overflowed the stack on a key nested 100 000 deep.
/// A config nests a few levels; 64 leaves room for any real one.
constexpr int kMaxConfigNesting = 64;
constexpr std::size_t kMaxConfigBytes = std::size_t(16) << 20;  ///< 16 MiB

/// Refuses TOML text nested deeper than kMaxConfigNesting: the segments of
/// one dotted key or table header (its '.' outside strings that are not a
/// number's digit.digit) and the depth of [ and {. Strings (basic, literal,
/// multi-line) and comments are skipped.
void check_nesting(std::string_view text, const std::string& source) {
  int depth = 0, line = 1, dots = 0;
  auto too_deep = [&](const char* what) {
    fail(source + ":" + std::to_string(line),
         std::string(what) + " nested deeper than " + std::to_string(kMaxConfigNesting) +
             " levels (the limit of a config)");
  };
  auto digit = [&](std::size_t k) { return k < text.size() && text[k] >= '0' && text[k] <= '9'; };
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n') {
      ++line;
      dots = 0;
    } else if (c == '#') {  // comment: to the end of the line
      while (i + 1 < text.size() && text[i + 1] != '\n') ++i;
    } else if (c == '"' || c == '\'') {
      const bool multi = text.substr(i, 3) == std::string(3, c);
      const std::size_t width = multi ? 3 : 1;
      std::size_t j = i + width;
      for (; j < text.size(); ++j) {
        if (c == '"' && text[j] == '\\') {
          ++j;
          continue;
        }
        if (text[j] == '\n') {
          if (!multi) break;  // toml++ reports the unterminated string
          ++line;
        }
        if (text.substr(j, width) == text.substr(i, width)) break;
      }
      i = std::min(j + width, text.size()) - 1;
    } else if (c == '.') {
      if (!(i > 0 && digit(i - 1) && digit(i + 1)) && ++dots >= kMaxConfigNesting) too_deep("a key");
    } else if (c == '=' || c == ',') {
      dots = 0;
    } else if (c == '[' || c == '{') {
      dots = 0;
      if (++depth > kMaxConfigNesting) too_deep("a value or table");
    } else if ((c == ']' || c == '}') && depth > 0) {
      --depth;
    }
  }
}

/// Applies "a.b.c=value" to root. The value is parsed as a TOML value
/// ("x = " + value); if that fails it is taken as a string.
void apply_override(toml::table& root, const std::string& spec) {
  const std::string origin = "--set " + spec;
  const auto eq = spec.find('=');
  if (eq == std::string::npos) fail(origin, "expected key=value");
  const std::string key = trim(std::string_view(spec).substr(0, eq));
  const std::string value = trim(std::string_view(spec).substr(eq + 1));
  check_nesting(spec, origin);

  std::vector<std::string> parts;
  for (size_t b = 0;;) {
    const size_t e = key.find('.', b);
    parts.push_back(key.substr(b, e == std::string::npos ? std::string::npos : e - b));
    if (e == std::string::npos) break;
    b = e + 1;
  }
  for (const auto& p : parts)
    if (!is_bare_key(p)) fail(origin, "'" + key + "' is not a dotted key path (a.b.c)");

  // Check the path against the schema first: an unknown key is an error.
  const Schema* s = &schema();
  std::string path;
  for (const auto& p : parts) {
    if (s->kind == Schema::kArrayOfTables)
      fail(origin, "--set cannot address entries of '" + path +
                       "' (an array of tables); replace the whole list instead, e.g. --set '" +
                       path + "=[{...}, ...]'");
    if (s->kind == Schema::kValue) fail(origin, "'" + path + "' is a value, not a table");
    const Schema* c = s->find(p);
    const std::string next = path.empty() ? p : path + "." + p;
    if (!c) fail(origin, "unknown key '" + next + "'" + suggestion(*s, path, p));
    s = c;
    path = next;
  }

  toml::table parsed;
  bool ok = false;
  try {
    parsed = toml::parse("x = " + value, origin);
    ok = parsed.size() == 1 && parsed.contains("x");
  } catch (const toml::parse_error&) {
  }
  if (!ok) parsed = toml::parse("x = " + toml_quote(value), origin);

  toml::table* t = &root;
  for (size_t i = 0; i + 1 < parts.size(); ++i) {
    toml::node* n = t->get(parts[i]);
    if (!n) n = &t->insert(parts[i], toml::table{}).first->second;
    if (!n->is_table()) fail(origin, "'" + parts[i] + "' is not a table in the config");
    t = n->as_table();
  }
  t->insert_or_assign(parts.back(), std::move(*parsed.get("x")));
}

// ------------------------------------------------------------------ building

ReferenceShape read_shape(const View& beam) {
  const std::string shape = beam.choice_key("shape");
  if (shape == "nodes") {
    beam.forbid({"length", "elements", "origin", "direction", "radius", "angle_deg", "tangent",
                 "toward_center"},
                "is not used with beam.shape = \"nodes\" (the node list defines the shape)");
    if (!beam.has("nodes")) beam.missing("nodes", " (required with beam.shape = \"nodes\")");
    beam.find("nodes");
    const std::vector<View> nodes = beam.tables("nodes");
    if (nodes.size() < 2)
      beam.fail_key("nodes", "beam.nodes must list at least 2 nodes (has " +
                                 std::to_string(nodes.size()) + ")");
    std::vector<Se3> poses;
    for (size_t i = 0; i < nodes.size(); ++i) {
      const View& n = nodes[i];
      const Vector3 r = n.vector_key("position");
      const Vector3 theta = n.vector_key("rotation_vector");
      if (i > 0 && !((r - poses.back().r).norm() > 0))
        n.fail_key("position", n.key("position") + " = " + show_vector(r) +
                                   " coincides with the previous node (element length 0)");
      poses.emplace_back(so3_exp<double>(theta), r);
    }
    return ReferenceShape::from_poses(std::move(poses));
  }

  beam.forbid({"nodes"}, "is only used with beam.shape = \"nodes\"");
  const int elements = static_cast<int>(beam.integer_key("elements"));
  const Vector3 origin = beam.vector_key("origin");

  if (shape == "straight") {
    beam.forbid({"radius", "angle_deg", "tangent", "toward_center"},
                "is only used with beam.shape = \"arc\"");
    const double length = beam.number_key("length");
    const Vector3 direction = beam.direction_key("direction");
    return ReferenceShape::straight(origin, direction, length, elements);
  }

  // Arc: any two of length, radius, angle_deg (all three must agree).
  beam.forbid({"direction"}, "is not used with beam.shape = \"arc\" (use beam.tangent)");
  const auto length = beam.opt_number_key("length");
  const auto radius = beam.opt_number_key("radius");
  const auto angle_deg = beam.opt_number_key("angle_deg");
  const int given = (length ? 1 : 0) + (radius ? 1 : 0) + (angle_deg ? 1 : 0);
  if (given < 2)
    fail(beam.where(), std::string("missing key '") +
                           (radius ? (length ? "beam.angle_deg" : "beam.length")
                                   : "beam.radius") +
                           "': an arc needs two of beam.length, beam.radius, beam.angle_deg");
  constexpr double kDeg = std::numbers::pi / 180;
  double rho = 0, phi = 0;
  if (radius && angle_deg) {
    rho = *radius;
    phi = *angle_deg * kDeg;
    if (length && std::abs(*length - rho * phi) > 1e-9 * *length)
      beam.fail_key("length", "beam.length = " + number_text(*length) +
                                  " does not match beam.radius × beam.angle_deg = " +
                                  number_text(rho * phi) + " (give two of the three)");
  } else if (radius) {
    rho = *radius;
    phi = *length / rho;
    if (phi > 2 * std::numbers::pi)
      beam.fail_key("length", "beam.length / beam.radius = " + number_text(phi / kDeg) +
                                  "° violates angle ≤ 360°");
  } else {
    phi = *angle_deg * kDeg;
    rho = *length / phi;
  }
  const Vector3 tangent = beam.direction_key("tangent");
  // Default: E₂ of the smallest rotation taking E₁ to the tangent.
  const Vector3 default_normal =
      Eigen::Quaterniond::FromTwoVectors(Vector3::UnitX(), tangent).toRotationMatrix().col(1);
  const Vector3 normal = beam.vec3_or("toward_center", default_normal);
  if (!(tangent.cross(normal).norm() > 1e-9 * normal.norm()))
    beam.violates("toward_center", "toward_center not parallel to beam.tangent " +
                                       show_vector(tangent));
  return ReferenceShape::arc(origin, tangent, normal, rho, phi, elements);
}

/// [beam.section] or [string.section]: Section from type and its keys.
Section read_section(const View& section) {
  const std::string type = section.choice_key("type");
  const std::string why = "is not used by " + section.key("type") + " = " + toml_quote(type);
  if (type == "circle") {
    section.forbid({"width", "height", "area", "I2", "I3", "torsion_constant"}, why);
    return Section::circle(section.number_key("radius"));
  }
  if (type == "rectangle") {
    section.forbid({"radius", "area", "I2", "I3", "torsion_constant"}, why);
    const double b = section.number_key("width");
    return Section::rectangle(b, section.number_key("height"));
  }
  section.forbid({"radius", "width", "height"}, why);
  const double A = section.number_key("area");
  const double I2 = section.number_key("I2");
  const double I3 = section.number_key("I3");
  return Section::explicit_values(A, I2, I3, section.opt_number_key("torsion_constant"));
}

/// [beam.material] or the material keys of [string]: density, young,
/// shear_modulus | poisson (exactly one), shear_coefficient = 1.
Material read_material(const View& material) {
  const double rho = material.number_key("density");
  const double E = material.number_key("young");
  const double kappa = material.number_key("shear_coefficient");
  const bool has_G = material.has("shear_modulus"), has_nu = material.has("poisson");
  if (has_G && has_nu)
    material.fail_key("poisson", material.key("shear_modulus") + " and " +
                                     material.key("poisson") + " are mutually exclusive (give one)");
  if (!has_G && !has_nu)
    material.missing("shear_modulus", " (or '" + material.key("poisson") + "')");
  if (has_G) {
    Material m;
    m.density = rho;
    m.young = E;
    m.shear = material.number_key("shear_modulus");
    m.shear_coefficient = kappa;
    return m;
  }
  const double nu = material.number_key("poisson");
  return Material::from_poisson(rho, E, nu, kappa);
}

BeamProperties read_properties(const View& beam) {
  const View section = beam.table("section"), material = beam.table("material");
  const View stiffness = beam.table("stiffness"), inertia = beam.table("inertia");
  const bool geometric = section.present() || material.present();
  const bool direct = stiffness.present() || inertia.present();
  if (geometric && direct) {
    const View& second = stiffness.present() ? stiffness : inertia;
    fail(second.where(), "[" + second.path() +
                             "] cannot be combined with [beam.section]/[beam.material]: give "
                             "either section + material or stiffness + inertia");
  }
  if (!geometric && !direct)
    fail(beam.where(), "missing [beam.section] + [beam.material] or [beam.stiffness] + "
                       "[beam.inertia]");

  BeamProperties p;
  if (geometric) {
    if (!section.present())
      fail(material.where(), "missing table [beam.section] (required with [beam.material])");
    if (!material.present())
      fail(section.where(), "missing table [beam.material] (required with [beam.section])");
    const Section sec = read_section(section);  // section errors first, then material
    const Material mat = read_material(material);
    library_check(section.where(), [&] { p = BeamProperties::from_section(sec, mat); });
  } else {
    if (!stiffness.present())
      fail(inertia.where(), "missing table [beam.stiffness] (required with [beam.inertia])");
    if (!inertia.present())
      fail(stiffness.where(), "missing table [beam.inertia] (required with [beam.stiffness])");
    // EI (GA) for both axes, or EI2/EI3 (GA2/GA3) per axis.
    const auto per_axis = [&](const char* both, const char* k2, const char* k3) {
      const auto v = stiffness.opt_number_key(both);
      const auto v2 = stiffness.opt_number_key(k2);
      const auto v3 = stiffness.opt_number_key(k3);
      if (v && v2 && v3)
        stiffness.unused(both, std::string("is unused when both ") + stiffness.key(k2) +
                                   " and " + stiffness.key(k3) + " are given");
      if (!v && !(v2 && v3))
        stiffness.missing(both, std::string(" (or both '") + stiffness.key(k2) + "' and '" +
                                    stiffness.key(k3) + "')");
      return std::pair<double, double>(v2 ? *v2 : *v, v3 ? *v3 : *v);
    };
    const double EA = stiffness.number_key("EA");
    const auto [GA2, GA3] = per_axis("GA", "GA2", "GA3");
    const double GJ = stiffness.number_key("GJ");
    const auto [EI2, EI3] = per_axis("EI", "EI2", "EI3");
    const double rhoA = inertia.number_key("rhoA");
    const Vector3 rhoJ = inertia.vector_key("rhoJ");
    if (!(rhoJ.minCoeff() > 0)) inertia.violates("rhoJ", "all entries > 0");
    p = BeamProperties::from_constants(EA, GA2, GA3, GJ, EI2, EI3, rhoA, rhoJ);
  }
  library_check(beam.where(), [&] { p.validate(); });
  return p;
}

Support read_support(const View& boundary, const char* k) {
  const std::string s = boundary.choice_key(k);
  Support out = Support::kFree;
  if (!parse_support(s, &out)) boundary.violates(k, "a known support");
  return out;
}

/// A time profile from the keys <prefix>profile, <prefix>times, <prefix>values
/// (the prefix is "" for loads, "displacement_" / "rotation_" for end motions).
TimeProfile read_profile(const View& load, const std::string& prefix = "") {
  const std::string kp = prefix + "profile", kt = prefix + "times", kv = prefix + "values";
  const std::string kind = load.choice_key(kp);
  const std::string why = "is not used by " + kp + " = " + toml_quote(kind);
  TimeProfile p;
  if (kind == "constant") {
    load.forbid({kt.c_str(), kv.c_str()}, why);
    return p;
  }
  if (kind == "ramp") {
    load.forbid({kv.c_str()}, why);
    const auto t = load.opt_numbers(kt, 2);
    if (!t) load.missing(kt, " (ramp: " + kt + " = [t0, t1])");
    if (!((*t)[0] < (*t)[1])) load.violates(kt, "t0 < t1");
    p = TimeProfile::ramp((*t)[0], (*t)[1]);
  } else {
    const auto t = load.opt_numbers(kt);
    if (!t) load.missing(kt, " (table: " + kt + " and " + kv + ")");
    const auto v = load.opt_numbers(kv);
    if (!v) load.missing(kv, " (table: " + kt + " and " + kv + ")");
    if (t->empty()) load.violates(kt, "at least one point");
    if (v->size() != t->size())
      load.fail_key(kv, load.key(kv) + " has " + std::to_string(v->size()) + " entries, " +
                            load.key(kt) + " has " + std::to_string(t->size()) +
                            " (must be equal)");
    for (size_t i = 1; i < t->size(); ++i)
      if (!((*t)[i - 1] < (*t)[i])) load.violates(kt, "strictly increasing times");
    p = TimeProfile::table(*t, *v);
  }
  library_check(load.where(kp), [&] { p.validate(); });
  return p;
}

/// [boundary.start_motion] / [boundary.end_motion] (absent: no motion).
std::optional<EndMotion> read_motion(const View& boundary, const char* k, Support support) {
  const View v = boundary.table(k);
  if (!v.present()) return std::nullopt;
  const char* end = std::string_view(k) == "start_motion" ? "start" : "end";
  if (support == Support::kFree)
    fail(v.where(), "[" + v.path() + "] needs boundary." + end +
                        " = \"pinned\" or \"clamped\" (a free end cannot be driven)");
  EndMotion m;
  m.displacement = v.vector_key("displacement");
  if (v.has("displacement")) {
    m.displacement_profile = read_profile(v, "displacement_");
  } else {
    v.forbid({"displacement_profile", "displacement_times", "displacement_values"},
             "is not used without " + v.key("displacement"));
  }
  if (v.has("rotation")) {
    if (support == Support::kPinned)
      v.unused("rotation", std::string("cannot drive a pinned end's rotation (boundary.") + end +
                               " = \"clamped\" to prescribe it)");
    m.rotation = v.vector_key("rotation");
    m.rotation_profile = read_profile(v, "rotation_");
  } else {
    v.forbid({"rotation_profile", "rotation_times", "rotation_values"},
             "is not used without " + v.key("rotation"));
  }
  if (!v.has("displacement") && !v.has("rotation"))
    fail(v.where(), "[" + v.path() + "] needs displacement and/or rotation");
  library_check(v.where(), [&] { m.validate(); });
  return m;
}

/// [damping]: Kelvin–Voigt retardation times [s], either all six as
/// kelvin_voigt = [torsion, bending₂, bending₃, axial, shear₂, shear₃] or by
/// name (torsion, bending, axial, shear; unnamed ones 0), and mass_proportional [1/s].
Damping read_damping(const View& v) {
  Damping d;
  if (!v.present()) return d;
  const auto non_negative = [&](const char* k) { return v.number_key(k); };
  if (v.has("kelvin_voigt")) {
    v.forbid({"torsion", "bending", "axial", "shear"},
             "cannot be combined with damping.kelvin_voigt (give the six times or the named ones)");
    const auto t = v.opt_numbers("kelvin_voigt", 6);
    for (int i = 0; i < 6; ++i)
      if (!((*t)[i] >= 0)) v.violates("kelvin_voigt", "all entries >= 0");
    for (int i = 0; i < 6; ++i) d.kelvin_voigt[i] = (*t)[i];
  } else {
    const double torsion = non_negative("torsion"), bending = non_negative("bending");
    const double axial = non_negative("axial"), shear = non_negative("shear");
    d.kelvin_voigt << torsion, bending, bending, axial, shear, shear;
  }
  d.mass_proportional = non_negative("mass_proportional");
  library_check(v.where(), [&] { d.validate(); });
  return d;
}

Load read_load(const View& load, int nodes) {
  const std::string type = load.choice_key("type");
  Load l;
  for (Load::Kind k : {Load::Kind::kForce, Load::Kind::kMoment, Load::Kind::kGravity,
                       Load::Kind::kDistributedForce, Load::Kind::kDistributedMoment})
    if (type == to_string(k)) l.kind = k;
  l.vector = load.vector_key("vector");
  if (l.kind != Load::Kind::kForce && l.kind != Load::Kind::kMoment) {
    load.forbid({"node"}, "is not used by type = \"" + type + "\" (it acts on the whole beam)");
    l.node = 0;
  } else {
    const toml::node* n = load.find("node");
    if (!n) load.missing("node", " (\"start\", \"end\" or an index)");
    if (const auto* s = n->as_string()) {
      if (s->get() == "start") {
        l.node = 0;
      } else if (s->get() == "end") {
        l.node = nodes - 1;
      } else {
        load.fail_key("node", load.key("node") + " = " + show(*n) +
                                  " must be \"start\", \"end\" or an integer index");
      }
    } else if (const auto* i = n->as_integer()) {
      if (i->get() < 0 || i->get() >= nodes)
        load.violates("node", "0 ≤ node ≤ " + std::to_string(nodes - 1) + " (the beam has " +
                                  std::to_string(nodes) + " nodes)");
      l.node = static_cast<int>(i->get());
    } else {
      load.wrong_type("node", "\"start\", \"end\" or an integer index");
    }
  }
  l.profile = read_profile(load);
  return l;
}

/// `placed`: the initial poses when the model sets them ([string]: the
/// stretched line, paper eq. 19), empty otherwise; velocities that depend on
/// position (about) are formed at the initial poses, not at the reference.
InitialConditions read_initial(const View& initial, const ReferenceShape& shape,
                               const std::vector<Se3>& placed) {
  const int nodes = static_cast<int>(shape.poses.size());
  InitialConditions ic;
  ic.poses = placed;
  // stretch = α: r_a = r_0 + (1 + α)(G_a.r − r_0), R_a = G_a.R.
  if (const auto alpha = initial.opt_number("stretch")) {
    if (!(*alpha > -1)) initial.violates("stretch", "stretch > -1");
    const Vector3 r0 = shape.poses.front().r;
    ic.poses.clear();
    for (const Se3& g : shape.poses) ic.poses.emplace_back(g.R, r0 + (1 + *alpha) * (g.r - r0));
  }
  if (initial.has("twists")) {
    initial.forbid({"velocity", "angular_velocity", "about", "mode_velocity"},
                   "cannot be combined with initial.twists (per-node body twists)");
    const toml::node* n = initial.find("twists");
    const auto* a = n->as_array();
    if (!a) initial.wrong_type("twists", "an array of 6-arrays [ωx, ωy, ωz, vx, vy, vz]");
    if (static_cast<int>(a->size()) != nodes)
      initial.fail_key("twists", "initial.twists has " + std::to_string(a->size()) +
                                     " entries, the beam has " + std::to_string(nodes) +
                                     " nodes (must be equal)");
    for (size_t i = 0; i < a->size(); ++i) {
      const auto v = initial.numbers_of(*a->get(i), "twists", 6,
                                        "initial.twists[" + std::to_string(i) + "]");
      Vector6 xi;
      xi << v[0], v[1], v[2], v[3], v[4], v[5];
      ic.body_twists.push_back(xi);
    }
    return ic;
  }
  ic.velocity = initial.vector_key("velocity");
  ic.angular_velocity = initial.vector_key("angular_velocity");
  const View mode = initial.table("mode_velocity");
  const bool rigid = initial.has("about");
  if (mode.present() || rigid) {
    // about = c: the whole beam turns about c, ṙ_a = v + ω × (r_a − c);
    // mode_velocity adds v(s) = amplitude sin(mode π s/L) direction at arc
    // length s of the reference. Stored as body twists.
    const std::vector<Se3>& poses = ic.poses.empty() ? shape.poses : ic.poses;
    std::vector<Vector3> v(nodes, ic.velocity);
    if (rigid) {
      const Vector3 c = initial.vector_key("about");
      for (int a = 0; a < nodes; ++a) v[a] += ic.angular_velocity.cross(poses[a].r - c);
    }
    if (mode.present()) {
      const long n = mode.integer_key("mode");
      const double amplitude = mode.number_key("amplitude");
      const Vector3 direction = mode.direction_key("direction");
      const double L = shape.length();
      double s = 0;
      for (int a = 0; a < nodes; ++a) {
        if (a > 0) s += shape.element_lengths[a - 1];
        v[a] += amplitude * std::sin(n * std::numbers::pi * s / L) * direction;
      }
    }
    for (int a = 0; a < nodes; ++a) {
      const Matrix3& R = poses[a].R;
      ic.body_twists.push_back(twist<double>(R.transpose() * ic.angular_velocity, R.transpose() * v[a]));
    }
  }
  return ic;
}

IntegratorOptions read_integrator(const View& v, double* duration, bool need_duration) {
  IntegratorOptions o;
  if (!parse_scheme(v.choice_key("scheme"), &o.scheme)) v.violates("scheme", "a known scheme");
  if (!parse_retraction(v.choice_key("map"), &o.map)) v.violates("map", "a known map");
  o.dt = v.number_key("dt");
  *duration = need_duration || v.has("duration") ? v.number_key("duration") : 0;
  o.tolerance = v.number_key("tolerance");
  o.max_iterations = static_cast<int>(v.integer_key("max_iterations"));
  o.allow_unstable_time_step = v.boolean_key("allow_unstable_time_step");
  if (!parse_solver(v.choice_key("solver"), &o.solver)) v.violates("solver", "a known solver");
  o.reuse_jacobian = v.boolean_key("reuse_jacobian");
  o.max_subdivisions = static_cast<int>(v.integer_key("max_subdivisions"));
  o.threads = static_cast<int>(v.integer_key("threads"));
  library_check(v.where(), [&] { o.validate(); });
  return o;
}

/// [static]: StaticOptions of `liebeam static`.
StaticOptions read_static(const View& v) {
  StaticOptions o;
  if (!parse_retraction(v.choice_key("map"), &o.map)) v.violates("map", "a known map");
  o.load_steps = static_cast<int>(v.integer_key("load_steps"));
  o.tolerance = v.number_key("tolerance");
  o.max_iterations = static_cast<int>(v.integer_key("max_iterations"));
  o.max_bisections = static_cast<int>(v.integer_key("max_bisections"));
  library_check(v.where(), [&] { o.validate(); });
  return o;
}

/// [synth]: SynthOptions of `liebeam synth` (checked for every command).
SynthOptions read_synth(const View& v) {
  SynthOptions o;
  o.order = static_cast<int>(v.integer_key("order"));
  library_check(v.where(), [&] { o.validate(); });
  return o;
}

OutputOptions read_output(const View& v) {
  OutputOptions o;
  o.dir = v.string_key("dir");
  if (o.dir.empty()) v.violates("dir", "a non-empty path");
  o.every = v.integer_key("every");
  o.vtk = v.boolean_key("vtk");
  o.checkpoint_every = v.integer_key("checkpoint_every");
  return o;
}

/// [string]: the prestressed pinned–pinned string of paper eq. 19. The
/// reference is the unstretched straight beam of length L0 = L/(1+α) along
/// E₁ from the origin; the initial poses are the equilibrium r = (1+α) X E₁,
/// R = I (X the reference arc length), so the pins hold the physical length L.
/// α = T/EA from tension = T, or stretch = α (exactly one of the two).
StringSetup read_string(const View& str, BeamModel* model) {
  StringSetup st;
  st.length = str.number_key("length");
  const int elements = static_cast<int>(str.integer_key("elements"));
  const View section = str.table("section");
  Section sec;
  if (section.present()) {
    str.forbid({"diameter"}, "cannot be combined with [string.section] (give one)");
    sec = read_section(section);
  } else {
    if (!str.has("diameter")) str.missing("diameter", " (or a [string.section] table)");
    sec = Section::circle(0.5 * str.number_key("diameter"));
  }
  const Material m = read_material(str);
  library_check(str.where(), [&] { model->properties = BeamProperties::from_section(sec, m); });
  library_check(str.where(), [&] { model->properties.validate(); });
  const double EA = model->properties.stiffness[3];
  const bool has_T = str.has("tension"), has_alpha = str.has("stretch");
  if (has_T && has_alpha)
    str.fail_key("stretch", "string.tension and string.stretch are mutually exclusive "
                            "(give one: stretch = tension / EA)");
  if (!has_T && !has_alpha) str.missing("tension", " (or 'string.stretch')");
  if (has_T) {
    st.tension = str.number_key("tension");
    st.stretch = st.tension / EA;
  } else {
    st.stretch = str.number_key("stretch");
    st.tension = st.stretch * EA;
  }
  st.reference_length = st.length / (1 + st.stretch);
  model->reference = ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(),
                                              st.reference_length, elements);
  library_check(str.where(), [&] { model->reference.validate(); });
  model->start = model->end = Support::kPinned;
  return st;
}

/// A transverse unit direction (⟂ E₁), default E₂.
Vector3 read_transverse(const View& v, const char* k) {
  const Vector3 d = v.direction_key(k);
  if (std::abs(d.x()) > 1e-12)
    v.violates(k, std::string(k) + " ⟂ the string axis [1, 0, 0]");
  return d;
}

/// [excitation] (docs/sound.md). A relative force file is taken from the
/// config file's folder.
Excitation read_excitation(const View& v, const std::string& source) {
  Excitation e;
  const std::string type = v.choice_key("type");
  e.type = type == "pluck" ? Excitation::Type::kPluck
         : type == "strike" ? Excitation::Type::kStrike : Excitation::Type::kForceFile;
  e.position = v.number_key("position");
  e.direction = read_transverse(v, "direction");
  if (e.type == Excitation::Type::kPluck) {
    const std::string pluck = v.choice_key("pluck");
    if (pluck == "release") {
      e.pluck = Excitation::PluckShape::kRelease;
      e.amplitude = v.number_key("amplitude");
    } else {
      e.pluck = Excitation::PluckShape::kPulse;
      e.pulse_force = v.number_key("pulse_force");
      e.pulse_duration = v.number_key("pulse_duration");
    }
  } else if (e.type == Excitation::Type::kStrike) {
    e.hammer_mass = v.number_key("hammer_mass");
    e.hammer_velocity = v.number_key("hammer_velocity");
    e.felt_stiffness = v.number_key("felt_stiffness");
    e.felt_exponent = v.number_key("felt_exponent");
  } else {
    const auto file = v.opt_string("file");
    if (!file) v.missing("file", " (the force time series, CSV 'time,force')");
    if (file->empty()) v.violates("file", "a non-empty path");
    std::filesystem::path p(*file);
    const std::filesystem::path src(source);
    if (p.is_relative() && source.find('<') == std::string::npos && src.has_parent_path())
      p = src.parent_path() / p;
    e.force_file = p.string();
  }
  library_check(v.where(), [&] { e.validate(); });
  return e;
}

/// [losses]: model = "none" | "decay" (b1, b2) | "t60" (t60_frequencies,
/// t60) | "physical"; the model may be left out when b1/b2 or t60 say it.
Losses read_losses(const View& v) {
  Losses l;
  if (!v.present()) return l;
  const char* def = v.has("t60") || v.has("t60_frequencies") ? "t60"
                  : (v.has("b1") || v.has("b2"))            ? "decay" : nullptr;
  const std::string model = v.choice("model", def, {"none", "decay", "t60", "physical"});
  const auto non_negative = [&](const char* k) { return v.number_key(k); };
  if (model == "none") {
    l.model = Losses::Model::kNone;
  } else if (model == "decay") {
    l.model = Losses::Model::kDecay;
    l.b1 = non_negative("b1");
    l.b2 = non_negative("b2");
  } else if (model == "t60") {
    l.model = Losses::Model::kT60;
    const auto f = v.opt_numbers("t60_frequencies", 2);
    const auto t = v.opt_numbers("t60", 2);
    if (!f) v.missing("t60_frequencies", " (two frequencies [Hz], ascending)");
    if (!t) v.missing("t60", " (the two T60s [s], amplitude −60 dB)");
    if (!((*f)[0] > 0 && (*f)[1] > (*f)[0])) v.violates("t60_frequencies", "0 < f1 < f2");
    if (!((*t)[0] > 0 && (*t)[1] > 0)) v.violates("t60", "T60 > 0");
    l.t60_low = {(*f)[0], (*t)[0]};
    l.t60_high = {(*f)[1], (*t)[1]};
  } else {
    l.model = Losses::Model::kPhysical;
    l.air_density = non_negative("air_density");
    l.air_viscosity = non_negative("air_viscosity");
    l.viscoelastic_loss = non_negative("viscoelastic_loss");
    l.thermoelastic_loss = non_negative("thermoelastic_loss");
  }
  library_check(v.where(), [&] { l.validate(); });
  return l;
}

/// [audio] (docs/sound.md); its defaults when the table is absent.
AudioOptions read_audio(const View& v) {
  AudioOptions a;
  a.sample_rate = static_cast<int>(v.integer_key("sample_rate"));
  if (a.sample_rate != 44100 && a.sample_rate != 48000 && a.sample_rate != 96000)
    v.violates("sample_rate", "sample_rate ∈ {44100, 48000, 96000}");
  a.oversampling = static_cast<int>(v.integer_key("oversampling"));
  a.duration = v.number_key("duration");
  if (const auto p = v.opt_numbers("pickups")) {
    if (p->empty()) v.violates("pickups", "at least one pickup");
    for (double x : *p)
      if (!(x > 0 && x < 1)) v.violates("pickups", "0 < pickup < 1 (fractions of the length)");
    a.pickups = *p;
  }
  const std::string q = v.choice_key("quantity");
  a.quantity = q == "displacement" ? AudioOptions::Quantity::kDisplacement
             : q == "velocity"     ? AudioOptions::Quantity::kVelocity
             : q == "bridge-force" ? AudioOptions::Quantity::kBridgeForce
                                   : AudioOptions::Quantity::kAxialBridgeForce;
  a.direction = read_transverse(v, "direction");
  a.file = v.string_key("file");
  if (a.file.empty() || a.file.find('/') != std::string::npos)
    v.violates("file", "a plain file name (written in the output folder)");
  a.format = v.choice_key("format") == "float" ? AudioOptions::SampleFormat::kFloat
                                              : AudioOptions::SampleFormat::kPcm24;
  a.normalize = v.boolean_key("normalize");
  if (a.normalize) {
    v.forbid({"gain"}, "is only used with audio.normalize = false");
  } else {
    a.gain = v.number_key("gain");
  }
  a.modes = static_cast<int>(v.integer_key("modes"));
  library_check(v.where(), [&] { a.validate(); });
  return a;
}

SimulationConfig build(const toml::table& root, Context* ctx) {
  std::vector<std::string> extreme;
  collect_extreme(root, "", &extreme);
  t_extreme_inputs = &extreme;
  struct Reset {
    ~Reset() { t_extreme_inputs = nullptr; }
  } reset;
  const View top(&root, "", ctx, ctx->source);
  const View beam = top.table("beam");
  const View str = top.table("string");
  const View boundary = top.table("boundary");
  if (str.present()) {
    if (beam.present())
      fail(beam.where(), "[beam] cannot be combined with [string] (a [string] config defines "
                         "the beam: give one of the two)");
    if (boundary.present())
      fail(boundary.where(), "[boundary] cannot be combined with [string] (a string is pinned "
                             "at both ends)");
    top.table("initial").forbid({"stretch"}, "cannot be combined with [string] (use "
                                             "string.stretch or string.tension)");
  } else if (!beam.present()) {
    fail(ctx->source, "missing table [beam] (or [string])");
  }

  SimulationConfig cfg;
  if (str.present()) {
    cfg.string = read_string(str, &cfg.model);
  } else {
    cfg.model.reference = read_shape(beam);
    library_check(beam.where(), [&] { cfg.model.reference.validate(); });
    cfg.model.properties = read_properties(beam);
    cfg.model.start = read_support(boundary, "start");
    cfg.model.end = read_support(boundary, "end");
    cfg.model.start_motion = read_motion(boundary, "start_motion", cfg.model.start);
    cfg.model.end_motion = read_motion(boundary, "end_motion", cfg.model.end);
  }
  const int nodes = cfg.model.nodes();
  cfg.model.damping = read_damping(top.table("damping"));

  for (const View& load : top.tables("loads")) cfg.model.loads.push_back(read_load(load, nodes));
  top.find("loads");

  std::vector<Se3> placed;
  if (cfg.string)  // paper eq. 19: r = (1+α) X E₁, R = I
    for (const Se3& G : cfg.model.reference.poses)
      placed.emplace_back(G.R, (1 + cfg.string->stretch) * G.r);
  cfg.initial = read_initial(top.table("initial"), cfg.model.reference, placed);
  const View integrator = top.table("integrator");
  const bool simulate = ctx->use == ConfigUse::kSimulate;
  // Sound: [excitation], [losses], [audio] need a [string]. With [audio],
  // simulate steps at 1/(sample_rate · oversampling) for audio.duration.
  const View excitation = top.table("excitation"), losses = top.table("losses"),
             audio = top.table("audio");
  const bool synth = ctx->use == ConfigUse::kSynth;
  if (!cfg.string) {
    for (const View* v : {&excitation, &losses, &audio})
      if (v->present())
        fail(v->where(), "[" + v->path() + "] needs a [string] config (sound is made by strings)");
  }
  if (cfg.string && (synth || audio.present())) {
    if (!excitation.present()) fail(ctx->source, "missing table [excitation] (what sets the string in motion)");
    cfg.excitation = read_excitation(excitation, ctx->source);
    // [initial]'s velocities apply only where the run starts from them: not
    // to modal synthesis (its initial state is the excitation's) and not to
    // a string released from its static shape (at rest by definition).
    const std::initializer_list<const char*> motion = {"velocity", "angular_velocity", "about",
                                                       "twists", "mode_velocity"};
    if (synth)
      top.table("initial").forbid(motion, "is not used by `liebeam synth` (modal synthesis starts "
                                          "from [excitation]; [initial] is for `liebeam simulate`)");
    else if (cfg.excitation->type == Excitation::Type::kPluck &&
             cfg.excitation->pluck == Excitation::PluckShape::kRelease)
      top.table("initial").forbid(motion, "cannot be combined with excitation.pluck = \"release\" "
                                          "(the string is released at rest from its static shape)");
    cfg.losses = read_losses(losses);
    cfg.audio = read_audio(audio);
  } else if (excitation.present() || losses.present()) {
    fail((excitation.present() ? excitation : losses).where(),
         "[excitation] and [losses] are used by `liebeam synth`, or by `liebeam simulate` with an "
         "[audio] table");
  }
  if (cfg.audio && simulate) {
    integrator.forbid({"dt", "duration"},
                      "is set by [audio] (dt = 1/(sample_rate · oversampling), duration = "
                      "audio.duration)");
    if (losses.present() && top.table("damping").present())
      fail(losses.where(), "[losses] cannot be combined with [damping] (give one)");
    cfg.integrator = read_integrator(integrator, &cfg.duration, false);
    if (!integrator.has("scheme")) cfg.integrator.scheme = Scheme::kEnergyMomentum;
    cfg.integrator.dt = cfg.audio->time_step();
    cfg.duration = cfg.audio->duration;
  } else {
    if (!integrator.present() && simulate)
      fail(ctx->source, std::string("missing table [integrator] (needs at least duration)") +
                            (root.contains("static") ? "; a config with [static] runs with "
                                                       "`liebeam static`"
                                                     : ""));
    cfg.integrator = read_integrator(integrator, &cfg.duration, simulate);
  }
  cfg.output = read_output(top.table("output"));
  cfg.statics = read_static(top.table("static"));
  // The static map follows [integrator] map when [static] does not set one
  // (one model, one strain, unless the user says otherwise).
  if (!top.table("static").has("map") && integrator.has("map")) cfg.statics.map = cfg.integrator.map;
  cfg.synth = read_synth(top.table("synth"));

  library_check(ctx->source, [&] { cfg.model.validate(); });
  check_used(root, schema(), "", ctx);
  cfg.extreme_inputs = std::move(extreme);
  return cfg;
}

// ------------------------------------------------------------------ examples

struct Example {
  const char* name;
  const char* text;
};

/// The built-in examples, embedded at build time from examples/*.toml
/// (cmake/embed_examples.cmake), in the order of `liebeam example --list`.
constexpr Example kExamples[] = {
#include "liebeam_examples.inc"
};

}  // namespace

SimulationConfig parse_config(std::string_view toml_text, const std::string& source,
                              const std::vector<std::string>& overrides, ConfigUse use) {
  if (toml_text.size() > kMaxConfigBytes)
    fail(source, "the config is " + std::to_string(toml_text.size()) + " bytes, more than " +
                     std::to_string(kMaxConfigBytes) + " (16 MiB, the limit of a config)");
  check_nesting(toml_text, source);
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    std::string where = location(e.source());
    fail(where.empty() ? source : where, std::string(e.description()));
  }
  for (const std::string& o : overrides) apply_override(root, o);
  Context ctx{source, {}, use};
  check_keys(root, schema(), "", &ctx);
  return build(root, &ctx);
}

std::string extreme_inputs_hint(const std::vector<std::string>& extreme) {
  if (extreme.empty()) return {};
  std::string out = " (inputs of extreme magnitude: ";
  for (std::size_t i = 0; i < extreme.size() && i < 4; ++i) {
    if (i) out += ", ";
    out += extreme[i];
  }
  if (extreme.size() > 4) out += ", …";
  return out + ")";
}

SimulationConfig load_config(const std::string& path, const std::vector<std::string>& overrides,
                             ConfigUse use) {
  return parse_config(read_config_file(path), path, overrides, use);
}

std::string read_config_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot read config file");
  // Up to the limit: a device or a pipe that never ends (/dev/zero) is
  // refused instead of read forever.
  std::string text;
  char buf[1 << 16];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    text.append(buf, static_cast<std::size_t>(in.gcount()));
    if (text.size() > kMaxConfigBytes)
      fail(path, "the config file is larger than " + std::to_string(kMaxConfigBytes) +
                     " bytes (16 MiB, the limit of a config)");
  }
  if (in.bad()) fail(path, "error while reading config file");
  return text;
}

std::vector<std::string> example_names() {
  std::vector<std::string> names;
  for (const Example& e : kExamples) names.emplace_back(e.name);
  return names;
}

std::string example_config(const std::string& name) {
  for (const Example& e : kExamples)
    if (name == e.name) return e.text;
  std::string list;
  for (const Example& e : kExamples) list += (list.empty() ? "" : ", ") + std::string(e.name);
  throw ConfigError("unknown example '" + one_line(name) + "' (known: " + list + ")");
}

}  // namespace liebeam
