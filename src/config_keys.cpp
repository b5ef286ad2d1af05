/// @file config_keys.cpp
/// Every configuration key, once (config.hpp, ConfigKey): the schema of
/// config.cpp (unknown keys, did-you-mean), the defaults and bounds its
/// readers apply, and docs/config.md (`liebeam keys`) all come from here.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <span>
#include <string>

#include "liebeam/config.hpp"

namespace liebeam {
namespace {

using T = ConfigKey::Type;
constexpr double kInf = std::numeric_limits<double>::infinity();

constexpr ConfigKey table(std::string_view path, std::string_view doc) {
  return {path, T::kTable, "", "", doc};
}
constexpr ConfigKey tables(std::string_view path, std::string_view doc) {
  return {path, T::kTables, "", "", doc};
}
/// A number; `lo`/`hi` bound it (open bounds with lo_open/hi_open).
constexpr ConfigKey number(std::string_view path, std::string_view def, std::string_view doc,
                           double lo = -kInf, double hi = kInf, bool lo_open = false,
                           bool hi_open = false) {
  return {path, T::kNumber, def, "", doc, lo, hi, lo_open, hi_open};
}
constexpr ConfigKey positive(std::string_view path, std::string_view def, std::string_view doc) {
  return number(path, def, doc, 0, kInf, true);
}
constexpr ConfigKey integer(std::string_view path, std::string_view def, std::string_view doc,
                            double lo, double hi) {
  return {path, T::kInteger, def, "", doc, lo, hi};
}
constexpr ConfigKey boolean(std::string_view path, std::string_view def, std::string_view doc) {
  return {path, T::kBoolean, def, "", doc};
}
constexpr ConfigKey string(std::string_view path, std::string_view def, std::string_view doc) {
  return {path, T::kString, def, "", doc};
}
/// One of `choices` ("a|b|c").
constexpr ConfigKey choice(std::string_view path, std::string_view def, std::string_view choices,
                           std::string_view doc) {
  return {path, T::kChoice, def, choices, doc};
}
constexpr ConfigKey vector(std::string_view path, std::string_view def, std::string_view doc) {
  return {path, T::kVector, def, "", doc};
}
constexpr ConfigKey numbers(std::string_view path, std::string_view def, std::string_view doc) {
  return {path, T::kNumbers, def, "", doc};
}
/// A value of more than one type (documented in doc).
constexpr ConfigKey value(std::string_view path, std::string_view def, std::string_view doc) {
  return {path, T::kValue, def, "", doc};
}

// Defaults "" mean: required, or depending on other keys (the doc says which).
constexpr ConfigKey kKeys[] = {
    // ---------------------------------------------------------------- [beam]
    table("beam", "The beam's reference shape and section (or give [string] instead)."),
    choice("beam.shape", "\"straight\"", "straight|arc|nodes", "Reference shape."),
    positive("beam.length", "", "Length [m] (straight, arc). An arc takes two of length, radius, angle_deg (consistent if all three)."),
    integer("beam.elements", "", "Element count (straight, arc); at most 1e5 (memory), `liebeam static` at most 1000 (its Jacobian is dense).", 1, 1e5),
    vector("beam.origin", "[0, 0, 0]", "First node (straight, arc)."),
    vector("beam.direction", "[1, 0, 0]", "Straight beams: the axis E₁ (normalised; not zero)."),
    positive("beam.radius", "", "Arc radius [m]."),
    number("beam.angle_deg", "", "Arc angle [degrees].", 0, 360, true),
    vector("beam.tangent", "[1, 0, 0]", "Arcs: the initial unit tangent."),
    vector("beam.toward_center", "", "Arcs: the direction toward the centre (default: the E₂ axis of the smallest rotation taking E₁ to the tangent, [0, 1, 0] for the default tangent)."),
    tables("beam.nodes", "shape = \"nodes\": [{position = [..], rotation_vector = [..]}, …], at least 2 distinct nodes."),
    vector("beam.nodes.position", "", "Node position [m]."),
    vector("beam.nodes.rotation_vector", "[0, 0, 0]", "Node frame as a rotation vector [rad]."),
    table("beam.section", "Cross-section (with [beam.material])."),
    choice("beam.section.type", "", "circle|rectangle|explicit", "circle (radius), rectangle (width along E₂, height along E₃), explicit (area, I2, I3, torsion_constant)."),
    positive("beam.section.radius", "", "circle: radius [m]."),
    positive("beam.section.width", "", "rectangle: width along E₂ [m]."),
    positive("beam.section.height", "", "rectangle: height along E₃ [m]."),
    positive("beam.section.area", "", "explicit: area A [m²]."),
    positive("beam.section.I2", "", "explicit: second moment about E₂ [m⁴]."),
    positive("beam.section.I3", "", "explicit: second moment about E₃ [m⁴]."),
    positive("beam.section.torsion_constant", "", "explicit: torsion constant [m⁴] (default I2 + I3)."),
    table("beam.material", "Linear elastic material (with [beam.section])."),
    positive("beam.material.density", "", "ρ [kg/m³]."),
    positive("beam.material.young", "", "E [Pa]."),
    positive("beam.material.shear_modulus", "", "G [Pa] (or poisson; exactly one)."),
    number("beam.material.poisson", "", "ν: G = E / 2(1 + ν) (or shear_modulus; exactly one); 0.5 allowed (G = E/3).", -1, 0.5, true, false),
    positive("beam.material.shear_coefficient", "1", "κ: shear area κA."),
    table("beam.stiffness", "Section stiffnesses, instead of section + material (with [beam.inertia])."),
    positive("beam.stiffness.EA", "", "Axial stiffness [N]."),
    positive("beam.stiffness.GA", "", "Shear stiffness of both axes [N] (or GA2 and GA3)."),
    positive("beam.stiffness.GA2", "", "Shear stiffness along E₂ [N]."),
    positive("beam.stiffness.GA3", "", "Shear stiffness along E₃ [N]."),
    positive("beam.stiffness.GJ", "", "Torsional stiffness [N m²]."),
    positive("beam.stiffness.EI", "", "Bending stiffness of both axes [N m²] (or EI2 and EI3)."),
    positive("beam.stiffness.EI2", "", "Bending stiffness about E₂ [N m²]."),
    positive("beam.stiffness.EI3", "", "Bending stiffness about E₃ [N m²]."),
    table("beam.inertia", "Section inertia, with [beam.stiffness]."),
    positive("beam.inertia.rhoA", "", "Mass per length ρA [kg/m]."),
    vector("beam.inertia.rhoJ", "", "Rotary inertia per length [torsion, bending₂, bending₃] [kg m]."),
    // ---------------------------------------------------------------- [boundary]
    table("boundary", "Supports and driven ends (not with [string])."),
    choice("boundary.start", "\"free\"", "free|pinned|clamped", "Support of node 0."),
    choice("boundary.end", "\"free\"", "free|pinned|clamped", "Support of node N."),
    table("boundary.start_motion", "Prescribed motion of a pinned or clamped start: g(t) = (exp(s_θ(t) θ^) R₀, r₀ + s_d(t) d)."),
    vector("boundary.start_motion.displacement", "[0, 0, 0]", "d [m], spatial."),
    choice("boundary.start_motion.displacement_profile", "\"constant\"", "constant|ramp|table", "s_d(t), read as a load's profile (constant: the whole displacement at t = 0)."),
    numbers("boundary.start_motion.displacement_times", "", "Profile times [s] (ramp: [t0, t1])."),
    numbers("boundary.start_motion.displacement_values", "", "table: profile values."),
    vector("boundary.start_motion.rotation", "", "θ [rad], spatial rotation vector (clamped ends only)."),
    choice("boundary.start_motion.rotation_profile", "\"constant\"", "constant|ramp|table", "s_θ(t), read as a load's profile (constant: the whole rotation at t = 0)."),
    numbers("boundary.start_motion.rotation_times", "", "Profile times [s]."),
    numbers("boundary.start_motion.rotation_values", "", "table: profile values."),
    table("boundary.end_motion", "Prescribed motion of a pinned or clamped end; the keys of [boundary.start_motion]."),
    vector("boundary.end_motion.displacement", "[0, 0, 0]", "d [m], spatial."),
    choice("boundary.end_motion.displacement_profile", "\"constant\"", "constant|ramp|table", "s_d(t), as for the start."),
    numbers("boundary.end_motion.displacement_times", "", "Profile times [s]."),
    numbers("boundary.end_motion.displacement_values", "", "table: profile values."),
    vector("boundary.end_motion.rotation", "", "θ [rad] (clamped ends only)."),
    choice("boundary.end_motion.rotation_profile", "\"constant\"", "constant|ramp|table", "s_θ(t), as for the start."),
    numbers("boundary.end_motion.rotation_times", "", "Profile times [s]."),
    numbers("boundary.end_motion.rotation_values", "", "table: profile values."),
    // ---------------------------------------------------------------- [damping]
    table("damping", "Kelvin–Voigt and mass-proportional damping."),
    numbers("damping.kelvin_voigt", "[0, 0, 0, 0, 0, 0]", "Retardation times τ [s] ≥ 0 in ℂ's order (torsion, bending₂, bending₃, axial, shear₂, shear₃); or by name:"),
    number("damping.torsion", "0", "τ of torsion [s].", 0),
    number("damping.bending", "0", "τ of both bendings [s].", 0),
    number("damping.axial", "0", "τ of the axial strain [s].", 0),
    number("damping.shear", "0", "τ of both shears [s].", 0),
    number("damping.mass_proportional", "0", "c [1/s]: body wrench −c𝕁ξ per length.", 0),
    // ---------------------------------------------------------------- [[loads]]
    tables("loads", "Dead loads, each with a time profile."),
    choice("loads.type", "", "force|moment|gravity|distributed-force|distributed-moment", "force, moment (spatial, at node); gravity (acceleration: force ρA g per length); distributed-force, distributed-moment (spatial, per length, whole beam)."),
    value("loads.node", "", "force, moment: \"start\" | \"end\" | an index 0..N."),
    vector("loads.vector", "", "The load (spatial)."),
    choice("loads.profile", "\"constant\"", "constant|ramp|table", "ramp: 0 before times[0], linear to 1 at times[1]; table: piecewise linear in (times, values), constant outside."),
    numbers("loads.times", "", "Profile times [s]."),
    numbers("loads.values", "", "table: profile values."),
    // ---------------------------------------------------------------- [initial]
    table("initial", "Initial state (default: the reference at rest). Its velocities are for `liebeam simulate`: an error with `liebeam synth` and with a string plucked by release (both start from [excitation])."),
    vector("initial.velocity", "[0, 0, 0]", "Uniform spatial velocity of every section's centre [m/s]."),
    vector("initial.angular_velocity", "[0, 0, 0]", "Uniform spatial angular velocity of every section about its centre [rad/s]; with about, of the whole beam."),
    vector("initial.about", "", "A point [m]: the whole beam turns rigidly about it at angular_velocity, every node moving at velocity + ω × (r − about) (not with twists)."),
    value("initial.twists", "", "One body twist [ωx, ωy, ωz, vx, vy, vz] per node (angular first); excludes velocity and angular_velocity."),
    number("initial.stretch", "0", "α: initial positions r₀ + (1+α)(r − r₀) about the start node (pinned ends then hold a prestressed string).", -1, kInf, true),
    table("initial.mode_velocity", "Adds v(s) = A sin(nπs/L) direction to velocity (not with twists)."),
    integer("initial.mode_velocity.mode", "", "n.", 1, 1e6),
    number("initial.mode_velocity.amplitude", "", "A [m/s]."),
    vector("initial.mode_velocity.direction", "[0, 1, 0]", "Direction (normalised)."),
    // ---------------------------------------------------------------- [integrator]
    table("integrator", "The time integration (`liebeam simulate`)."),
    choice("integrator.scheme", "\"explicit\"", "explicit|implicit|energy-momentum", "The scheme (docs/schemes.md)."),
    choice("integrator.map", "\"cayley\"", "cayley|exp", "The retraction τ of the discrete velocities and strains."),
    positive("integrator.dt", "1e-4", "Time step [s]; the explicit scheme refuses one above its stable estimate."),
    positive("integrator.duration", "", "Simulated time [s]; required by `simulate` unless [audio] sets it. The run takes round(duration/dt) steps (at least 1, at most 1e12) and says so when that is not the duration."),
    number("integrator.tolerance", "1e-13", "Relative residual of a step's solve (of each node's, explicit scheme).", 0, 1, true, true),
    integer("integrator.max_iterations", "20", "Solver iterations (per node, explicit) before an attempt fails.", 1, 1e6),
    boolean("integrator.allow_unstable_time_step", "false", "Run above the stable estimate (stability studies)."),
    choice("integrator.solver", "\"newton\"", "newton|ceres", "newton: native; ceres: the reference (Ceres for the coupled schemes, ceres::TinySolver for the explicit one)."),
    boolean("integrator.reuse_jacobian", "true", "Coupled schemes, newton: keep the factorised Jacobian while it still contracts (simplified Newton)."),
    integer("integrator.max_subdivisions", "6", "Coupled schemes: a failed step is retried as 2, 4, … 2^k sub-steps up to this depth (0: never).", 0, 30),
    integer("integrator.threads", "1", "Coupled schemes: threads for the element evaluations (OpenMP, ≥ 64 elements per thread); results do not depend on it.", 1, 1024),
    // ---------------------------------------------------------------- [output]
    table("output", "Where results go."),
    string("output.dir", "\"out\"", "Output folder (created if missing; not empty)."),
    integer("output.every", "1", "A CSV row every `every` steps.", 1, 1e12),
    integer("output.checkpoint_every", "0", "simulate: every this many steps, DIR/checkpoint.bin (written atomically) from which `liebeam simulate --resume DIR` continues bit for bit; 0: none.", 0, 1e12),
    boolean("output.vtk", "false", "simulate: also a ParaView time series every `every` steps, trajectory.pvd of vtk/step-N.vtp poly-lines (node frames, velocities; strains and stresses per element)."),
    // ---------------------------------------------------------------- [static]
    table("static", "`liebeam static` (then [integrator] and its duration are optional)."),
    choice("static.map", "\"exp\"", "exp|cayley", "exp: exact for piecewise-constant strain; cayley: second order. When absent: integrator.map if that is given, else exp."),
    integer("static.load_steps", "10", "Equal load increments.", 1, 1e6),
    number("static.tolerance", "1e-12", "Relative residual, a strain (stress mismatch / stiffness).", 0, 1, true, true),
    integer("static.max_iterations", "50", "Newton iterations per increment.", 1, 1e6),
    integer("static.max_bisections", "10", "A failing increment is halved down to 1/(load_steps·2^max_bisections).", 0, 30),
    // ---------------------------------------------------------------- [string]
    table("string", "A prestressed string pinned at both ends (Bensoam & Roze eq. 19), instead of [beam] and [boundary]: reference straight and unstretched, length L0 = L/(1+α) along E₁; initial poses r = (1+α) X E₁, R = I."),
    positive("string.length", "", "L [m] between the pins (stretched)."),
    integer("string.elements", "", "Element count: at least 2 (with both ends pinned, one element has no node that can translate); at most 1e5 (memory), `liebeam static` and `modes` at most 1000 (their matrices are dense).", 2, 1e5),
    positive("string.diameter", "", "Round section of the unstretched reference [m] (or [string.section])."),
    positive("string.density", "", "ρ [kg/m³]."),
    positive("string.young", "", "E [Pa]."),
    number("string.poisson", "", "ν (or shear_modulus; exactly one); 0.5 allowed.", -1, 0.5, true, false),
    positive("string.shear_modulus", "", "G [Pa] (or poisson; exactly one)."),
    positive("string.shear_coefficient", "1", "κ (0.8864 for a circle, Timoshenko)."),
    number("string.tension", "", "T [N] (or stretch; exactly one).", 0),
    number("string.stretch", "", "α = T/EA (or tension; exactly one).", 0),
    table("string.section", "Instead of diameter: a section, keys as [beam.section]."),
    choice("string.section.type", "", "circle|rectangle|explicit", "As beam.section.type."),
    positive("string.section.radius", "", "circle: radius [m]."),
    positive("string.section.width", "", "rectangle: width [m]."),
    positive("string.section.height", "", "rectangle: height [m]."),
    positive("string.section.area", "", "explicit: area [m²]."),
    positive("string.section.I2", "", "explicit: I2 [m⁴]."),
    positive("string.section.I3", "", "explicit: I3 [m⁴]."),
    positive("string.section.torsion_constant", "", "explicit: torsion constant [m⁴] (default I2 + I3)."),
    // ---------------------------------------------------------------- [excitation]
    table("excitation", "How a [string] is set in motion (synth; simulate with [audio]: without [audio], simulate refuses [excitation] and [losses]). Positions are fractions of the length from the start pin."),
    choice("excitation.type", "", "pluck|strike|force-file", "The excitation."),
    number("excitation.position", "0.12", "Where, as a fraction of the length (0 < position < 1).", 0, 1, true, true),
    vector("excitation.direction", "[0, 1, 0]", "Unit, ⟂ E₁ (a diagonal excites both planes)."),
    choice("excitation.pluck", "\"release\"", "release|pulse", "pluck: release (static deflection under a point force, released at rest) or pulse (raised-cosine force)."),
    positive("excitation.amplitude", "1e-3", "release: displacement at the point [m]."),
    positive("excitation.pulse_force", "1", "pulse: F [N] of F(t) = F·½(1 − cos 2πt/τ), t < τ."),
    positive("excitation.pulse_duration", "1e-3", "pulse: τ [s]."),
    positive("excitation.hammer_mass", "2.97e-3", "strike: M_H [kg]."),
    positive("excitation.hammer_velocity", "2.0", "strike: initial speed toward the string [m/s]."),
    positive("excitation.felt_stiffness", "4.5e9", "strike: K of the felt law F = K δ₊^p."),
    number("excitation.felt_exponent", "2.5", "strike: p.", 1),
    string("excitation.file", "", "force-file: CSV time,force [s, N] (a header line and # comments allowed), linear between rows, 0 outside; relative to the config file."),
    // ---------------------------------------------------------------- [losses]
    table("losses", "Frequency-dependent losses of a [string] (T60 is an amplitude decay of 60 dB); simulate refuses them together with [damping]."),
    choice("losses.model", "\"none\"", "none|decay|t60|physical", "decay: σ = b1 + b2 k² (k = nπ/L; Bensa et al. 2003); t60: b1, b2 from two T60s; physical: Valette–Cuesta 1/Q (`liebeam synth` only). Inferred from the keys when absent."),
    number("losses.b1", "0", "decay: b1 [1/s].", 0),
    number("losses.b2", "0", "decay: b2 [m²/s].", 0),
    numbers("losses.t60_frequencies", "", "t60: [f1, f2] [Hz]."),
    numbers("losses.t60", "", "t60: [T1, T2] [s] (k² from the stiff-string dispersion EI k⁴ + T k² = μω²)."),
    number("losses.air_density", "1.2", "physical: [kg/m³].", 0),
    number("losses.air_viscosity", "1.8e-5", "physical: [Pa s].", 0),
    number("losses.viscoelastic_loss", "4.5e-3", "physical: δ_ve.", 0),
    number("losses.thermoelastic_loss", "2.03e-4", "physical: the thermoelastic 1/Q.", 0),
    // ---------------------------------------------------------------- [audio]
    table("audio", "Sound: what is recorded and how it is written (synth; simulate with a [string], which then uses the energy–momentum scheme unless integrator.scheme says otherwise, and takes dt and duration from here)."),
    integer("audio.sample_rate", "44100", "Output rate [Hz]: 44100, 48000 or 96000.", 1, 1e6),
    integer("audio.oversampling", "4", "Internal steps per output sample: Δt = 1/(sample_rate · oversampling).", 1, 64),
    positive("audio.duration", "1.0", "Seconds of sound (samples × channels at most 2³⁰: a WAV file's 4 GiB; 6.8 h of mono at 44.1 kHz)."),
    numbers("audio.pickups", "[0.8]", "Fractions of the length in (0, 1), one WAV channel each."),
    choice("audio.quantity", "\"velocity\"", "displacement|velocity|bridge-force|axial-bridge-force", "displacement [m], velocity [m/s], bridge-force [N]: the transverse force on the end pin, or axial-bridge-force [N]: its longitudinal force (along E₁) minus the equilibrium's −T, where phantom partials live (bridge forces: one channel)."),
    vector("audio.direction", "[0, 1, 0]", "Unit, ⟂ E₁: the transverse direction the pickups measure."),
    string("audio.file", "\"sound.wav\"", "A plain file name, written in the output folder."),
    choice("audio.format", "\"float\"", "float|pcm24", "32-bit float or 24-bit PCM."),
    boolean("audio.normalize", "true", "Peak at −1 dBFS; false: samples = value × gain."),
    positive("audio.gain", "1.0", "Only with normalize = false."),
    integer("audio.modes", "0", "`liebeam synth` only: 0 = every mode below the output Nyquist frequency, else the lowest N of those.", 0, 1e6),
    // ---------------------------------------------------------------- [synth]
    table("synth", "`liebeam synth`: how the modal synthesis solves the string (other commands check it and ignore it)."),
    integer("synth.order", "1", "Volterra order. 1: the linear modal synthesis; 2: adds the axial motion and the longitudinal force that pairs of transverse modes drive (phantom partials at f_m ± f_n; no pitch glide, which is of order 3).", 1, 2),
};

const char* type_name(T t) {
  switch (t) {
    case T::kTable: return "table";
    case T::kTables: return "array of tables";
    case T::kNumber: return "number";
    case T::kInteger: return "integer";
    case T::kBoolean: return "boolean";
    case T::kString: return "string";
    case T::kChoice: return "string";
    case T::kVector: return "3 numbers";
    case T::kNumbers: return "numbers";
    case T::kValue: return "value";
  }
  return "value";
}

std::string bound_number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.15g", x);
  return buf;
}

/// Text for a Markdown table cell: '|' escaped.
std::string cell(std::string text) {
  for (std::size_t p = 0; (p = text.find('|', p)) != std::string::npos; p += 2) text.replace(p, 1, "\\|");
  return text;
}

}  // namespace

