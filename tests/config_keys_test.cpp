/// @file config_keys_test.cpp
/// The key table (config.hpp, ConfigKey; src/config_keys.cpp) is the one
/// description of the configuration: every key it lists is known to the
/// reader and nothing else is; the readers apply its defaults (which are
/// also the library's own option defaults) and refuse a value just outside
/// its bounds, naming the key.

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <string>
#include <vector>

#include "liebeam/config.hpp"

namespace liebeam {
namespace {

/// A string config (so that [audio] applies) with an [integrator] duration
/// for ConfigUse::kStatic / kSimulate without audio.
const std::string kString = R"([string]
length = 0.62
elements = 8
diameter = 1e-3
density = 7850.0
young = 2e11
poisson = 0.3
tension = 670.0

[excitation]
type = "strike"
)";

SimulationConfig parse(const std::vector<std::string>& overrides, ConfigUse use = ConfigUse::kSynth) {
  return parse_config(kString, "t.toml", overrides, use);
}

std::string error_of(const std::vector<std::string>& overrides, ConfigUse use = ConfigUse::kSynth) {
  try {
    parse(overrides, use);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(ConfigKeys, PathsAreUniqueAndTheirTablesListedFirst) {
  std::set<std::string> seen, tables;
  for (const ConfigKey& k : config_keys()) {
    const std::string path(k.path);
    EXPECT_TRUE(seen.insert(path).second) << "twice: " << path;
    const auto dot = path.rfind('.');
    if (dot != std::string::npos) {
      EXPECT_TRUE(tables.count(path.substr(0, dot))) << path << ": its table is not listed before it";
    }
    if (k.type == ConfigKey::Type::kTable || k.type == ConfigKey::Type::kTables) tables.insert(path);
    EXPECT_FALSE(k.doc.empty()) << path << " has no documentation";
    if (k.type == ConfigKey::Type::kChoice) {
      EXPECT_FALSE(k.values.empty()) << path;
    }
    EXPECT_EQ(find_config_key(path), &k);
  }
  EXPECT_EQ(find_config_key("integrator.no_such_key"), nullptr);
}

// Every listed value key is known: setting it may fail on its type or on
// how the config uses it, but never as an unknown key; a misspelt one is
// unknown, with the listed key suggested.
TEST(ConfigKeys, EveryListedKeyIsKnownAndMisspellingsAreSuggested) {
  int checked = 0;
  for (const ConfigKey& k : config_keys()) {
    if (k.type == ConfigKey::Type::kTable || k.type == ConfigKey::Type::kTables) continue;
    const std::string path(k.path);
    const std::string table = path.substr(0, path.rfind('.'));
    const ConfigKey* parent = find_config_key(table);
    if (parent && parent->type == ConfigKey::Type::kTables) continue;  // --set cannot address entries
    const std::string e = error_of({path + "=\"x\""});
    EXPECT_EQ(e.find("unknown key"), std::string::npos) << path << ": " << e;
    const std::string leaf = path.substr(path.rfind('.') + 1);
    if (leaf.size() < 4) continue;  // short names have few safe misspellings
    std::string typo = path;
    std::swap(typo[typo.size() - 1], typo[typo.size() - 2]);
    if (find_config_key(typo)) continue;
    const std::string t = error_of({typo + "=1"});
    EXPECT_NE(t.find("unknown key '" + typo + "'"), std::string::npos) << t;
    EXPECT_NE(t.find("did you mean '" + path + "'"), std::string::npos) << t;
    ++checked;
  }
  EXPECT_GT(checked, 100);
}

// The readers' defaults are the table's, and those are the library's.
TEST(ConfigKeys, DefaultsAreTheTablesAndTheLibrarys) {
  const SimulationConfig cfg = parse({});
  const IntegratorOptions io;
  const StaticOptions so;
  const OutputOptions oo;
  const AudioOptions ao;
  const auto num = [](const char* path) {
    const ConfigKey* k = find_config_key(path);
    EXPECT_NE(k, nullptr) << path;
    return k ? std::stod(std::string(k->default_value)) : NAN;
  };
  EXPECT_EQ(cfg.integrator.tolerance, io.tolerance);
  EXPECT_EQ(num("integrator.tolerance"), io.tolerance);
  EXPECT_EQ(num("integrator.dt"), io.dt);
  EXPECT_EQ(cfg.integrator.max_iterations, io.max_iterations);
  EXPECT_EQ(num("integrator.max_iterations"), io.max_iterations);
  EXPECT_EQ(cfg.integrator.max_subdivisions, io.max_subdivisions);
  EXPECT_EQ(num("integrator.max_subdivisions"), io.max_subdivisions);
  EXPECT_EQ(cfg.integrator.threads, io.threads);
  EXPECT_EQ(num("integrator.threads"), io.threads);
  EXPECT_EQ(cfg.integrator.reuse_jacobian, io.reuse_jacobian);
  EXPECT_EQ(find_config_key("integrator.reuse_jacobian")->default_value,
            io.reuse_jacobian ? "true" : "false");
  EXPECT_EQ(cfg.integrator.solver, io.solver);
  EXPECT_EQ(cfg.statics.tolerance, so.tolerance);
  EXPECT_EQ(num("static.tolerance"), so.tolerance);
  EXPECT_EQ(cfg.statics.load_steps, so.load_steps);
  EXPECT_EQ(num("static.load_steps"), so.load_steps);
  EXPECT_EQ(cfg.statics.max_iterations, so.max_iterations);
  EXPECT_EQ(num("static.max_iterations"), so.max_iterations);
  EXPECT_EQ(cfg.statics.max_bisections, so.max_bisections);
  EXPECT_EQ(num("static.max_bisections"), so.max_bisections);
  EXPECT_EQ(cfg.statics.map, so.map);
  EXPECT_EQ(cfg.output.dir, oo.dir);
  EXPECT_EQ(cfg.output.every, oo.every);
  EXPECT_EQ(num("output.every"), oo.every);
  ASSERT_TRUE(cfg.audio);
  EXPECT_EQ(cfg.audio->sample_rate, ao.sample_rate);
  EXPECT_EQ(num("audio.sample_rate"), ao.sample_rate);
  EXPECT_EQ(cfg.audio->oversampling, ao.oversampling);
  EXPECT_EQ(num("audio.oversampling"), ao.oversampling);
  EXPECT_EQ(cfg.audio->duration, ao.duration);
  EXPECT_EQ(num("audio.duration"), ao.duration);
  EXPECT_EQ(cfg.audio->file, ao.file);
  EXPECT_EQ(cfg.audio->quantity, ao.quantity);
  EXPECT_EQ(cfg.audio->format, ao.format);
  EXPECT_EQ(cfg.audio->normalize, ao.normalize);
  EXPECT_EQ(cfg.audio->modes, ao.modes);
  EXPECT_EQ(num("audio.modes"), ao.modes);
  const Excitation ex;
  ASSERT_TRUE(cfg.excitation);
  EXPECT_EQ(cfg.excitation->position, ex.position);
  EXPECT_EQ(num("excitation.position"), ex.position);
  EXPECT_EQ(cfg.excitation->hammer_mass, ex.hammer_mass);
  EXPECT_EQ(num("excitation.hammer_mass"), ex.hammer_mass);
  EXPECT_EQ(cfg.excitation->hammer_velocity, ex.hammer_velocity);
  EXPECT_EQ(num("excitation.hammer_velocity"), ex.hammer_velocity);
  EXPECT_EQ(cfg.excitation->felt_stiffness, ex.felt_stiffness);
  EXPECT_EQ(num("excitation.felt_stiffness"), ex.felt_stiffness);
  EXPECT_EQ(cfg.excitation->felt_exponent, ex.felt_exponent);
  EXPECT_EQ(num("excitation.felt_exponent"), ex.felt_exponent);
  EXPECT_EQ(num("excitation.amplitude"), ex.amplitude);
  EXPECT_EQ(num("excitation.pulse_force"), ex.pulse_force);
  EXPECT_EQ(num("excitation.pulse_duration"), ex.pulse_duration);
  const Losses lo;
  EXPECT_EQ(num("losses.air_density"), lo.air_density);
  EXPECT_EQ(num("losses.air_viscosity"), lo.air_viscosity);
  EXPECT_EQ(num("losses.viscoelastic_loss"), lo.viscoelastic_loss);
  EXPECT_EQ(num("losses.thermoelastic_loss"), lo.thermoelastic_loss);
  const SimulationConfig physical = parse({"losses.model=physical"});
  EXPECT_EQ(physical.losses.air_density, lo.air_density);
  EXPECT_EQ(physical.losses.thermoelastic_loss, lo.thermoelastic_loss);
}

/// error_of for `text` read for `use` with `overrides`.
std::string error_in(const std::string& text, ConfigUse use, const std::vector<std::string>& overrides) {
  try {
    parse_config(text, "t.toml", overrides, use);
  } catch (const ConfigError& e) {
    return e.what();
  } catch (const std::exception& e) {
    return std::string("unexpected: ") + e.what();
  }
  return "";
}

/// A config text, what it is read for, and overrides: together they make
/// every key of the table apply somewhere (the string above, the built-in
/// examples, and variants that use the rarer keys).
struct Base {
  std::string text;
  ConfigUse use;
  std::vector<std::string> extra;
};
std::vector<Base> bases() {
  std::vector<Base> bases{{kString, ConfigUse::kSynth, {}}};
  for (const std::string& name : example_names())
    for (const ConfigUse use : {ConfigUse::kSimulate, ConfigUse::kStatic, ConfigUse::kSynth})
      bases.push_back({example_config(name), use, {}});
  const std::string cantilever = example_config("cantilever");
  bases.push_back({cantilever, ConfigUse::kStatic,
                   {"beam.section={type=\"rectangle\", width=0.01, height=0.02}"}});
  bases.push_back({cantilever, ConfigUse::kStatic,
                   {"beam.section={type=\"explicit\", area=1e-4, I2=1e-9, I3=1e-9}"}});
  bases.push_back({cantilever, ConfigUse::kStatic,
                   {"beam.material={density=1000.0, young=1e6, shear_modulus=4e5}"}});
  bases.push_back({cantilever, ConfigUse::kStatic, {"beam.shape=arc", "beam.radius=1.0"}});
  for (const char* end : {"start", "end"})
    bases.push_back({cantilever, ConfigUse::kSimulate,
                     {std::string("boundary.") + end + "=clamped",
                      std::string("boundary.") + end +
                          "_motion={displacement=[0.0, 0.0, 0.01], rotation=[0.0, 0.0, 0.1]}"}});
  bases.push_back({kString, ConfigUse::kSynth, {"losses.model=physical"}});
  bases.push_back({kString, ConfigUse::kSynth, {"losses.model=decay"}});
  bases.push_back({kString, ConfigUse::kSynth, {"excitation.type=pluck", "excitation.pluck=pulse"}});
  bases.push_back({kString, ConfigUse::kSynth, {"excitation.type=pluck"}});
  bases.push_back({kString, ConfigUse::kSynth, {"audio.normalize=false"}});
  bases.push_back({kString + "[audio]\n", ConfigUse::kSimulate,
                   {"initial.mode_velocity={mode=1, amplitude=0.1}"}});
  const auto with = [](std::string text, const std::string& from, const std::string& to) {
    text.replace(text.find(from), from.size(), to);
    return text;
  };
  bases.push_back({with(kString, "tension = 670.0", "stretch = 1e-3"), ConfigUse::kSynth, {}});
  bases.push_back({with(kString, "poisson = 0.3", "shear_modulus = 8e10"), ConfigUse::kSynth, {}});
  for (const char* section : {"{type=\"circle\", radius=5e-4}",
                              "{type=\"rectangle\", width=1e-3, height=1e-3}",
                              "{type=\"explicit\", area=1e-6, I2=1e-13, I3=1e-13}"})
    bases.push_back({with(kString, "diameter = 1e-3\n", ""), ConfigUse::kSynth,
                     {std::string("string.section=") + section}});
  return bases;
}

// A value just outside a listed bound is refused, naming the key: for every
// bounded key, in some config where the key applies.
TEST(ConfigKeys, ValuesJustOutsideTheBoundsAreRefused) {
  const std::vector<Base> all = bases();
  int checked = 0;
  for (const ConfigKey& k : config_keys()) {
    const std::string path(k.path);
    if (k.type != ConfigKey::Type::kNumber && k.type != ConfigKey::Type::kInteger) continue;
    const bool integer = k.type == ConfigKey::Type::kInteger;
    const auto text = [&](double x) {
      char buf[40];
      std::snprintf(buf, sizeof buf, integer ? "%.0f" : "%.17g", x);
      return std::string(buf);
    };
    std::vector<double> outside;
    if (std::isfinite(k.min)) outside.push_back(k.min_open ? k.min : (integer ? k.min - 1 : std::nextafter(k.min, -INFINITY)));
    if (std::isfinite(k.max)) outside.push_back(k.max_open ? k.max : (integer ? k.max + 1 : std::nextafter(k.max, INFINITY)));
    for (const double x : outside) {
      std::string last;
      bool refused = false;
      for (const Base& b : all) {
        std::vector<std::string> set = b.extra;
        set.push_back(path + "=" + text(x));
        last = error_in(b.text, b.use, set);
        if (last.find(path) != std::string::npos && last.find("violates") != std::string::npos) {
          refused = true;
          break;
        }
      }
      EXPECT_TRUE(refused) << path << " = " << text(x) << " is not refused by its bound; last: " << last;
      ++checked;
    }
  }
  EXPECT_GT(checked, 60);
}

// Every listed default is a value its key accepts: set explicitly, it reads
// without error in some config where the key applies (a default of the wrong
// type, outside its bounds or not among its choices fails here).
TEST(ConfigKeys, EveryDefaultIsAValueItsKeyAccepts) {
  const std::vector<Base> all = bases();
  int checked = 0;
  for (const ConfigKey& k : config_keys()) {
    if (k.default_value.empty() || k.type == ConfigKey::Type::kTable) continue;
    const std::string path(k.path);
    const ConfigKey* parent = find_config_key(path.substr(0, path.rfind('.')));
    if (parent && parent->type == ConfigKey::Type::kTables) continue;  // --set cannot address entries
    bool accepted = false;
    std::string last;
    for (const Base& b : all) {
      std::vector<std::string> set = b.extra;
      set.push_back(path + "=" + std::string(k.default_value));
      last = error_in(b.text, b.use, set);
      if (last.empty()) {
        accepted = true;
        break;
      }
    }
    EXPECT_TRUE(accepted) << path << " = " << k.default_value << " is refused everywhere; last: " << last;
    ++checked;
  }
  EXPECT_GT(checked, 40);
}

}  // namespace
}  // namespace liebeam
