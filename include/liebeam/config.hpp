#pragma once
/// @file config.hpp
/// Simulation configuration: TOML file (+ --set overrides) → model, initial
/// conditions, integrator options, duration, output options.
/// The keys are part of the interface; docs/config.md lists them (`liebeam keys`).

#include <limits>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "liebeam/audio.hpp"
#include "liebeam/beam_model.hpp"
#include "liebeam/excitation.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/modes.hpp"  // StringSetup
#include "liebeam/statics.hpp"
#include "liebeam/synthesis.hpp"

namespace liebeam {

/// Where and how often results are written.
struct OutputOptions {
  std::string dir = "out";  ///< output folder (created if missing)
  long every = 1;           ///< write a CSV row every `every` steps (≥ 1)
  bool vtk = false;         ///< also a ParaView series (VtkWriter, writers.hpp), every `every` steps
  /// simulate: a checkpoint every this many steps (0: none; README "Long runs").
  long checkpoint_every = 0;
};

/// A whole simulation, as read from a config file.
struct SimulationConfig {
  BeamModel model;
  InitialConditions initial;
  IntegratorOptions integrator;
  double duration = 0;  ///< simulated time [s] (> 0; 0 when read for ConfigUse::kStatic without it)
  OutputOptions output;
  /// [static]: options of `liebeam static` (solve_static); defaults when absent.
  StaticOptions statics;
  /// Present for a [string] config (then model.start = end = pinned and
  /// initial.poses the equilibrium).
  std::optional<StringSetup> string;
  /// Sound (a [string] config read for ConfigUse::kSynth, or for kSimulate
  /// with an [audio] table; docs/sound.md): then excitation and audio are
  /// set (audio with its defaults if [audio] is absent), and for simulate
  /// integrator.dt = audio.time_step(), duration = audio.duration, the
  /// scheme energy-momentum unless integrator.scheme says otherwise.
  std::optional<Excitation> excitation;
  Losses losses;  ///< [losses]; model kNone when absent
  /// [synth]: options of `liebeam synth` (checked, and ignored, by the others).
  SynthOptions synth;
  std::optional<AudioOptions> audio;
  /// "key = value" of the inputs of extreme magnitude (|x| ≥ kExtremeHigh
  /// or 0 < |x| ≤ kExtremeLow), in file order: what a derived quantity that
  /// overflows or vanishes came from (extreme_inputs_hint).
  std::vector<std::string> extreme_inputs;
};

/// Bounds of extreme_inputs: no physical input of a beam or string comes
/// near them, while products of such inputs leave double's range.
inline constexpr double kExtremeHigh = 1e30;
inline constexpr double kExtremeLow = 1e-30;

/// " (inputs of extreme magnitude: beam.length = 1e+300)", or "" if there
/// are none: appended to a message on a derived quantity (GJ = 0, an energy
/// that is inf, an eigen-solver that failed) so that it names the keys.
std::string extreme_inputs_hint(const std::vector<std::string>& extreme);

/// What a config is read for. kSimulate (`liebeam simulate`) requires
/// [integrator] with its duration (unless [audio] sets them); kStatic
/// (`liebeam static`) and kSynth (`liebeam synth`: modal synthesis, needs
/// [string] and [excitation]) do not (an [integrator] table, if present, is
/// still checked).
enum class ConfigUse { kSimulate, kStatic, kSynth };

/// Bad configuration: unknown key, wrong type, impossible value. what() is
/// one line naming the key, and the file and line where known:
/// "flying.toml:3:1: beam.length = -1 violates length > 0".
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Parses TOML text. `source` names it in messages (a path, "<example>").
/// `overrides` are "key.path=value" strings (TOML value syntax; bare words
/// are taken as strings) applied on top of the text before validation.
SimulationConfig parse_config(std::string_view toml_text, const std::string& source,
                              const std::vector<std::string>& overrides = {},
                              ConfigUse use = ConfigUse::kSimulate);

/// The text of a config file, read up to the 16 MiB a config may have (a
/// device or pipe that never ends is refused, not read forever). Throws
/// ConfigError "<path>: …" when it cannot be read or is larger.
std::string read_config_file(const std::string& path);

/// Reads (read_config_file) and parses a file.
SimulationConfig load_config(const std::string& path,
                             const std::vector<std::string>& overrides = {},
                             ConfigUse use = ConfigUse::kSimulate);

/// One configuration key or table: the single description from which the
/// config reader's schema (unknown keys, did-you-mean), its defaults and
/// bounds, and docs/config.md (`liebeam keys`) come (src/config_keys.cpp).
struct ConfigKey {
  enum class Type {
    kTable, kTables,  ///< [a.b], [[a]] (keys of an array of tables are "a.key")
    kNumber, kInteger, kBoolean, kString,
    kChoice,          ///< a string, one of `values` ("a|b|c")
    kVector,          ///< 3 numbers
    kNumbers,         ///< an array of numbers
    kValue,           ///< more than one type (the doc says which)
  };
  std::string_view path;           ///< dotted, e.g. "integrator.dt"
  Type type = Type::kValue;
  std::string_view default_value;  ///< as TOML; empty: required, or depends on other keys
  std::string_view values;         ///< kChoice: the choices, "a|b|c"
  std::string_view doc;            ///< one or two sentences
  /// kNumber, kInteger: the value lies in [min, max] (open ends with
  /// min_open / max_open; ±inf: unbounded).
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false, max_open = false;

  /// kChoice: the choices, in order (empty for other types).
  std::vector<std::string_view> choices() const;
  /// The range as text: "> 0", "[0, 30]", "\"a\" | \"b\"" (empty if none).
  std::string range() const;
};
/// Every key, tables first within each table, in documentation order.
std::span<const ConfigKey> config_keys();
/// The key at `path` ("integrator.dt"), or nullptr.
const ConfigKey* find_config_key(std::string_view path);
/// docs/config.md: the reference of every key, generated from config_keys().
std::string config_reference();

/// What a config builds beyond the model (config → model): the nonlinear
/// string of a [string] config with its [excitation] and [losses], run at
/// integrator.dt (make_nonlinear_string, excitation.hpp), and the modal basis
/// of one read for ConfigUse::kSynth (modal_basis, synthesis.hpp, with
/// integrator.map). Throw std::invalid_argument naming what is missing, or
/// what the builders refuse.
NonlinearString make_nonlinear_string(const SimulationConfig& cfg);
ModalBasis modal_basis(const SimulationConfig& cfg);
/// The `count` lowest modes (all when ≤ 0) of the config's model about its
/// static equilibrium (solve_static from the initial poses with [static]'s
/// options and integrator.map; a [string]'s is eq. 19 exactly), as
/// `liebeam modes` computes them. Throws std::invalid_argument for a model
/// that cannot be linearised (loads, driven ends: names them), ModesFailure
/// when there is no equilibrium, it is unstable, or compute_modes cannot
/// compute the modes.
ModesResult config_modes(const SimulationConfig& cfg, int count);

/// Built-in example configs (TOML text), runnable as printed.
std::vector<std::string> example_names();
/// Throws ConfigError for an unknown name (listing the known ones).
std::string example_config(const std::string& name);
/// The built-in default run of `liebeam simulate` with no config.
inline constexpr const char* kDefaultExample = "piano-c4";

}  // namespace liebeam