std::span<const ConfigKey> config_keys() { return kKeys; }

const ConfigKey* find_config_key(std::string_view path) {
  for (const ConfigKey& k : kKeys)
    if (k.path == path) return &k;
  return nullptr;
}

std::vector<std::string_view> ConfigKey::choices() const {
  std::vector<std::string_view> out;
  if (type != Type::kChoice) return out;
  for (std::size_t b = 0; b <= values.size();) {
    const std::size_t e = std::min(values.find('|', b), values.size());
    out.push_back(values.substr(b, e - b));
    b = e + 1;
  }
  return out;
}

std::string ConfigKey::range() const {
  if (type == Type::kChoice) {
    std::string out;
    for (const std::string_view choice : choices()) {
      if (!out.empty()) out += " | ";
      out += '"';
      out += choice;
      out += '"';
    }
    return out;
  }
  if (type != Type::kNumber && type != Type::kInteger) return "";
  const bool has_lo = std::isfinite(min), has_hi = std::isfinite(max);
  std::string out;  // appended piecewise: GCC 12 warns (-Wrestrict) on "literal" + string
  if (has_lo && has_hi) {
    out += min_open ? "(" : "[";
    out += bound_number(min);
    out += ", ";
    out += bound_number(max);
    out += max_open ? ")" : "]";
  } else if (has_lo) {
    out += min_open ? "> " : "≥ ";
    out += bound_number(min);
  } else if (has_hi) {
    out += max_open ? "< " : "≤ ";
    out += bound_number(max);
  }
  return out;
}

