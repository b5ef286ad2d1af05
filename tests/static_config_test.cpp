/// @file static_config_test.cpp
/// The [static] section of the config (config.hpp, ConfigUse::kStatic) and
/// the static examples: keys and defaults, bad values naming the key and
/// its line, [integrator]/duration optional for static only, and the
/// roll-up / bend45 examples solving to their closed form / published tip.

#include <gtest/gtest.h>

#include <numbers>
#include <string>

#include "liebeam/config.hpp"
#include "liebeam/statics.hpp"

namespace liebeam {
namespace {

const std::string kStatic = R"([beam]
length = 2.0
elements = 4

[beam.stiffness]
EA = 100.0
GA = 100.0
GJ = 1.0
EI = 1.0

[beam.inertia]
rhoA = 1.0
rhoJ = [0.02, 0.01, 0.01]

[boundary]
start = "clamped"

[static]
map = "cayley"
load_steps = 4
tolerance = 1e-11
max_iterations = 7
max_bisections = 3
)";

std::string error_of(const std::string& text, ConfigUse use = ConfigUse::kStatic,
                     const std::vector<std::string>& sets = {}) {
  try {
    parse_config(text, "s.toml", sets, use);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}

#define EXPECT_CONTAINS(haystack, needle)                                                   \
  do {                                                                                      \
    const std::string h_ = (haystack), n_ = (needle);                                       \
    EXPECT_NE(h_.find(n_), std::string::npos) << "message: " << h_ << "\nexpected: " << n_; \
  } while (0)

TEST(StaticConfig, KeysAreRead) {
  const SimulationConfig c = parse_config(kStatic, "s.toml", {}, ConfigUse::kStatic);
  EXPECT_EQ(c.statics.map, RetractionKind::kCayley);
  EXPECT_EQ(c.statics.load_steps, 4);
  EXPECT_EQ(c.statics.tolerance, 1e-11);
  EXPECT_EQ(c.statics.max_iterations, 7);
  EXPECT_EQ(c.statics.max_bisections, 3);
  EXPECT_EQ(c.duration, 0);  // no [integrator]: fine for static
}

TEST(StaticConfig, DefaultsWhenAbsent) {
  const std::string text = kStatic.substr(0, kStatic.find("[static]"));
  const SimulationConfig c = parse_config(text, "s.toml", {}, ConfigUse::kStatic);
  const StaticOptions d;
  EXPECT_EQ(c.statics.map, RetractionKind::kExp);
  EXPECT_EQ(c.statics.load_steps, d.load_steps);
  EXPECT_EQ(c.statics.tolerance, d.tolerance);
  EXPECT_EQ(c.statics.max_iterations, d.max_iterations);
  EXPECT_EQ(c.statics.max_bisections, d.max_bisections);
}

// Without static.map the static solve uses the integrator's map when the
// config gives one (else exp); static.map, when given, wins.
TEST(StaticConfig, MapFollowsTheIntegratorUnlessGiven) {
  const std::string no_static = kStatic.substr(0, kStatic.find("[static]"));
  for (const char* map : {"cayley", "exp"}) {
    const SimulationConfig c = parse_config(no_static + "[integrator]\nmap = \"" + map + "\"\n",
                                            "s.toml", {}, ConfigUse::kStatic);
    EXPECT_EQ(to_string(c.statics.map), std::string(map));
  }
  const SimulationConfig given =
      parse_config(kStatic + "[integrator]\nmap = \"exp\"\n", "s.toml", {}, ConfigUse::kStatic);
  EXPECT_EQ(given.statics.map, RetractionKind::kCayley);  // kStatic's [static] map
}

TEST(StaticConfig, BadValuesNameTheKeyAndLine) {
  const auto with = [](const std::string& from, const std::string& to) {
    std::string t = kStatic;
    t.replace(t.find(from), from.size(), to);
    return t;
  };
  EXPECT_CONTAINS(error_of(with("load_steps = 4", "load_steps = 0")),
                  "s.toml:20:1: static.load_steps = 0 violates 1 ≤ load_steps ≤ 1000000");
  EXPECT_CONTAINS(error_of(with("tolerance = 1e-11", "tolerance = 2")),
                  "static.tolerance = 2 violates 0 < tolerance < 1");
  EXPECT_CONTAINS(error_of(with("max_iterations = 7", "max_iterations = 1.5")),
                  "static.max_iterations = 1.5 must be an integer");
  EXPECT_CONTAINS(error_of(with("max_bisections = 3", "max_bisections = 31")),
                  "static.max_bisections = 31 violates 0 ≤ max_bisections ≤ 30");
  EXPECT_CONTAINS(error_of(with("map = \"cayley\"", "map = \"log\"")),
                  "static.map = \"log\" must be one of \"exp\", \"cayley\"");
  EXPECT_CONTAINS(error_of(with("max_bisections = 3", "max_bisection = 3")),
                  "unknown key 'static.max_bisection' (did you mean 'static.max_bisections'?)");
  EXPECT_CONTAINS(error_of(kStatic, ConfigUse::kStatic, {"static.load_steps=-2"}),
                  "--set static.load_steps=-2");
}

// simulate still needs [integrator] with a duration, and says where static runs.
TEST(StaticConfig, DurationIsRequiredBySimulateOnly) {
  EXPECT_CONTAINS(error_of(kStatic, ConfigUse::kSimulate),
                  "missing table [integrator] (needs at least duration); a config with [static] "
                  "runs with `liebeam static`");
  const std::string with_integrator = kStatic + "\n[integrator]\ndt = 1e-3\n";
  EXPECT_CONTAINS(error_of(with_integrator, ConfigUse::kSimulate),
                  "missing key 'integrator.duration'");
  EXPECT_EQ(error_of(with_integrator, ConfigUse::kStatic), "no error");
  // An [integrator] table read for static is still checked.
  EXPECT_CONTAINS(error_of(kStatic + "\n[integrator]\ndt = -1\n"), "integrator.dt = -1 violates dt > 0");
}

// The examples as printed: roll-up closes the circle to round-off, bend45
// reaches the published tip (within 0.1 of Simo–Vu-Quoc, see statics_test).
TEST(StaticConfig, ExamplesSolve) {
  {
    const SimulationConfig c = parse_config(example_config("roll-up"), "<roll-up>", {}, ConfigUse::kStatic);
    EXPECT_EQ(c.statics.map, RetractionKind::kExp);
    const double EI = c.model.properties.stiffness[2], L = c.model.reference.length();
    ASSERT_EQ(c.model.loads.size(), 1u);
    EXPECT_NEAR(c.model.loads[0].vector.z(), 2 * std::numbers::pi * EI / L, 1e-15);
    const StaticResult r = solve_static(c.model, c.statics);
    ASSERT_TRUE(r.converged) << r.message;
    EXPECT_LE(r.poses.back().r.norm(), 1e-13 * L);
  }
  {
    const SimulationConfig c = parse_config(example_config("bend45"), "<bend45>", {}, ConfigUse::kStatic);
    EXPECT_EQ(c.model.elements(), 8);
    EXPECT_NEAR(c.model.reference.poses.back().r.x(), 29.29, 0.01);
    EXPECT_NEAR(c.model.reference.poses.back().r.y(), 70.71, 0.01);
    const StaticResult r = solve_static(c.model, c.statics);
    ASSERT_TRUE(r.converged) << r.message;
    const Vector3 svq(15.79, 47.23, 53.37);
    EXPECT_LE((r.poses.back().r - svq).cwiseAbs().maxCoeff(), 0.1) << r.poses.back().r.transpose();
  }
}

}  // namespace
}  // namespace liebeam
