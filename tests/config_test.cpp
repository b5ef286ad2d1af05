/// @file config_test.cpp
/// TOML configuration (config.hpp): the built-in examples, --set overrides,
/// and one test per class of bad input, each checking that the ConfigError
/// message names the key (and the file:line:column for file input).

#include "liebeam/config.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "liebeam/integrator.hpp"

namespace liebeam {
namespace {

constexpr const char* kSource = "t.toml";

/// A minimal valid config: straight beam, direct constants, 4 elements.
const std::string kBase = R"([beam]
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

[integrator]
dt = 1e-3
duration = 0.01
)";

/// 1-based line of the first occurrence of `needle` in `text`.
int line_of(const std::string& text, const std::string& needle) {
  const size_t pos = text.find(needle);
  EXPECT_NE(pos, std::string::npos) << needle;
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + pos, '\n'));
}

/// "t.toml:<line of needle>:1: "
std::string at(const std::string& text, const std::string& needle) {
  return std::string(kSource) + ":" + std::to_string(line_of(text, needle)) + ":1: ";
}

/// Replaces the first occurrence of `from` (must exist).
std::string edit(std::string text, const std::string& from, const std::string& to) {
  const size_t pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  if (pos != std::string::npos) text.replace(pos, from.size(), to);
  return text;
}

/// The ConfigError message of parsing `text`, or "<no error>".
std::string error_of(const std::string& text, const std::vector<std::string>& overrides = {}) {
  try {
    parse_config(text, kSource, overrides);
  } catch (const ConfigError& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.find('\n'), std::string::npos) << "not one line: " << m;
    return m;
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a ConfigError: " << e.what();
    return e.what();
  }
  return "<no error>";
}

#define EXPECT_CONTAINS(haystack, needle)                                                   \
  do {                                                                                      \
    const std::string h_ = (haystack), n_ = (needle);                                       \
    EXPECT_NE(h_.find(n_), std::string::npos) << "message: " << h_ << "\nexpected: " << n_; \
  } while (0)

// ------------------------------------------------------------------ examples

TEST(ConfigExamples, ListContainsDefaultAndKnownOnes) {
  const auto names = example_names();
  for (const char* n : {kDefaultExample, "flying-beam", "pinned-pendulum"})
    EXPECT_NE(std::find(names.begin(), names.end(), n), names.end()) << n;
}

TEST(ConfigExamples, EveryExampleParsesValidatesAndIsBelowTheStableStep) {
  for (const std::string& name : example_names()) {
    SCOPED_TRACE(name);
    const std::string text = example_config(name);
    EXPECT_EQ(text.rfind("# liebeam example: " + name, 0), 0u) << "commented header";
    // Static examples (no [integrator]) are checked in static_config_test.cpp.
    if (text.find("\n[static]") != std::string::npos && text.find("\n[integrator]") == std::string::npos)
      continue;
    const SimulationConfig c = parse_config(text, "<" + name + ">");
    EXPECT_NO_THROW(c.model.validate());
    EXPECT_NO_THROW(c.integrator.validate());
    EXPECT_GT(c.duration, 0);
    if (c.integrator.scheme == Scheme::kExplicit) {
      // Comfortably stable (factor 2), and the integrator accepts it.
      EXPECT_LE(c.integrator.dt, 0.5 * stable_time_step(c.model));
      EXPECT_NO_THROW(make_integrator(c.model, c.initial, c.integrator));
    } else {
      // The coupled schemes have no CFL limit to check; the integrator builds.
      EXPECT_NO_THROW(make_integrator(c.model, c.initial, c.integrator));
    }
    // Runs in about a second or less: bounded node-steps. The sound examples
    // make one second of audio at 44.1/48 kHz (README "Sound": their run
    // times), a few million node-steps.
    const double node_steps = c.duration / c.integrator.dt * c.model.nodes();
    EXPECT_LT(node_steps, c.audio ? 3.5e6 : 1e6);
  }
}

TEST(ConfigExamples, UnknownExampleListsKnownNames) {
  try {
    example_config("flying-bean");
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_CONTAINS(e.what(), "unknown example 'flying-bean'");
    EXPECT_CONTAINS(e.what(), "flying-beam");
  }
}

TEST(ConfigExamples, FlyingBeamIsAFreeArcWithUniformVelocity) {
  const SimulationConfig c = parse_config(example_config("flying-beam"), "<flying-beam>");
  EXPECT_EQ(c.model.elements(), 16);
  EXPECT_NEAR(c.model.reference.length(), 10.0, 1e-12);
  EXPECT_EQ(c.model.start, Support::kFree);
  EXPECT_EQ(c.model.end, Support::kFree);
  EXPECT_TRUE(c.model.loads.empty());
  EXPECT_EQ(c.integrator.scheme, Scheme::kExplicit);
  EXPECT_EQ(c.integrator.map, RetractionKind::kCayley);
  Vector6 stiffness, inertia;
  stiffness << 100, 100, 100, 1e4, 1e4, 1e4;
  inertia << 20, 10, 10, 1, 1, 1;
  EXPECT_EQ(c.model.properties.stiffness, stiffness);
  EXPECT_EQ(c.model.properties.inertia, inertia);
  EXPECT_GT(c.initial.velocity.norm(), 0);
  EXPECT_GT(c.initial.angular_velocity.norm(), 0);
  // Pre-curved: a quarter circle ends at (R, R, 0), R = 10/(π/2).
  const double R = 10 / (std::numbers::pi / 2);
  const Vector3 end = c.model.reference.poses.back().r;
  EXPECT_NEAR((end - Vector3(R, R, 0)).norm(), 0, 1e-12);
}

// ------------------------------------------------------------------ values

