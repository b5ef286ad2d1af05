#pragma once
/// @file json.hpp
/// The one JSON writer of liebeam. Every JSON file it writes (summary.json,
/// static.json, modes.json, synth.json; reports.hpp, writers.hpp) goes
/// through JsonWriter, so that all of them follow the same rules:
/// - numbers: 17 significant digits (they read back to the same double);
///   NaN and ±inf, which JSON does not have, are written as null;
/// - strings: quote, backslash and control characters escaped (RFC 8259 §7),
///   other bytes (UTF-8) passed through;
/// - layout: a container opened with Layout::kBlock puts each member on its
///   own line, indented two spaces per level; kInline keeps it on one line
///   (so does everything inside it).
/// Misuse — a value in an object without its key, a key in an array or
/// twice, closing what is not open, str() before the document is complete —
/// throws std::logic_error: a writer never hands out invalid JSON.

#include <concepts>
#include <string>
#include <string_view>
#include <vector>

#include "liebeam/se3.hpp"

namespace liebeam {

class JsonWriter {
 public:
  enum class Layout { kBlock, kInline };

  JsonWriter& begin_object(Layout layout = Layout::kBlock);
  JsonWriter& end_object();
  JsonWriter& begin_array(Layout layout = Layout::kInline);
  JsonWriter& end_array();
  /// The name of the next member of the open object.
  JsonWriter& key(std::string_view name);

  JsonWriter& null();
  JsonWriter& value(bool b);
  JsonWriter& value(double x);  ///< null for NaN and ±inf
  JsonWriter& value(std::string_view s);
  JsonWriter& value(const char* s) { return value(std::string_view(s)); }
  JsonWriter& value(const std::string& s) { return value(std::string_view(s)); }
  template <std::integral I>
    requires(!std::same_as<I, bool>)
  JsonWriter& value(I i) {
    return raw_value(std::to_string(i));
  }
  JsonWriter& value(const Vector3& v);  ///< [x, y, z], inline

  /// key(name) then value(v).
  template <typename T>
  JsonWriter& member(std::string_view name, const T& v) {
    key(name);
    return value(v);
  }
  /// An inline array of the values of `range`.
  template <typename Range>
  JsonWriter& array(const Range& range) {
    begin_array(Layout::kInline);
    for (const auto& x : range) value(x);
    return end_array();
  }

  /// The finished document, with a final newline. Throws std::logic_error
  /// while a container is open or before the root value is written.
  std::string str() const;

 private:
  struct Level {
    bool object = false;
    bool block = false;
    int count = 0;  // members written
  };
  void separate();      // the next member's comma and indentation in the open container
  void before_value();  // separators, indentation; checks the key rule
  JsonWriter& raw_value(std::string_view text);
  void open(bool object, Layout layout);
  void close(bool object);

  std::string out_;
  std::vector<Level> open_;
  bool key_pending_ = false;
  bool root_written_ = false;
};

/// The JSON string literal of s (with its quotes), escaped as JsonWriter does.
std::string json_string(std::string_view s);
/// The JSON number of x with 17 significant digits, or null for NaN / ±inf.
std::string json_number(double x);

}  // namespace liebeam
