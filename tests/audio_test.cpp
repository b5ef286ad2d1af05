/// @file audio_test.cpp
/// The sound foundation (audio.hpp) and its config sections: WAV files
/// through libsndfile (round trip, −1 dBFS normalisation, no silent
/// clipping), the force time series, the loss models (the T60 fit passes
/// through both given decay times on the stiff-string dispersion, the
/// thermoelastic Q is frequency-independent), and [excitation]/[losses]/
/// [audio] keys with errors that name the culprit.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <random>
#include <string>

#include "liebeam/audio.hpp"
#include "liebeam/config.hpp"

namespace liebeam {
namespace {

namespace fs = std::filesystem;

fs::path temp_file(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("liebeam-audio-test-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

std::vector<std::vector<double>> noise(int channels, int frames, double amplitude) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-amplitude, amplitude);
  std::vector<std::vector<double>> c(channels, std::vector<double>(frames));
  for (auto& ch : c)
    for (double& x : ch) x = u(rng);
  return c;
}

TEST(Wav, FloatRoundTripIsExactToSinglePrecision) {
  const auto c = noise(2, 1000, 0.9);
  const auto path = temp_file("f.wav");
  write_wav(path, c, 48000, AudioOptions::SampleFormat::kFloat, 1.0);
  const WavData w = read_wav(path);
  ASSERT_EQ(w.sample_rate, 48000);
  ASSERT_EQ(w.channels.size(), 2u);
  ASSERT_EQ(w.channels[1].size(), 1000u);
  for (int ch = 0; ch < 2; ++ch)
    for (int i = 0; i < 1000; ++i)
      EXPECT_NEAR(w.channels[ch][i], c[ch][i], 6e-8 * std::abs(c[ch][i]) + 1e-30);
}

TEST(Wav, Pcm24RoundTripWithinOneQuantisationStep) {
  const auto c = noise(1, 2000, 0.99);
  const auto path = temp_file("p.wav");
  write_wav(path, c, 44100, AudioOptions::SampleFormat::kPcm24, 1.0);
  const WavData w = read_wav(path);
  double worst = 0;
  for (int i = 0; i < 2000; ++i) worst = std::max(worst, std::abs(w.channels[0][i] - c[0][i]));
  // One step of 24-bit is 2^-23; libsndfile writes round(x (2^23 − 1)) and
  // reads back n / 2^23, which adds up to one more step near full scale.
  EXPECT_LE(worst, 2 * std::ldexp(1.0, -23));
  EXPECT_GT(worst, 0);                     // really quantised
}

TEST(Wav, NormaliseSetsThePeakToMinusOneDbfs) {
  auto c = noise(2, 500, 3e-4);  // physical units, e.g. metres
  c[1][17] = -4e-4;              // the peak, negative
  AudioOptions a;
  const double scale = wav_scale(c, a);
  EXPECT_NEAR(4e-4 * scale, std::pow(10.0, -1.0 / 20), 1e-15);
  const auto path = temp_file("n.wav");
  write_wav(path, c, 44100, a.format, scale);
  EXPECT_NEAR(read_wav(path).channels[1][17], -std::pow(10.0, -1.0 / 20), 1e-7);
}

TEST(Wav, RefusesToClipOrWriteNaN) {
  auto c = noise(1, 10, 0.5);
  AudioOptions a;
  a.normalize = false;
  a.gain = 3.0;
  a.format = AudioOptions::SampleFormat::kPcm24;
  EXPECT_THROW(wav_scale(c, a), std::runtime_error);  // 0.5 × 3 > 1 in 24-bit
  a.format = AudioOptions::SampleFormat::kFloat;
  EXPECT_EQ(wav_scale(c, a), 3.0);  // float files hold values above 1
  c[0][4] = std::nan("");
  try {
    wav_scale(c, a);
    FAIL() << "NaN accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("sample 4"), std::string::npos) << e.what();
  }
  EXPECT_THROW(write_wav(temp_file("nan.wav"), c, 44100, a.format, 1.0), std::runtime_error);
  EXPECT_THROW(write_wav("/nonexistent-dir/x.wav", noise(1, 4, 0.1), 44100, a.format, 1.0),
               std::runtime_error);
}

TEST(ForceFile, ReadsHeaderCommentsAndInterpolatesLinearly) {
  const auto path = temp_file("force.csv");
  std::ofstream(path) << "time,force\n# a comment\n0.0, 0.0\n0.001,2.0   # peak\n0.003 0.0\n";
  const ForceSeries f = read_force_file(path);
  ASSERT_EQ(f.time.size(), 3u);
  EXPECT_DOUBLE_EQ(f.at(0.0005), 1.0);
  EXPECT_DOUBLE_EQ(f.at(0.002), 1.0);
  EXPECT_EQ(f.at(-1.0), 0.0);
  EXPECT_EQ(f.at(0.004), 0.0);  // zero after the last sample
}

TEST(ForceFile, ErrorsNameFileAndLine) {
  const auto path = temp_file("bad.csv");
  std::ofstream(path) << "t,F\n0,1\n0.002,1\n0.001,2\n";
  try {
    read_force_file(path);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(path.string() + ":4:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("does not increase"), std::string::npos) << e.what();
  }
  std::ofstream(path) << "0,1\n0.1,abc\n";
  EXPECT_THROW(read_force_file(path), std::runtime_error);
  std::ofstream(path) << "0,1,2\n";
  EXPECT_THROW(read_force_file(path), std::runtime_error);
  EXPECT_THROW(read_force_file(temp_file("missing.csv")), std::runtime_error);
}

/// The C4 piano string [docs/validation.md, "Reference problems: Strings"], stretched state.
StringLossParameters c4() {
  StringLossParameters s;
  s.tension = 670;
  s.linear_density = 6.3387e-3;
  s.diameter = 1.01396e-3;
  const double r = 0.5 * s.diameter;
  s.bending_stiffness = 2e11 * std::numbers::pi * std::pow(r, 4) / 4;
  return s;
}

TEST(Losses, WavenumberSolvesTheStiffStringDispersion) {
  const StringLossParameters s = c4();
  for (double f : {50.0, 262.0, 5000.0, 20000.0}) {
    const double w = 2 * std::numbers::pi * f, k2 = s.wavenumber_squared(w);
    const double lhs = s.bending_stiffness * k2 * k2 + s.tension * k2;
    EXPECT_NEAR(lhs / (s.linear_density * w * w), 1.0, 1e-13) << f;
  }
  StringLossParameters ideal = s;
  ideal.bending_stiffness = 0;
  EXPECT_DOUBLE_EQ(ideal.wavenumber_squared(100.0), 100.0 * 100.0 * s.linear_density / s.tension);
}

TEST(Losses, T60FitReproducesBothDecayTimes) {
  Losses l;
  l.model = Losses::Model::kT60;
  l.t60_low = {262, 6.0};
  l.t60_high = {2000, 1.5};
  const StringLossParameters s = c4();
  for (const auto& [f, T60] : {l.t60_low, l.t60_high}) {
    const double w = 2 * std::numbers::pi * f, k = std::sqrt(s.wavenumber_squared(w));
    const double sigma = decay_rate(l, s, w, k);
    // amplitude e^{-σ T60} = 10^{-3}: −60 dB
    EXPECT_NEAR(std::exp(-sigma * T60), 1e-3, 1e-15) << f;
  }
  const auto [b1, b2] = decay_coefficients(l, s);
  EXPECT_GT(b1, 0);
  EXPECT_GT(b2, 0);
  l.t60_high = {2000, 8.0};  // rising with frequency: no b2 ≥ 0
  EXPECT_THROW(decay_coefficients(l, s), std::invalid_argument);
}

TEST(Losses, ThermoelasticLossHasAFrequencyIndependentQ) {
  Losses l;
  l.model = Losses::Model::kPhysical;
  l.air_density = l.air_viscosity = l.viscoelastic_loss = 0;
  l.thermoelastic_loss = 2e-4;
  const StringLossParameters s = c4();
  for (double f : {100.0, 1000.0, 10000.0}) {
    const double w = 2 * std::numbers::pi * f;
    EXPECT_NEAR(decay_rate(l, s, w, 1.0) / w, 0.5 * 2e-4, 1e-18);  // σ = ω/(2Q)
  }
  // viscoelastic 1/Q grows like f²: σ like f³
  l.thermoelastic_loss = 0;
  l.viscoelastic_loss = 4.5e-3;
  const double r = decay_rate(l, s, 2000.0, 1.0) / decay_rate(l, s, 1000.0, 1.0);
  EXPECT_NEAR(r, 8.0, 1e-12);
}

TEST(AudioValidate, NamesTheField) {
  AudioOptions a;
  a.sample_rate = 22050;
  EXPECT_THROW(a.validate(), std::invalid_argument);
  a = {};
  a.pickups = {0.5, 1.2};
  try {
    a.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("audio.pickups"), std::string::npos);
  }
  Excitation e;
  e.direction = Vector3::UnitX();
  EXPECT_THROW(e.validate(), std::invalid_argument);
  e = {};
  e.felt_exponent = 0.5;
  EXPECT_THROW(e.validate(), std::invalid_argument);
}

// ------------------------------------------------------------------ config

const std::string kString = R"([string]
length = 0.62
elements = 20
diameter = 1.0e-3
density = 7850.0
young = 2.0e11
poisson = 0.3
shear_coefficient = 0.8864
tension = 670.0
)";

std::string error_of(const std::string& text, ConfigUse use = ConfigUse::kSimulate,
                     std::vector<std::string> overrides = {}) {
  try {
    parse_config(text, "s.toml", overrides, use);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(AudioConfig, AudioSetsTheStepTheDurationAndTheScheme) {
  const auto cfg = parse_config(kString + "[excitation]\ntype = \"strike\"\n[audio]\n"
                                          "oversampling = 4\nduration = 0.25\n",
                                "s.toml");
  ASSERT_TRUE(cfg.audio && cfg.excitation);
  EXPECT_DOUBLE_EQ(cfg.integrator.dt, 1.0 / 176400);
  EXPECT_DOUBLE_EQ(cfg.duration, 0.25);
  EXPECT_EQ(cfg.integrator.scheme, Scheme::kEnergyMomentum);
  EXPECT_EQ(cfg.audio->samples(), 11025);
  EXPECT_EQ(cfg.excitation->type, Excitation::Type::kStrike);
  EXPECT_EQ(cfg.losses.model, Losses::Model::kNone);
}

TEST(AudioConfig, SynthNeedsNoIntegratorAndInfersTheLossModel) {
  const auto cfg = parse_config(kString + "[excitation]\ntype = \"pluck\"\namplitude = 2e-3\n"
                                          "[losses]\nb1 = 0.5\nb2 = 1e-4\n",
                                "s.toml", {}, ConfigUse::kSynth);
  EXPECT_EQ(cfg.excitation->pluck, Excitation::PluckShape::kRelease);
  EXPECT_DOUBLE_EQ(cfg.excitation->amplitude, 2e-3);
  EXPECT_EQ(cfg.losses.model, Losses::Model::kDecay);
  EXPECT_DOUBLE_EQ(cfg.losses.b2, 1e-4);
  EXPECT_EQ(cfg.audio->sample_rate, 44100);  // defaults
}

TEST(AudioConfig, ForceFileIsRelativeToTheConfigFolder) {
  const auto dir = temp_file("cfg");
  fs::create_directories(dir);
  const auto path = dir / "c.toml";
  std::ofstream(path) << kString << "[excitation]\ntype = \"force-file\"\nfile = \"f.csv\"\n";
  const auto cfg = load_config(path.string(), {}, ConfigUse::kSynth);
  EXPECT_EQ(fs::path(cfg.excitation->force_file), dir / "f.csv");
}

TEST(AudioConfig, BadInputNamesTheCulprit) {
  const std::string strike = kString + "[excitation]\ntype = \"strike\"\n";
  EXPECT_NE(error_of(strike + "[audio]\nsample_rate = 22050\n").find("audio.sample_rate"),
            std::string::npos);
  EXPECT_NE(error_of(strike + "[audio]\npickups = [0.5, 1.5]\n").find("audio.pickups"),
            std::string::npos);
  EXPECT_NE(error_of(strike + "[audio]\npickup = [0.5]\n").find("pickups"),  // suggestion
            std::string::npos);
  EXPECT_NE(error_of(strike + "[audio]\n[integrator]\ndt = 1e-6\n").find("integrator.dt"),
            std::string::npos);
  EXPECT_NE(error_of(strike + "hammer_mass = -1.0\n[audio]\n").find("excitation.hammer_mass"),
            std::string::npos);
  EXPECT_NE(error_of(strike + "amplitude = 1e-3\n[audio]\n").find("excitation.amplitude"),
            std::string::npos);  // a pluck key on a strike
  EXPECT_NE(error_of(kString + "[audio]\n").find("[excitation]"), std::string::npos);
  EXPECT_NE(error_of(strike + "[losses]\nmodel = \"t60\"\n[audio]\n").find("losses.t60"),
            std::string::npos);
  EXPECT_NE(error_of(strike + "[audio]\nnormalize = true\ngain = 2.0\n").find("audio.gain"),
            std::string::npos);
  // sound needs a string
  const std::string beam = "[beam]\nlength = 1.0\nelements = 2\n[beam.stiffness]\nEA = 1.0\n"
                           "GA = 1.0\nGJ = 1.0\nEI = 1.0\n[beam.inertia]\nrhoA = 1.0\n"
                           "rhoJ = [1.0, 1.0, 1.0]\n[audio]\n[integrator]\nduration = 1.0\n";
  EXPECT_NE(error_of(beam).find("[string]"), std::string::npos) << error_of(beam);
  // [excitation] without [audio] in simulate: said, not ignored
  EXPECT_NE(error_of(strike + "[integrator]\ndt = 1e-6\nduration = 1e-3\n").find("[audio]"),
            std::string::npos);
}

// [initial]'s velocities are refused where nothing would use them (modal
// synthesis; a release from the static shape, at rest by definition) and
// kept where the run starts from them (a struck string in simulate).
TEST(AudioConfig, InitialVelocitiesOnlyWhereTheRunStartsFromThem) {
  const std::string strike = kString + "[excitation]\ntype = \"strike\"\n[audio]\n";
  const std::string release = kString + "[excitation]\ntype = \"pluck\"\n[audio]\n";
  std::string twists = "initial.twists=[";
  for (int a = 0; a <= 20; ++a) twists += std::string(a ? ", " : "") + "[0.0, 0.0, 0.0, 0.0, 0.1, 0.0]";
  const std::vector<std::string> sets[] = {{"initial.velocity=[0.0, 0.1, 0.0]"},
                                           {"initial.angular_velocity=[0.0, 0.0, 1.0]"},
                                           {"initial.mode_velocity={mode=1, amplitude=0.1}"},
                                           {twists + "]"}};
  for (const auto& set : sets) {
    const std::string key = set[0].substr(0, set[0].find('='));
    const std::string synth = error_of(strike, ConfigUse::kSynth, set);
    EXPECT_NE(synth.find("'" + key + "' is not used by `liebeam synth`"), std::string::npos)
        << key << ": " << synth;
    const std::string pluck = error_of(release, ConfigUse::kSimulate, set);
    EXPECT_NE(pluck.find("'" + key + "' cannot be combined with excitation.pluck = \"release\""),
              std::string::npos)
        << key << ": " << pluck;
  }
  const auto cfg = parse_config(strike, "s.toml", {"initial.velocity=[0.0, 0.1, 0.0]"});
  EXPECT_EQ(cfg.initial.velocity, Vector3(0, 0.1, 0));
  EXPECT_EQ(error_of(release, ConfigUse::kSimulate), "");
  EXPECT_EQ(error_of(strike, ConfigUse::kSynth), "");
}

}  // namespace
}  // namespace liebeam