TEST(ConfigValues, DefaultsOfAMinimalConfig) {
  const SimulationConfig c = parse_config(kBase, kSource);
  EXPECT_EQ(c.model.elements(), 4);
  EXPECT_EQ(c.model.start, Support::kFree);
  EXPECT_EQ(c.model.end, Support::kFree);
  EXPECT_EQ(c.integrator.map, RetractionKind::kCayley);
  EXPECT_EQ(c.integrator.tolerance, IntegratorOptions{}.tolerance);
  EXPECT_EQ(c.integrator.max_iterations, IntegratorOptions{}.max_iterations);
  EXPECT_FALSE(c.integrator.allow_unstable_time_step);
  EXPECT_EQ(c.output.dir, "out");
  EXPECT_EQ(c.output.every, 1);
  EXPECT_EQ(c.initial.velocity, Vector3::Zero());
  EXPECT_TRUE(c.initial.body_twists.empty());
  EXPECT_NEAR((c.model.reference.poses.back().r - Vector3(2, 0, 0)).norm(), 0, 1e-15);
}

TEST(ConfigValues, SectionAndMaterialGiveTheStiffnesses) {
  const std::string text = edit(kBase, R"([beam.stiffness]
EA = 100.0
GA = 100.0
GJ = 1.0
EI = 1.0

[beam.inertia]
rhoA = 1.0
rhoJ = [0.02, 0.01, 0.01]
)",
                                R"([beam.section]
type = "circle"
radius = 0.1

[beam.material]
density = 2.0
young = 1000.0
poisson = 0.25
)");
  const SimulationConfig c = parse_config(text, kSource);
  const double A = std::numbers::pi * 0.01, I = std::numbers::pi * 1e-4 / 4;
  const double G = 1000.0 / (2 * 1.25);
  const Vector6& k = c.model.properties.stiffness;
  EXPECT_NEAR(k[3], 1000.0 * A, 1e-12);
  EXPECT_NEAR(k[4], G * A, 1e-12);
  EXPECT_NEAR(k[1], 1000.0 * I, 1e-12);
  EXPECT_NEAR(k[0], G * 2 * I, 1e-12);
  EXPECT_NEAR(c.model.properties.inertia[3], 2.0 * A, 1e-14);
}

TEST(ConfigValues, PerAxisStiffnessesOverrideTheCommonOne) {
  const std::string text = edit(kBase, "EI = 1.0\n", "EI = 1.0\nEI3 = 3.0\nGA2 = 50.0\n");
  const SimulationConfig c = parse_config(text, kSource);
  const Vector6& k = c.model.properties.stiffness;
  EXPECT_EQ(k[1], 1.0);    // EI2 from EI
  EXPECT_EQ(k[2], 3.0);    // EI3
  EXPECT_EQ(k[4], 50.0);   // GA2
  EXPECT_EQ(k[5], 100.0);  // GA3 from GA
}

TEST(ConfigValues, ArcFromLengthAndRadius) {
  const std::string text =
      edit(kBase, "length = 2.0\n", "shape = \"arc\"\nlength = 2.0\nradius = 2.0\n");
  const SimulationConfig c = parse_config(text, kSource);
  // 1 rad of a circle of radius 2 bending toward +y: end at (2 sin 1, 2(1 − cos 1)).
  const Vector3 end = c.model.reference.poses.back().r;
  EXPECT_NEAR((end - Vector3(2 * std::sin(1.0), 2 * (1 - std::cos(1.0)), 0)).norm(), 0, 1e-12);
}

TEST(ConfigValues, NodeListShape) {
  const std::string text =
      edit(edit(kBase, "length = 2.0\n", "shape = \"nodes\"\n"), "elements = 4\n",
           "nodes = [ { position = [0, 0, 0] },\n"
           "          { position = [1, 0, 0], rotation_vector = [0, 0, 0.1] },\n"
           "          { position = [2, 0.1, 0] } ]\n");
  const SimulationConfig c = parse_config(text, kSource);
  EXPECT_EQ(c.model.nodes(), 3);
  EXPECT_NEAR(rotation_angle(c.model.reference.poses[1].R), 0.1, 1e-15);
  EXPECT_NEAR(c.model.reference.element_lengths[1], std::hypot(1.0, 0.1), 1e-15);
}

TEST(ConfigValues, LoadsBoundaryInitialAndOutput) {
  const std::string text = kBase + R"(
[boundary]
start = "clamped"
end = "pinned"

[[loads]]
type = "force"
node = "end"
vector = [0, 0, -1]
profile = "ramp"
times = [0.0, 0.5]

[[loads]]
type = "moment"
node = 2
vector = [1, 0, 0]
profile = "table"
times = [0, 1, 2]
values = [0, 1, 0]

[[loads]]
type = "gravity"
vector = [0, 0, -9.81]

[initial]
angular_velocity = [0, 0, 1]

[output]
dir = "results"
every = 7
)";
  const SimulationConfig c = parse_config(text, kSource);
  EXPECT_EQ(c.model.start, Support::kClamped);
  EXPECT_EQ(c.model.end, Support::kPinned);
  ASSERT_EQ(c.model.loads.size(), 3u);
  EXPECT_EQ(c.model.loads[0].kind, Load::Kind::kForce);
  EXPECT_EQ(c.model.loads[0].node, 4);
  EXPECT_EQ(c.model.loads[0].profile.kind, TimeProfile::Kind::kRamp);
  EXPECT_DOUBLE_EQ(c.model.loads[0].profile(0.25), 0.5);
  EXPECT_EQ(c.model.loads[1].kind, Load::Kind::kMoment);
  EXPECT_EQ(c.model.loads[1].node, 2);
  EXPECT_DOUBLE_EQ(c.model.loads[1].profile(1.5), 0.5);
  EXPECT_EQ(c.model.loads[2].kind, Load::Kind::kGravity);
  EXPECT_EQ(c.model.loads[2].vector, Vector3(0, 0, -9.81));
  EXPECT_EQ(c.initial.angular_velocity, Vector3(0, 0, 1));
  EXPECT_EQ(c.output.dir, "results");
  EXPECT_EQ(c.output.every, 7);
}