std::string config_reference() {
  std::string out =
      "# Configuration keys\n\n"
      "<!-- Generated by `liebeam keys` from src/config_keys.cpp; do not edit. -->\n\n"
      "Every key of a liebeam TOML config, with its type, default and range. Every\n"
      "key is checked (a typo gets \"did you mean\"), a key that the chosen variant\n"
      "does not use is an error, NaN and ±inf are rejected; an error is one line\n"
      "naming the key, and the file, line and column where known (exit code 2).\n"
      "A config describes a beam ([beam] + [boundary]) or a string ([string], pinned\n"
      "at both ends), not both. `--set key=value` changes any key (TOML value syntax,\n"
      "bare words are strings); it can replace the whole `loads` list but not one\n"
      "entry. A default left blank means the key is required, or depends on others\n"
      "as its description says. `liebeam example NAME` prints a commented config.\n";
  // Appended piece by piece: GCC 12 warns (-Wrestrict) on "literal" + std::string.
  for (const ConfigKey& k : kKeys) {
    const bool top = k.path.find('.') == std::string_view::npos;
    if (k.type == T::kTable || k.type == T::kTables) {
      const bool array = k.type == T::kTables;
      out += top ? "\n## `" : "\n### `";
      out += array ? "[[" : "[";
      out += k.path;
      out += array ? "]]" : "]";
      out += "`\n\n";
      out += k.doc;
      out += "\n\n| key | type | default | range | meaning |\n| --- | --- | --- | --- | --- |\n";
      continue;
    }
    out += "| `";
    out += k.path.substr(k.path.rfind('.') + 1);
    out += "` | ";
    out += type_name(k.type);
    out += " | ";
    if (!k.default_value.empty()) {
      out += '`';
      out += k.default_value;
      out += '`';
    }
    out += " | ";
    out += cell(k.range());
    out += " | ";
    out += cell(std::string(k.doc));
    out += " |\n";
  }
  return out;
}

}  // namespace liebeam
