#include "liebeam/json.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace liebeam {

std::string json_string(std::string_view s) {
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
  out += '"';
  return out;
}

std::string json_number(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

void JsonWriter::separate() {
  Level& top = open_.back();
  if (top.count++) out_ += top.block ? "," : ", ";
  if (top.block) {
    out_ += '\n';
    out_.append(2 * open_.size(), ' ');
  }
}

void JsonWriter::before_value() {
  if (open_.empty()) {
    if (root_written_) throw std::logic_error("JsonWriter: a second root value");
    root_written_ = true;
    return;
  }
  if (open_.back().object) {
    if (!key_pending_) throw std::logic_error("JsonWriter: an object member without its key");
    key_pending_ = false;  // key() wrote the separator and the name
    return;
  }
  separate();
}

JsonWriter& JsonWriter::key(std::string_view name) {
  if (open_.empty() || !open_.back().object)
    throw std::logic_error("JsonWriter: key \"" + std::string(name) + "\" outside an object");
  if (key_pending_)
    throw std::logic_error("JsonWriter: key \"" + std::string(name) + "\" after a key without value");
  separate();
  out_ += json_string(name);
  out_ += ": ";
  key_pending_ = true;
  return *this;
}

JsonWriter& JsonWriter::raw_value(std::string_view text) {
  before_value();
  out_ += text;
  return *this;
}

void JsonWriter::open(bool object, Layout layout) {
  const bool inside_inline = !open_.empty() && !open_.back().block;
  before_value();
  out_ += object ? '{' : '[';
  open_.push_back({object, layout == Layout::kBlock && !inside_inline, 0});
}

JsonWriter& JsonWriter::begin_object(Layout layout) {
  open(true, layout);
  return *this;
}

JsonWriter& JsonWriter::begin_array(Layout layout) {
  open(false, layout);
  return *this;
}

void JsonWriter::close(bool object) {
  if (open_.empty() || open_.back().object != object)
    throw std::logic_error(std::string("JsonWriter: closing an ") + (object ? "object" : "array") +
                           " that is not open");
  if (key_pending_) throw std::logic_error("JsonWriter: a key without value at the end of an object");
  const Level top = open_.back();
  open_.pop_back();
  if (top.block && top.count) {
    out_ += '\n';
    out_.append(2 * open_.size(), ' ');
  }
  out_ += object ? '}' : ']';
}

JsonWriter& JsonWriter::end_object() {
  close(true);
  return *this;
}

JsonWriter& JsonWriter::end_array() {
  close(false);
  return *this;
}

JsonWriter& JsonWriter::null() { return raw_value("null"); }
JsonWriter& JsonWriter::value(bool b) { return raw_value(b ? "true" : "false"); }
JsonWriter& JsonWriter::value(double x) { return raw_value(json_number(x)); }
JsonWriter& JsonWriter::value(std::string_view s) { return raw_value(json_string(s)); }

JsonWriter& JsonWriter::value(const Vector3& v) {
  begin_array(Layout::kInline);
  for (int i = 0; i < 3; ++i) value(v[i]);
  return end_array();
}

std::string JsonWriter::str() const {
  if (!open_.empty()) throw std::logic_error("JsonWriter: str() with a container still open");
  if (!root_written_) throw std::logic_error("JsonWriter: str() of an empty document");
  return out_ + "\n";
}

}  // namespace liebeam