TEST(ConfigValues, PerNodeTwists) {
  const std::string text = kBase + R"(
[initial]
twists = [[0, 0, 1, 0, 0, 0], [0, 0, 1, 0, 0, 0], [0, 0, 1, 0, 0, 0],
          [0, 0, 1, 0, 0, 0], [0, 0, 1, 0.5, 0, 0]]
)";
  const SimulationConfig c = parse_config(text, kSource);
  ASSERT_EQ(c.initial.body_twists.size(), 5u);
  EXPECT_EQ(c.initial.body_twists[4][3], 0.5);
}

// initial.about: the whole beam turns rigidly about a point. Lumped masses
// m_a, total M (ρA L = 2 here), centre of mass x̄ = (1, 0, 0): the momentum
// of ṙ_a = v + ω × (r_a − c) is M (v + ω × (x̄ − c)), zero about x̄ at v = 0;
// its angular momentum about x̄ is ω Σ m_a |r_a − x̄|² + Σ ℓ_a ρJ ω (the
// sections spin with the beam).
TEST(ConfigValues, RigidRotationAboutAPoint) {
  for (const auto& [about, p_expected] :
       {std::pair{Vector3(1, 0, 0), Vector3(0, 0, 0)}, {Vector3(0, 0, 0), Vector3(0, 2, 0)}}) {
    char text[200];
    std::snprintf(text, sizeof text, "\n[initial]\nangular_velocity = [0, 0, 1]\nabout = [%g, %g, %g]\n",
                  about.x(), about.y(), about.z());
    const SimulationConfig c = parse_config(kBase + text, kSource);
    ASSERT_EQ(c.initial.body_twists.size(), 5u);
    auto integ = make_integrator(c.model, c.initial, c.integrator);
    const Vector6 m = integ->diagnostics().momentum;
    EXPECT_LT((linear(m) - p_expected).norm(), 1e-14) << linear(m).transpose();
    if (about.x() == 1) {
      // Lumped masses 0.25, 0.5, 0.5, 0.5, 0.25 at x = 0 … 2; ρJ₃ = 0.01 over L = 2.
      const double expected = 0.25 * 1 + 0.5 * 0.25 + 0 + 0.5 * 0.25 + 0.25 * 1 + 2 * 0.01;
      EXPECT_NEAR(angular(m).z(), expected, 1e-14);
    }
  }
  EXPECT_CONTAINS(error_of(kBase + "\n[initial]\nabout = [0, 0, 0]\ntwists = [[0, 0, 0, 0, 0, 0]]\n"),
                  "cannot be combined with initial.twists");
}

// A prestressed [string] starts on its stretched line (paper eq. 19): a
// rigid rotation about a point is a rigid motion of those poses,
// ṙ_b − ṙ_a = ω × (r_b − r_a) for every element (at the unstretched
// reference instead, the velocities would miss by the stretch α = T/EA,
// 3e-3 here, and the string would start with a strain rate).
TEST(ConfigValues, RigidRotationOfAStretchedStringIsRigidAtItsInitialPoses) {
  const std::string text = R"([string]
length = 0.62
elements = 10
diameter = 1e-3
density = 7850.0
young = 2e11
poisson = 0.3
tension = 670.0

[initial]
angular_velocity = [0.0, 0.0, 2.0]
about = [0.31, 0.0, 0.0]

[integrator]
duration = 1e-3
)";
  const SimulationConfig c = parse_config(text, kSource);
  ASSERT_TRUE(c.string);
  ASSERT_GT(c.string->stretch, 1e-3);
  const std::vector<Se3>& g = c.initial.poses;
  ASSERT_EQ(g.size(), 11u);
  EXPECT_NEAR(g.back().r.x(), 0.62, 1e-12);  // the stretched line
  const std::vector<Vector6> xi = c.initial.twists(g);
  const Vector3 w(0, 0, 2);
  for (std::size_t a = 0; a + 1 < g.size(); ++a) {
    const Vector3 va = g[a].R * linear(xi[a]), vb = g[a + 1].R * linear(xi[a + 1]);
    const Vector3 expected = w.cross(g[a + 1].r - g[a].r);
    EXPECT_LT((vb - va - expected).norm(), 1e-12 * expected.norm()) << "element " << a;
    EXPECT_LT((g[a].R * angular(xi[a]) - w).norm(), 1e-15);
  }
}

// ------------------------------------------------------------------ overrides

TEST(ConfigOverrides, ValuesAreTomlOrBareStrings) {
  const SimulationConfig c =
      parse_config(kBase, kSource,
                   {"beam.elements=8", "integrator.map=exp", "integrator.dt = 5e-4",
                    "output.dir=/tmp/some where", "output.every=3",
                    "integrator.allow_unstable_time_step=true", "boundary.start=\"pinned\""});
  EXPECT_EQ(c.model.elements(), 8);
  EXPECT_EQ(c.integrator.map, RetractionKind::kExp);
  EXPECT_EQ(c.integrator.dt, 5e-4);
  EXPECT_EQ(c.output.dir, "/tmp/some where");  // created [output]
  EXPECT_EQ(c.output.every, 3);
  EXPECT_TRUE(c.integrator.allow_unstable_time_step);
  EXPECT_EQ(c.model.start, Support::kPinned);  // created [boundary]
}

