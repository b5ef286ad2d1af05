#pragma once
/// @file audio.hpp
/// What sound synthesis needs besides the model: the excitation, the losses,
/// the audio output options, and WAV files (libsndfile). Shared by modal
/// synthesis (`liebeam synth`, synthesis.hpp) and by the nonlinear string
/// (`liebeam simulate` with [audio]); none of it knows which one runs.
///
/// Conventions (docs/sound.md):
/// - positions along the string (excitation point, pickups) are fractions of
///   the length from the start pin, in (0, 1);
/// - transverse quantities are measured along `direction` (unit, ⟂ E₁;
///   default E₂, the plane of the excitation);
/// - T60 is the time for the *amplitude* of a partial to fall by 60 dB (a
///   factor 1000): T60 = 3 ln 10 / σ for an amplitude ∝ e^{−σt};
/// - WAV samples are value × scale, where scale = 1/peak · 10^{−1/20} when
///   `normalize` (peak at −1 dBFS), else `gain`; the scale is reported.

#include <string>
#include <utility>
#include <vector>

#include "liebeam/se3.hpp"

namespace liebeam {

/// [excitation]: how the string is set in motion.
struct Excitation {
  enum class Type {
    kPluck,      ///< released from a static shape, or a raised-cosine force pulse
    kStrike,     ///< a hammer with a felt law F = K δ₊^p, the contact solved each sample
    kForceFile,  ///< a force time series F(t) [N] from a file, at one point
  };
  enum class PluckShape {
    kRelease,  ///< static deflection with `amplitude` [m] at the point, released at rest at t = 0
    kPulse,    ///< force F(t) = pulse_force · ½(1 − cos 2πt/pulse_duration) for t < pulse_duration
  };
  Type type = Type::kStrike;
  double position = 0.12;                   ///< fraction of the length, in (0, 1)
  Vector3 direction = Vector3::UnitY();     ///< unit, ⟂ E₁ (the string axis)

  PluckShape pluck = PluckShape::kRelease;
  double amplitude = 1e-3;        ///< pluck release: displacement at the point [m] (> 0)
  double pulse_force = 1.0;       ///< pluck pulse: peak force [N] (> 0)
  double pulse_duration = 1e-3;   ///< pluck pulse: duration [s] (> 0)

  double hammer_mass = 2.97e-3;     ///< M_H [kg] (> 0); C4 of Chaigne–Askenfelt
  double hammer_velocity = 2.0;     ///< initial velocity toward the string [m/s] (> 0)
  double felt_stiffness = 4.5e9;    ///< K [N/m^p] (> 0)
  double felt_exponent = 2.5;       ///< p (≥ 1)

  std::string force_file;  ///< force-file: CSV "time,force" rows [s, N] (see read_force_file)

  /// Throws std::invalid_argument naming the field.
  void validate() const;
};

/// F(t) of a force time series: linear between samples, 0 before the first
/// and after the last.
struct ForceSeries {
  std::vector<double> time;   ///< strictly increasing [s]
  std::vector<double> force;  ///< [N]
  double at(double t) const;
};

/// Reads "time,force" rows (comma or whitespace separated; '#' comments and
/// one header line allowed). Throws std::runtime_error naming the file and
/// line for an unreadable file, a malformed or non-finite number, or times
/// that do not increase.
ForceSeries read_force_file(const std::string& path);

/// [losses]: the decay rate σ (amplitude ∝ e^{−σt}) of each partial.
struct Losses {
  enum class Model {
    kNone,      ///< lossless
    kDecay,     ///< σ(k) = b1 + b2 k² (stable frequency-dependent loss; Bensa et al. 2003)
    kT60,       ///< b1, b2 fitted to T60 given at two frequencies
    kPhysical,  ///< Valette–Cuesta: air viscosity, viscoelastic and thermoelastic 1/Q
  };
  Model model = Model::kNone;
  double b1 = 0;  ///< [1/s] (≥ 0)
  double b2 = 0;  ///< [m²/s] (≥ 0)
  /// kT60: (frequency [Hz], T60 [s]) at two distinct frequencies.
  std::pair<double, double> t60_low{100, 10}, t60_high{2000, 2};
  /// kPhysical (Valette–Cuesta 1993): air density [kg/m³] and dynamic
  /// viscosity [Pa s], viscoelastic loss angle δ_ve and thermoelastic 1/Q_te.
  double air_density = 1.2, air_viscosity = 1.8e-5;
  double viscoelastic_loss = 4.5e-3, thermoelastic_loss = 2.03e-4;

