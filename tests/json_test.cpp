/// @file json_test.cpp
/// JsonWriter (json.hpp) and the reports written with it (reports.hpp):
/// valid JSON whatever the numbers and strings — NaN and ±inf become null
/// (JSON has no such numbers), quotes, backslashes and control characters
/// are escaped as RFC 8259 §7 prescribes — and misuse is refused instead of
/// producing an invalid document.

#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "liebeam/json.hpp"
#include "liebeam/reports.hpp"

namespace liebeam {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// No bare nan/inf token outside strings: what std::printf would write.
bool has_non_finite_token(const std::string& json) {
  bool in_string = false;
  for (std::size_t i = 0; i < json.size(); ++i) {
    const char c = json[i];
    if (in_string) {
      if (c == '\\') ++i;
      else if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    else if (json.compare(i, 3, "nan") == 0 || json.compare(i, 3, "inf") == 0) return true;
  }
  return false;
}

TEST(JsonWriter, NonFiniteNumbersAreNull) {
  JsonWriter w;
  w.begin_object(JsonWriter::Layout::kInline);
  w.member("nan", kNaN).member("inf", kInf).member("minus_inf", -kInf).member("x", 0.1);
  w.key("v").value(Vector3(kNaN, 1, -kInf));
  w.end_object();
  EXPECT_EQ(w.str(),
            "{\"nan\": null, \"inf\": null, \"minus_inf\": null, \"x\": 0.10000000000000001, "
            "\"v\": [null, 1, null]}\n");
}

TEST(JsonWriter, NumbersRoundTrip) {
  for (const double x : {0.1, 1.0 / 3, 6.02214076e23, -4.9e-324, 1.7976931348623157e308}) {
    EXPECT_EQ(std::strtod(json_number(x).c_str(), nullptr), x) << json_number(x);
  }
}

TEST(JsonWriter, StringsAreEscaped) {
  EXPECT_EQ(json_string("a\"b\\c/d"), "\"a\\\"b\\\\c/d\"");
  EXPECT_EQ(json_string("\n\r\t\b\f"), "\"\\n\\r\\t\\b\\f\"");
  EXPECT_EQ(json_string(std::string("\x01\x1f\x7f", 3)), "\"\\u0001\\u001f\\u007f\"");
  EXPECT_EQ(json_string("ε = 1e-9 · Δt"), "\"ε = 1e-9 · Δt\"");  // UTF-8 passes through
  JsonWriter w;
  w.begin_object().member("key \"quoted\"", "C:\\path\\").end_object();
  EXPECT_EQ(w.str(), "{\n  \"key \\\"quoted\\\"\": \"C:\\\\path\\\\\"\n}\n");
}

TEST(JsonWriter, BlockAndInlineLayout) {
  JsonWriter w;
  w.begin_object();
  w.member("n", 3).member("ok", true);
  w.key("empty").begin_object().end_object();
  w.key("list").array(std::vector<int>{1, 2});
  w.key("rows").begin_array(JsonWriter::Layout::kBlock);
  w.value(Vector3(1, 2, 3));
  // A block container inside an inline one stays inline.
  w.begin_object(JsonWriter::Layout::kInline).key("in").begin_object().member("a", 1).end_object().end_object();
  w.end_array();
  w.key("none").null();
  w.end_object();
  EXPECT_EQ(w.str(),
            "{\n"
            "  \"n\": 3,\n"
            "  \"ok\": true,\n"
            "  \"empty\": {},\n"
            "  \"list\": [1, 2],\n"
            "  \"rows\": [\n"
            "    [1, 2, 3],\n"
            "    {\"in\": {\"a\": 1}}\n"
            "  ],\n"
            "  \"none\": null\n"
            "}\n");
}

TEST(JsonWriter, MisuseThrowsInsteadOfWritingInvalidJson) {
  {
    JsonWriter w;
    w.begin_object();
    EXPECT_THROW(w.value(1), std::logic_error);  // member without a key
  }
  {
    JsonWriter w;
    w.begin_array();
    EXPECT_THROW(w.key("k"), std::logic_error);  // key in an array
  }
  {
    JsonWriter w;
    w.begin_object().key("k");
    EXPECT_THROW(w.key("l"), std::logic_error);  // key after a key
    EXPECT_THROW(w.end_object(), std::logic_error);
  }
  {
    JsonWriter w;
    w.begin_object();
    EXPECT_THROW(w.end_array(), std::logic_error);
    EXPECT_THROW(w.str(), std::logic_error);  // still open
  }
  {
    JsonWriter w;
    EXPECT_THROW(w.str(), std::logic_error);  // empty
    w.value(1);
    EXPECT_THROW(w.value(2), std::logic_error);  // a second root
  }
}

// synth.json from a basis with non-finite figures and a hostile file name.
TEST(Reports, SynthJsonStaysValidWithNaNAndEscapedFileName) {
  ModalBasis basis;
  basis.omega = {kNaN, kInf};
  basis.continuum_omega = {1.0, 0.0};  // max_frequency_error: inf
  basis.available = 2;
  SynthesisResult r;
  r.channels = {{0.0, kNaN}};
  r.real_time_factor = kInf;
  Excitation excitation;
  excitation.type = Excitation::Type::kStrike;
  r.contact.max_force = kNaN;
  Losses losses;
  AudioOptions audio;
  audio.file = "we\"ird\\name\n.wav";
  audio.pickups = {kNaN};
  const std::string j = synth_json(basis, r, excitation, losses, audio, 8, RetractionKind::kCayley, kNaN);
  EXPECT_FALSE(has_non_finite_token(j)) << j;
  EXPECT_NE(j.find("\"file\": \"we\\\"ird\\\\name\\n.wav\""), std::string::npos) << j;
  EXPECT_NE(j.find("\"lowest_hz\": null"), std::string::npos) << j;
  EXPECT_NE(j.find("\"scale\": null"), std::string::npos) << j;
  EXPECT_NE(j.find("\"pickups\": [null]"), std::string::npos) << j;
  EXPECT_NE(j.find("\"max_force\": null"), std::string::npos) << j;
}

TEST(Reports, ModesJsonWithNonFiniteFrequencies) {
  BeamModel model;  // only elements() and properties are read
  ModesResult result;
  Mode m;
  m.frequency_hz = kNaN;
  m.share_axial = kInf;
  m.plane = 3;
  result.modes = {m};
  const std::string j = modes_json(model, RetractionKind::kExp, result);
  EXPECT_FALSE(has_non_finite_token(j)) << j;
  EXPECT_NE(j.find("\"frequencies_hz\": [null]"), std::string::npos) << j;
  EXPECT_NE(j.find("\"planes\": [\"e3\"]"), std::string::npos) << j;
  EXPECT_EQ(j.find("closed_form_hz"), std::string::npos) << "no string, no closed forms";
}

}  // namespace
}  // namespace liebeam