TEST(ConfigOverrides, ArraysAndWholeLoadList) {
  const SimulationConfig c =
      parse_config(kBase, kSource,
                   {"initial.velocity=[1, 2, 3]", "loads=[{type=\"gravity\", vector=[0, 0, -1]}]"});
  EXPECT_EQ(c.initial.velocity, Vector3(1, 2, 3));
  ASSERT_EQ(c.model.loads.size(), 1u);
  EXPECT_EQ(c.model.loads[0].kind, Load::Kind::kGravity);
}

TEST(ConfigOverrides, LaterOverrideWins) {
  const SimulationConfig c = parse_config(kBase, kSource, {"beam.elements=8", "beam.elements=6"});
  EXPECT_EQ(c.model.elements(), 6);
}

TEST(ConfigOverrides, UnknownKeyIsAnError) {
  EXPECT_EQ(error_of(kBase, {"beam.lenght=3"}),
            "--set beam.lenght=3: unknown key 'beam.lenght' (did you mean 'beam.length'?)");
  EXPECT_CONTAINS(error_of(kBase, {"bem.length=3"}), "unknown key 'bem'");
  EXPECT_CONTAINS(error_of(kBase, {"beam.length.x=3"}), "'beam.length' is a value");
}

TEST(ConfigOverrides, BadValueNamesTheOverride) {
  EXPECT_EQ(error_of(kBase, {"beam.length=-2"}),
            "--set beam.length=-2: beam.length = -2 violates length > 0");
  EXPECT_EQ(error_of(kBase, {"beam.elements=ten"}),
            "--set beam.elements=ten: beam.elements = \"ten\" must be an integer");
  EXPECT_CONTAINS(error_of(kBase, {"integrator.dt=nan"}), "integrator.dt = nan must be finite");
}

TEST(ConfigOverrides, LoadEntriesAndMalformedSpecsAreRejected) {
  const std::string with_load = kBase + "\n[[loads]]\ntype = \"gravity\"\nvector = [0, 0, -1]\n";
  EXPECT_CONTAINS(error_of(with_load, {"loads.0.vector=[0,0,1]"}),
                  "--set cannot address entries of 'loads'");
  EXPECT_CONTAINS(error_of(kBase, {"beam.length"}), "--set beam.length: expected key=value");
  EXPECT_CONTAINS(error_of(kBase, {"beam..length=1"}), "not a dotted key path");
}

// ------------------------------------------------------------------ bad input

TEST(ConfigErrors, ParseErrorGivesFileLineColumn) {
  const std::string text = edit(kBase, "elements = 4", "elements = = 4");
  const std::string m = error_of(text);
  EXPECT_EQ(m.rfind(std::string(kSource) + ":3:", 0), 0u) << m;
}

TEST(ConfigErrors, UnknownKeySuggestsTheNearestOne) {
  const std::string text = edit(kBase, "length = 2.0", "lenght = 2.0");
  EXPECT_EQ(error_of(text),
            at(text, "lenght") + "unknown key 'beam.lenght' (did you mean 'beam.length'?)");
}

TEST(ConfigErrors, UnknownKeyInTheWrongTableSuggestsTheRightOne) {
  const std::string text = edit(kBase, "elements = 4\n", "elements = 4\ndt = 0.1\n");
  EXPECT_EQ(error_of(text),
            at(text, "dt = 0.1") + "unknown key 'beam.dt' (did you mean 'integrator.dt'?)");
}

TEST(ConfigErrors, UnknownTableAndUnknownKeyWithoutSuggestion) {
  const std::string t1 = kBase + "\n[bema]\nx = 1\n";
  EXPECT_CONTAINS(error_of(t1), "unknown key 'bema' (did you mean 'beam'?)");
  const std::string t2 = kBase + "\n[output]\nfrobnicate = 1\n";
  EXPECT_EQ(error_of(t2), at(t2, "frobnicate") + "unknown key 'output.frobnicate'");
}

TEST(ConfigErrors, WrongTypeNamesKeyAndExpectedType) {
  const std::string t1 = edit(kBase, "elements = 4", "elements = \"ten\"");
  EXPECT_EQ(error_of(t1), at(t1, "elements") + "beam.elements = \"ten\" must be an integer");
  const std::string t2 = edit(kBase, "elements = 4", "elements = 4.5");
  EXPECT_CONTAINS(error_of(t2), "beam.elements = 4.5 must be an integer");
  const std::string t3 = edit(kBase, "length = 2.0", "length = \"2\"");
  EXPECT_CONTAINS(error_of(t3), "beam.length = \"2\" must be a number");
  const std::string t4 = edit(kBase, "rhoJ = [0.02, 0.01, 0.01]", "rhoJ = [0.02, 0.01]");
  EXPECT_CONTAINS(error_of(t4), "beam.inertia.rhoJ = [0.02, 0.01] must be an array of 3 numbers");
  const std::string t5 = kBase + "\n[integrator.map]\nx = 1\n";
  EXPECT_CONTAINS(error_of(t5), "integrator.map");
}