  void validate() const;
};

/// What the loss models need of the string (stretched state).
struct StringLossParameters {
  double tension = 0;            ///< T [N]
  double linear_density = 0;     ///< μ [kg/m]
  double bending_stiffness = 0;  ///< EI [N m²]
  double diameter = 0;           ///< d [m] (air friction)
  /// k² of a transverse wave of angular frequency ω (stiff string:
  /// EI k⁴ + T k² = μ ω²).
  double wavenumber_squared(double omega) const;
};

/// σ [1/s] of a partial of angular frequency ω and wavenumber k [rad/m]:
/// kDecay/kT60 b1 + b2 k²; kPhysical ω/(2Q), 1/Q = 1/Q_air + 1/Q_ve + 1/Q_te
/// with (Valette–Cuesta; Issanchou et al. 2017) 1/Q_air = R/(2πμf),
/// R = 2πη + 2πd√(πηρ_air f), 1/Q_ve = 4π²μ EI δ_ve f² / T².
double decay_rate(const Losses& losses, const StringLossParameters& string, double omega,
                  double k);

/// (b1, b2) of kDecay, or fitted to the two T60s of kT60 (k² of each
/// frequency from StringLossParameters::wavenumber_squared). Throws
/// std::invalid_argument for kPhysical ((0, 0) for kNone) or a fit
/// with b1 < 0 or b2 < 0 (T60 rising with frequency).
std::pair<double, double> decay_coefficients(const Losses& losses,
                                             const StringLossParameters& string);

/// Samples (over all channels) a WAV file holds: 4 GiB of 32-bit samples.
inline constexpr double kMaxWavSamples = 1073741824.0;  // 2^30

/// [audio]: what is recorded and how it is written.
struct AudioOptions {
  enum class Quantity {
    kDisplacement,  ///< transverse displacement along `direction` [m] at each pickup
    kVelocity,      ///< its time derivative [m/s]
    kBridgeForce,   ///< transverse force the string exerts on the end pin (s = L) [N]
    /// Longitudinal force the string exerts on the end pin, along E₁, minus
    /// its value at the prestressed equilibrium (−T) [N]: where phantom
    /// partials live. One channel.
    kAxialBridgeForce,
  };
  enum class SampleFormat { kFloat, kPcm24 };
  int sample_rate = 44100;  ///< 44100, 48000 or 96000 [Hz]
  int oversampling = 4;     ///< internal steps per output sample (≥ 1); Δt = 1/(rate · oversampling)
  double duration = 1.0;    ///< [s] (> 0; samples × channels ≤ kMaxWavSamples)
  std::vector<double> pickups{0.8};  ///< fractions of the length, one WAV channel each
  Quantity quantity = Quantity::kVelocity;
  Vector3 direction = Vector3::UnitY();  ///< unit, ⟂ E₁
  std::string file = "sound.wav";        ///< relative to the output folder
  SampleFormat format = SampleFormat::kFloat;
  bool normalize = true;  ///< scale the peak to −1 dBFS; else samples = value × gain
  double gain = 1.0;      ///< used when !normalize (> 0)
  /// Modal synthesis only (`liebeam synth`): at most this many modes, lowest
  /// first, of those below sample_rate/2; 0 = all of them (≥ 0).
  int modes = 0;

  /// Channels of the output: one for the bridge forces, else one per pickup.
  int channels() const {
    return quantity == Quantity::kBridgeForce || quantity == Quantity::kAxialBridgeForce
               ? 1
               : static_cast<int>(pickups.size());
  }
  /// Output samples and internal steps: round(duration · sample_rate), × oversampling.
  long samples() const;
  double time_step() const { return 1.0 / (double(sample_rate) * oversampling); }
  void validate() const;
};

const char* to_string(Excitation::Type t);            ///< "pluck", "strike", "force-file"
const char* to_string(AudioOptions::Quantity q);      ///< "displacement", "velocity", "bridge-force", "axial-bridge-force"
const char* to_string(AudioOptions::SampleFormat f);  ///< "float", "pcm24"
const char* to_string(Losses::Model m);               ///< "none", "decay", "t60", "physical"

/// Largest |value| over all channels (0 for none).
double peak_of(const std::vector<std::vector<double>>& channels);

/// The WAV scale of AudioOptions (see the file comment). Throws
/// std::runtime_error if a sample is not finite, or a PCM file would clip
/// (|value × gain| > 1 without normalize).
double wav_scale(const std::vector<std::vector<double>>& channels, const AudioOptions& audio);

/// Writes equal-length channels (interleaved) at `sample_rate`, each sample
/// value × scale, as 32-bit float or 24-bit PCM. Throws std::runtime_error
/// naming the path (libsndfile's message) or a non-finite sample.
void write_wav(const std::string& path, const std::vector<std::vector<double>>& channels,
               int sample_rate, AudioOptions::SampleFormat format, double scale);

/// Writes the WAV as write_wav does, into a per-process temporary file
/// renamed onto `path`: a reader (or a killed run) never sees half of it.
void write_wav_atomically(const std::string& path, const std::vector<std::vector<double>>& channels,
                          int sample_rate, AudioOptions::SampleFormat format, double scale);

/// A WAV file written while the sound is produced: 32-bit float frames
/// appended at a fixed scale, the header brought up to date at every
/// append() (libsndfile's SFC_UPDATE_HEADER_NOW), so that the file is a
/// playable WAV of the frames so far at any moment, a kill -9 included.
class WavStream {
 public:
  /// Throws std::runtime_error naming the path when it cannot be created.
  WavStream(const std::string& path, int channels, int sample_rate);
  ~WavStream();
  WavStream(const WavStream&) = delete;
  WavStream& operator=(const WavStream&) = delete;

  /// Appends frames [frames(), channels[0].size()) of `channels`, each
  /// sample × scale, and updates the header. Throws std::runtime_error
  /// naming the path when the write fails (a full disk).
  void append(const std::vector<std::vector<double>>& channels, double scale);
  /// Frames written so far.
  std::size_t frames() const { return frames_; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  void* file_ = nullptr;  // SNDFILE*
  std::size_t frames_ = 0;
  std::vector<double> block_;
};

/// A WAV file read back (for tests and tools): channels of samples as stored.
struct WavData {
  int sample_rate = 0;
  std::vector<std::vector<double>> channels;
};
WavData read_wav(const std::string& path);

}  // namespace liebeam