TEST(ConfigErrors, ImpossibleValuesNameTheKey) {
  const std::string t1 = edit(kBase, "length = 2.0", "length = -1");
  EXPECT_EQ(error_of(t1), at(t1, "length") + "beam.length = -1 violates length > 0");
  const std::string t2 = edit(kBase, "elements = 4", "elements = 0");
  EXPECT_EQ(error_of(t2),
            at(t2, "elements") + "beam.elements = 0 violates 1 ≤ elements ≤ 100000");
  const std::string t3 = edit(kBase, "dt = 1e-3", "dt = 0.0");
  EXPECT_EQ(error_of(t3), at(t3, "dt =") + "integrator.dt = 0 violates dt > 0");
  const std::string t4 = edit(kBase, "dt = 1e-3", "dt = -1e-3");
  EXPECT_CONTAINS(error_of(t4), "integrator.dt = -0.001 violates dt > 0");
  const std::string t5 = edit(kBase, "EA = 100.0", "EA = 0");
  EXPECT_CONTAINS(error_of(t5), "beam.stiffness.EA = 0 violates EA > 0");
  const std::string t6 = edit(kBase, "duration = 0.01", "duration = -5");
  EXPECT_CONTAINS(error_of(t6), "integrator.duration = -5 violates duration > 0");
  EXPECT_CONTAINS(error_of(kBase, {"output.every=0"}), "output.every = 0 violates");
  EXPECT_CONTAINS(error_of(kBase, {"integrator.tolerance=2"}), "integrator.tolerance = 2 violates");
  EXPECT_CONTAINS(error_of(kBase, {"integrator.max_iterations=0"}),
                  "integrator.max_iterations = 0 violates");
}

TEST(ConfigErrors, UnknownEnumeratedNames) {
  EXPECT_EQ(error_of(kBase, {"integrator.scheme=newmark"}),
            "--set integrator.scheme=newmark: integrator.scheme = \"newmark\" must be one of "
            "\"explicit\", \"implicit\", \"energy-momentum\"");
  EXPECT_CONTAINS(error_of(kBase, {"integrator.map=quaternion"}),
                  "integrator.map = \"quaternion\" must be one of \"cayley\", \"exp\"");
  EXPECT_CONTAINS(error_of(kBase, {"boundary.end=welded"}),
                  "boundary.end = \"welded\" must be one of \"free\", \"pinned\", \"clamped\"");
  EXPECT_CONTAINS(error_of(kBase, {"beam.shape=spiral"}), "beam.shape = \"spiral\" must be one of");
  const std::string t = kBase + "\n[[loads]]\ntype = \"torque\"\nnode = 1\nvector = [1, 0, 0]\n";
  EXPECT_EQ(error_of(t), at(t, "type = \"torque\"") +
                             "loads[0].type = \"torque\" must be one of \"force\", \"moment\", "
                             "\"gravity\", \"distributed-force\", \"distributed-moment\"");
}

TEST(ConfigErrors, LoadNodeOutOfRangeAndBadProfiles) {
  const std::string load = "\n[[loads]]\ntype = \"force\"\nnode = 5\nvector = [0, 0, 1]\n";
  const std::string t1 = kBase + load;
  EXPECT_EQ(error_of(t1),
            at(t1, "node = 5") + "loads[0].node = 5 violates 0 ≤ node ≤ 4 (the beam has 5 nodes)");
  EXPECT_CONTAINS(error_of(kBase + edit(load, "node = 5", "node = -1")),
                  "loads[0].node = -1 violates");
  EXPECT_CONTAINS(error_of(kBase + edit(load, "node = 5", "node = \"middle\"")),
                  "loads[0].node = \"middle\" must be \"start\", \"end\" or an integer index");
  EXPECT_CONTAINS(error_of(kBase + edit(load, "node = 5", "")), "missing key 'loads[0].node'");
  const std::string ramp = edit(load, "node = 5", "node = 1\nprofile = \"ramp\"\ntimes = [1, 0]");
  EXPECT_CONTAINS(error_of(kBase + ramp), "loads[0].times = [1, 0] violates t0 < t1");
  const std::string table =
      edit(load, "node = 5", "node = 1\nprofile = \"table\"\ntimes = [0, 1]\nvalues = [1]");
  EXPECT_CONTAINS(error_of(kBase + table), "loads[0].values has 1 entries");
  const std::string gravity_node =
      edit(edit(load, "\"force\"", "\"gravity\""), "node = 5", "node = 1");
  EXPECT_CONTAINS(error_of(kBase + gravity_node),
                  "key 'loads[0].node' is not used by type = \"gravity\"");
}

TEST(ConfigErrors, NanAndInfAreRejectedEverywhere) {
  const std::string t1 = edit(kBase, "length = 2.0", "length = nan");
  EXPECT_EQ(error_of(t1), at(t1, "length") + "beam.length = nan must be finite");
  const std::string t2 = edit(kBase, "rhoA = 1.0", "rhoA = inf");
  EXPECT_CONTAINS(error_of(t2), "beam.inertia.rhoA = inf must be finite");
  const std::string t3 = edit(kBase, "rhoJ = [0.02, 0.01, 0.01]", "rhoJ = [0.02, nan, 0.01]");
  EXPECT_CONTAINS(error_of(t3), "beam.inertia.rhoJ = [0.02, nan, 0.01] must be finite");
  EXPECT_CONTAINS(error_of(kBase, {"initial.velocity=[0, inf, 0]"}),
                  "initial.velocity = [0, inf, 0] must be finite");
}

TEST(ConfigErrors, SectionMaterialAndStiffnessInertiaAreMutuallyExclusive) {
  const std::string text = kBase +
                           "\n[beam.section]\ntype = \"circle\"\nradius = 0.1\n"
                           "\n[beam.material]\ndensity = 1.0\nyoung = 1.0\npoisson = 0.3\n";
  const std::string m = error_of(text);
  EXPECT_CONTAINS(m, "cannot be combined with [beam.section]/[beam.material]");
  EXPECT_EQ(m.rfind(std::string(kSource) + ":", 0), 0u) << m;
  // And the pairs are pairs.
  const std::string no_inertia =
      edit(kBase, "[beam.inertia]\nrhoA = 1.0\nrhoJ = [0.02, 0.01, 0.01]\n", "");
  EXPECT_CONTAINS(error_of(no_inertia), "missing table [beam.inertia]");
  const std::string neither =
      edit(no_inertia, "[beam.stiffness]\nEA = 100.0\nGA = 100.0\nGJ = 1.0\nEI = 1.0\n", "");
  EXPECT_CONTAINS(error_of(neither), "missing [beam.section] + [beam.material] or");
}

TEST(ConfigErrors, ShearModulusAndPoissonAreExclusive) {
  const std::string base = edit(kBase,
                                "[beam.stiffness]\nEA = 100.0\nGA = 100.0\nGJ = 1.0\nEI = 1.0\n"
                                "\n[beam.inertia]\nrhoA = 1.0\nrhoJ = [0.02, 0.01, 0.01]\n",
                                "[beam.section]\ntype = \"rectangle\"\nwidth = 0.1\nheight = 0.2\n"
                                "\n[beam.material]\ndensity = 1.0\nyoung = 10.0\n");
  const auto with = [&base](const std::string& keys) {
    return edit(base, "young = 10.0\n", "young = 10.0\n" + keys);
  };
  EXPECT_CONTAINS(error_of(with("shear_modulus = 4.0\npoisson = 0.3\n")),
                  "beam.material.shear_modulus and beam.material.poisson are mutually exclusive");
  EXPECT_CONTAINS(error_of(base), "missing key 'beam.material.shear_modulus'");
  EXPECT_CONTAINS(error_of(with("poisson = 0.7\n")), "beam.material.poisson = 0.7 violates");
  EXPECT_NO_THROW(parse_config(with("shear_modulus = 4.0\n"), kSource));
  // A key of another section type is not silently ignored.
  EXPECT_CONTAINS(error_of(with("poisson = 0.3\n"), {"beam.section.radius=1"}),
                  "key 'beam.section.radius' is not used by beam.section.type = \"rectangle\"");
}

TEST(ConfigErrors, KeysOfAnotherShapeAreNotIgnored) {
  const std::string t1 = edit(kBase, "elements = 4\n", "elements = 4\nradius = 3.0\n");
  EXPECT_EQ(error_of(t1),
            at(t1, "radius") + "key 'beam.radius' is only used with beam.shape = \"arc\"");
  EXPECT_CONTAINS(error_of(kBase, {"beam.shape=arc", "beam.radius=1", "beam.angle_deg=90",
                                   "beam.direction=[0,1,0]"}),
                  "key 'beam.direction' is not used with beam.shape = \"arc\"");
}

TEST(ConfigErrors, ArcNeedsTwoConsistentOfLengthRadiusAngle) {
  EXPECT_CONTAINS(error_of(kBase, {"beam.shape=arc"}),
                  "an arc needs two of beam.length, beam.radius, beam.angle_deg");
  EXPECT_CONTAINS(error_of(kBase, {"beam.shape=arc", "beam.radius=1", "beam.angle_deg=90"}),
                  "beam.length = 2 does not match beam.radius × beam.angle_deg");
  EXPECT_CONTAINS(error_of(kBase, {"beam.shape=arc", "beam.radius=0.1"}), "violates angle ≤ 360°");
  EXPECT_CONTAINS(error_of(kBase, {"beam.shape=arc", "beam.angle_deg=90", "beam.tangent=[0, 1, 0]",
                                   "beam.toward_center=[0, 2, 0]"}),
                  "beam.toward_center = [0, 2, 0] violates toward_center not parallel");
}

TEST(ConfigErrors, MissingRequiredKeys) {
  EXPECT_CONTAINS(error_of(edit(kBase, "duration = 0.01\n", "")),
                  "missing key 'integrator.duration'");
  EXPECT_CONTAINS(error_of(edit(kBase, "length = 2.0\n", "")), "missing key 'beam.length'");
  EXPECT_CONTAINS(error_of("[integrator]\nduration = 1.0\n"), "missing table [beam]");
}

TEST(ConfigErrors, InitialConditionsMustMatchTheBeam) {
  EXPECT_CONTAINS(error_of(kBase + "\n[initial]\ntwists = [[0, 0, 0, 0, 0, 0]]\n"),
                  "initial.twists has 1 entries, the beam has 5 nodes");
  EXPECT_CONTAINS(error_of(kBase + "\n[initial]\nvelocity = [1, 0, 0]\n"
                                   "twists = [[0, 0, 0, 0, 0, 0]]\n"),
                  "key 'initial.velocity' cannot be combined with initial.twists");
  EXPECT_CONTAINS(
      error_of(kBase + "\n[initial]\ntwists = [[0, 0, 0], [0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0],\n"
                       "          [0, 0, 0, 0, 0, 0], [0, 0, 0, 0, 0, 0]]\n"),
      "initial.twists[0] = [0, 0, 0] must be an array of 6 numbers");
}

TEST(ConfigErrors, NodeListNeedsTwoDistinctNodes) {
  const std::string base =
      edit(edit(kBase, "length = 2.0\n", "shape = \"nodes\"\n"), "elements = 4\n", "");
  EXPECT_CONTAINS(error_of(base, {"beam.nodes=[{position = [0, 0, 0]}]"}),
                  "beam.nodes must list at least 2 nodes (has 1)");
  EXPECT_CONTAINS(error_of(base, {"beam.nodes=[{position = [0, 0, 0]}, {position = [0, 0, 0]}]"}),
                  "beam.nodes[1].position = [0, 0, 0] coincides with the previous node");
  EXPECT_CONTAINS(error_of(base, {"beam.nodes=[{position = [0, 0, 0]}, {positon = [1, 0, 0]}]"}),
                  "unknown key 'beam.nodes[1].positon' (did you mean 'beam.nodes[1].position'?)");
  EXPECT_CONTAINS(error_of(base, {"beam.elements=3",
                                  "beam.nodes=[{position = [0, 0, 0]}, {position = [1, 0, 0]}]"}),
                  "key 'beam.elements' is not used with beam.shape = \"nodes\"");
}

// -------------------- damping, driven ends, initial state, distributed loads, file errors

TEST(ConfigDamping, SixTimesNamedTimesAndMassProportional) {
  const SimulationConfig a = parse_config(
      kBase + "\n[damping]\nkelvin_voigt = [1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4]\n"
              "mass_proportional = 0.5\n",
      kSource);
  Vector6 tau;
  tau << 1e-4, 2e-4, 3e-4, 4e-4, 5e-4, 6e-4;
  EXPECT_EQ(a.model.damping.kelvin_voigt, tau);
  EXPECT_EQ(a.model.damping.mass_proportional, 0.5);
  const SimulationConfig b =
      parse_config(kBase + "\n[damping]\naxial = 1e-3\nbending = 2e-3\n", kSource);
  tau << 0, 2e-3, 2e-3, 1e-3, 0, 0;  // torsion, bending ×2, axial, shear ×2
  EXPECT_EQ(b.model.damping.kelvin_voigt, tau);
  EXPECT_EQ(b.model.damping.mass_proportional, 0.0);
  EXPECT_FALSE(parse_config(kBase, kSource).model.damping.active());
}

TEST(ConfigDamping, BadValuesNameTheKey) {
  const std::string t1 = kBase + "\n[damping]\nmass_proportional = -1\n";
  EXPECT_CONTAINS(error_of(t1), at(t1, "mass_proportional") +
                                    "damping.mass_proportional = -1 violates");
  const std::string t2 = kBase + "\n[damping]\nkelvin_voigt = [1, 2, 3]\n";
  EXPECT_CONTAINS(error_of(t2), at(t2, "kelvin_voigt") + "damping.kelvin_voigt = [1, 2, 3] must be an array of 6 numbers");
  const std::string t3 = kBase + "\n[damping]\nkelvin_voigt = [0, 0, 0, -1, 0, 0]\n";
  EXPECT_CONTAINS(error_of(t3), "damping.kelvin_voigt = [0, 0, 0, -1, 0, 0] violates all entries >= 0");
  const std::string t4 = kBase + "\n[damping]\nkelvin_voigt = [0, 0, 0, 1, 0, 0]\naxial = 1\n";
  EXPECT_CONTAINS(error_of(t4), at(t4, "axial = 1") + "key 'damping.axial' cannot be combined");
  const std::string t5 = kBase + "\n[damping]\naxal = 1\n";
  EXPECT_CONTAINS(error_of(t5), at(t5, "axal") + "unknown key 'damping.axal' (did you mean 'damping.axial'?)");
}

TEST(ConfigMotion, DrivenClampAndPin) {
  const std::string text = kBase + R"(
[boundary]
start = "clamped"
end = "pinned"

[boundary.start_motion]
displacement = [0, 1, 0]
displacement_profile = "table"
displacement_times = [0, 1, 2]
displacement_values = [0, 1, 0]
rotation = [0, 0, 0.5]
rotation_profile = "ramp"
rotation_times = [0, 2]

[boundary.end_motion]
displacement = [0, 0, 0.1]
)";
  const SimulationConfig c = parse_config(text, kSource);
  ASSERT_TRUE(c.model.start_motion && c.model.end_motion);
  const EndMotion& s = *c.model.start_motion;
  EXPECT_EQ(s.displacement, Vector3(0, 1, 0));
  EXPECT_EQ(s.displacement_profile(0.5), 0.5);
  EXPECT_EQ(s.displacement_profile(1.5), 0.5);
  EXPECT_EQ(s.rotation, Vector3(0, 0, 0.5));
  EXPECT_EQ(s.rotation_profile(1.0), 0.5);
  // "constant": the pin is moved at t = 0 already.
  EXPECT_EQ(c.model.end_motion->displacement_profile(0.0), 1.0);
  EXPECT_TRUE(c.model.end_motion->rotation.isZero());
  EXPECT_NO_THROW(make_integrator(c.model, c.initial, c.integrator));
}

TEST(ConfigMotion, BadMotionsNameTheKey) {
  const std::string free_end = kBase + "\n[boundary.end_motion]\ndisplacement = [0, 1, 0]\n";
  EXPECT_CONTAINS(error_of(free_end), at(free_end, "[boundary.end_motion]") +
                                          "[boundary.end_motion] needs boundary.end = \"pinned\" or \"clamped\"");
  const std::string pinned_rotation =
      kBase + "\n[boundary]\nstart = \"pinned\"\n\n[boundary.start_motion]\nrotation = [0, 0, 1]\n";
  EXPECT_CONTAINS(error_of(pinned_rotation),
                  at(pinned_rotation, "rotation = ") +
                      "key 'boundary.start_motion.rotation' cannot drive a pinned end's rotation");
  const std::string ramp = kBase +
                           "\n[boundary]\nstart = \"clamped\"\n\n[boundary.start_motion]\n"
                           "displacement = [1, 0, 0]\ndisplacement_profile = \"ramp\"\n"
                           "displacement_times = [2, 1]\n";
  EXPECT_CONTAINS(error_of(ramp), at(ramp, "displacement_times") +
                                      "boundary.start_motion.displacement_times = [2, 1] violates t0 < t1");
  const std::string orphan = kBase +
                             "\n[boundary]\nstart = \"clamped\"\n\n[boundary.start_motion]\n"
                             "displacement = [1, 0, 0]\nrotation_times = [0, 1]\n";
  EXPECT_CONTAINS(error_of(orphan), at(orphan, "rotation_times") +
                                        "key 'boundary.start_motion.rotation_times' is not used without");
  const std::string empty = kBase + "\n[boundary]\nstart = \"clamped\"\n\n[boundary.start_motion]\n";
  EXPECT_CONTAINS(error_of(empty), "needs displacement and/or rotation");
  const std::string typo = kBase +
                           "\n[boundary]\nstart = \"clamped\"\n\n[boundary.start_motion]\n"
                           "displacment = [1, 0, 0]\n";
  EXPECT_CONTAINS(error_of(typo), at(typo, "displacment") +
                                      "unknown key 'boundary.start_motion.displacment' (did you mean "
                                      "'boundary.start_motion.displacement'?)");
}

TEST(ConfigInitial, StretchAndModeVelocity) {
  const std::string text = kBase + R"(
[boundary]
start = "pinned"
end = "pinned"

[initial]
stretch = 0.01
mode_velocity = { mode = 2, amplitude = 0.3, direction = [0, 0, 2] }
)";
  const SimulationConfig c = parse_config(text, kSource);
  ASSERT_EQ(c.initial.poses.size(), 5u);
  // Straight beam of length 2 along x from the origin: r_a = 1.01 · 0.5 a.
  for (int a = 0; a < 5; ++a) {
    EXPECT_NEAR((c.initial.poses[a].r - Vector3(1.01 * 0.5 * a, 0, 0)).norm(), 0, 1e-15);
    EXPECT_EQ(c.initial.poses[a].R, c.model.reference.poses[a].R);
  }
  // v(s) = 0.3 sin(2π s/2) e_z at s = 0.5 a (body frame = spatial here).
  ASSERT_EQ(c.initial.body_twists.size(), 5u);
  for (int a = 0; a < 5; ++a) {
    const double v = 0.3 * std::sin(2 * std::numbers::pi * 0.5 * a / 2);
    EXPECT_NEAR((c.initial.body_twists[a] - twist<double>(Vector3::Zero(), Vector3(0, 0, v))).norm(), 0, 1e-15);
  }
  // The stretched string is in tension: pinned ends hold it, V > 0.
  auto integrator = make_integrator(c.model, c.initial, c.integrator);
  const double EA = 100, L = 2, alpha = 0.01;
  EXPECT_NEAR(integrator->diagnostics().potential, 0.5 * EA * alpha * alpha * L, 1e-12);
  integrator->step();
  EXPECT_EQ(integrator->poses().back().r, c.initial.poses.back().r);
}

TEST(ConfigInitial, BadStretchAndModeNameTheKey) {
  const std::string t1 = kBase + "\n[initial]\nstretch = -1\n";
  EXPECT_CONTAINS(error_of(t1), at(t1, "stretch") + "initial.stretch = -1 violates stretch > -1");
  const std::string t2 = kBase + "\n[initial]\nmode_velocity = { mode = 0, amplitude = 1 }\n";
  EXPECT_CONTAINS(error_of(t2), "initial.mode_velocity.mode = 0 violates 1 ≤ mode");
  const std::string t3 = kBase + "\n[initial]\nmode_velocity = { mode = 1 }\n";
  EXPECT_CONTAINS(error_of(t3), "missing key 'initial.mode_velocity.amplitude'");
  const std::string t4 = kBase + "\n[initial]\nmode_velocity = { mode = 1, amplitude = 1, direction = [0, 0, 0] }\n";
  EXPECT_CONTAINS(error_of(t4), "initial.mode_velocity.direction = [0, 0, 0] violates");
  const std::string t5 = kBase + "\n[initial]\nmode_velocity = { mode = 1, amplitud = 1 }\n";
  EXPECT_CONTAINS(error_of(t5), "unknown key 'initial.mode_velocity.amplitud'");
  const std::string t6 = kBase +
                         "\n[initial]\ntwists = [[0,0,0,0,0,0],[0,0,0,0,0,0],[0,0,0,0,0,0],"
                         "[0,0,0,0,0,0],[0,0,0,0,0,0]]\nmode_velocity = { mode = 1, amplitude = 1 }\n";
  EXPECT_CONTAINS(error_of(t6), "key 'initial.mode_velocity' cannot be combined with initial.twists");
}

TEST(ConfigLoads, DistributedForceAndMoment) {
  const std::string text = kBase + R"(
[[loads]]
type = "distributed-force"
vector = [0, 0, -2]

[[loads]]
type = "distributed-moment"
vector = [0, 1, 0]
profile = "ramp"
times = [0, 1]
)";
  const SimulationConfig c = parse_config(text, kSource);
  ASSERT_EQ(c.model.loads.size(), 2u);
  EXPECT_EQ(c.model.loads[0].kind, Load::Kind::kDistributedForce);
  EXPECT_EQ(c.model.loads[1].kind, Load::Kind::kDistributedMoment);
  const std::string bad = kBase + "\n[[loads]]\ntype = \"distributed-force\"\nnode = 1\nvector = [0, 0, 1]\n";
  EXPECT_CONTAINS(error_of(bad), at(bad, "node = 1") + "key 'loads[0].node' is not used by type = \"distributed-force\"");
}

TEST(ConfigErrors, MissingFileIsAConfigError) {
  const std::string path = "/nonexistent/dir/none.toml";
  try {
    load_config(path);
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_CONTAINS(e.what(), path + ": cannot read config file");
  }
}

TEST(ConfigErrors, FileInputReportsThePath) {
  const std::filesystem::path p =
      std::filesystem::temp_directory_path() / "liebeam_config_test_bad.toml";
  const std::string text = edit(kBase, "length = 2.0", "length = -3.0");
  { std::ofstream(p) << text; }
  try {
    load_config(p.string());
    FAIL() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()), p.string() + ":" + std::to_string(line_of(text, "length")) +
                                         ":1: beam.length = -3 violates length > 0");
  }
  std::filesystem::remove(p);
}

}  // namespace
}  // namespace liebeam
