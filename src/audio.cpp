#include "liebeam/audio.hpp"
#include "liebeam/writers.hpp"  // write_file_atomically

#include <sndfile.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace liebeam {
namespace {

[[noreturn]] void invalid(const std::string& what) { throw std::invalid_argument(what); }

bool is_fraction(double x) { return x > 0 && x < 1; }

void check_transverse(const Vector3& d, const char* name) {
  if (!d.allFinite() || std::abs(d.norm() - 1) > 1e-12 || std::abs(d.x()) > 1e-12)
    invalid(std::string(name) + " must be a unit vector perpendicular to the string axis E1");
}

}  // namespace

void Excitation::validate() const {
  if (!is_fraction(position)) invalid("excitation.position must be in (0, 1) (a fraction of the length)");
  check_transverse(direction, "excitation.direction");
  switch (type) {
    case Type::kPluck:
      if (pluck == PluckShape::kRelease && !(amplitude > 0 && std::isfinite(amplitude)))
        invalid("excitation.amplitude must be > 0 [m]");
      if (pluck == PluckShape::kPulse) {
        if (!(pulse_force > 0 && std::isfinite(pulse_force))) invalid("excitation.pulse_force must be > 0 [N]");
        if (!(pulse_duration > 0 && std::isfinite(pulse_duration)))
          invalid("excitation.pulse_duration must be > 0 [s]");
      }
      break;
    case Type::kStrike:
      if (!(hammer_mass > 0 && std::isfinite(hammer_mass))) invalid("excitation.hammer_mass must be > 0 [kg]");
      if (!(hammer_velocity > 0 && std::isfinite(hammer_velocity)))
        invalid("excitation.hammer_velocity must be > 0 [m/s]");
      if (!(felt_stiffness > 0 && std::isfinite(felt_stiffness)))
        invalid("excitation.felt_stiffness must be > 0 [N/m^p]");
      if (!(felt_exponent >= 1 && std::isfinite(felt_exponent)))
        invalid("excitation.felt_exponent must be ≥ 1");
      break;
    case Type::kForceFile:
      if (force_file.empty()) invalid("excitation.force_file must name a file");
      break;
  }
}

double ForceSeries::at(double t) const {
  if (time.empty() || t < time.front() || t > time.back()) return 0;
  const auto it = std::upper_bound(time.begin(), time.end(), t);
  if (it == time.end()) return force.back();
  const size_t i = static_cast<size_t>(it - time.begin());
  if (i == 0) return force.front();
  const double w = (t - time[i - 1]) / (time[i] - time[i - 1]);
  return (1 - w) * force[i - 1] + w * force[i];
}

ForceSeries read_force_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the force file");
  ForceSeries f;
  std::string line;
  int lineno = 0;
  bool header_seen = false;
  while (std::getline(in, line)) {
    ++lineno;
    if (const auto h = line.find('#'); h != std::string::npos) line.resize(h);
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream row(line);
    std::string a, b, extra;
    if (!(row >> a)) continue;  // blank
    const std::string where = path + ":" + std::to_string(lineno) + ": ";
    if (!(row >> b) || (row >> extra))
      throw std::runtime_error(where + "expected two columns 'time,force', got '" + line + "'");
    double t = 0, F = 0;
    try {
      size_t pa = 0, pb = 0;
      t = std::stod(a, &pa);
      F = std::stod(b, &pb);
      if (pa != a.size() || pb != b.size()) throw std::invalid_argument("trailing text");
    } catch (const std::exception&) {
      if (f.time.empty() && !header_seen) {  // one header line
        header_seen = true;
        continue;
      }
      throw std::runtime_error(where + "not two numbers: '" + line + "'");
    }
    if (!std::isfinite(t) || !std::isfinite(F))
      throw std::runtime_error(where + "non-finite value in '" + line + "'");
    if (!f.time.empty() && !(t > f.time.back()))
      throw std::runtime_error(where + "time " + a + " does not increase");
    f.time.push_back(t);
    f.force.push_back(F);
  }
  if (f.time.empty()) throw std::runtime_error(path + ": no 'time,force' rows");
  return f;
}

void Losses::validate() const {
  auto nonneg = [](double x, const char* name) {
    if (!(x >= 0 && std::isfinite(x))) invalid(std::string("losses.") + name + " must be ≥ 0");
  };
  switch (model) {
    case Model::kNone: break;
    case Model::kDecay:
      nonneg(b1, "b1");
      nonneg(b2, "b2");
      break;
    case Model::kT60:
      for (const auto& [f, T] : {t60_low, t60_high})
        if (!(f > 0 && T > 0 && std::isfinite(f) && std::isfinite(T)))
          invalid("losses.t60 entries must be [frequency > 0 Hz, T60 > 0 s]");
      if (!(t60_high.first > t60_low.first))
        invalid("losses.t60 needs two distinct frequencies (ascending)");
      break;
    case Model::kPhysical:
      nonneg(air_density, "air_density");
      nonneg(air_viscosity, "air_viscosity");
      nonneg(viscoelastic_loss, "viscoelastic_loss");
      nonneg(thermoelastic_loss, "thermoelastic_loss");
      break;
  }
}

double StringLossParameters::wavenumber_squared(double omega) const {
  const double rhs = linear_density * omega * omega;
  if (bending_stiffness <= 0) return rhs / tension;
  // EI x² + T x − μω² = 0, x = k², the positive root in a cancellation-free form.
  return 2 * rhs / (tension + std::sqrt(tension * tension + 4 * bending_stiffness * rhs));
}

double decay_rate(const Losses& losses, const StringLossParameters& s, double omega, double k) {
  switch (losses.model) {
    case Losses::Model::kNone: return 0;
    case Losses::Model::kDecay:
    case Losses::Model::kT60: {
      const auto [b1, b2] = decay_coefficients(losses, s);
      return b1 + b2 * k * k;
    }
    case Losses::Model::kPhysical: {
      constexpr double pi = std::numbers::pi;
      const double f = omega / (2 * pi), eta = losses.air_viscosity;
      const double R = 2 * pi * eta + 2 * pi * s.diameter * std::sqrt(pi * eta * losses.air_density * f);
      const double q_air = R / (2 * pi * s.linear_density * f);
      const double q_ve = 4 * pi * pi * s.linear_density * s.bending_stiffness *
                          losses.viscoelastic_loss * f * f / (s.tension * s.tension);
      return 0.5 * omega * (q_air + q_ve + losses.thermoelastic_loss);
    }
  }
  return 0;
}

std::pair<double, double> decay_coefficients(const Losses& losses, const StringLossParameters& s) {
  losses.validate();
  switch (losses.model) {
    case Losses::Model::kNone: return {0, 0};
    case Losses::Model::kDecay: return {losses.b1, losses.b2};
    case Losses::Model::kT60: {
      // σ = 3 ln10 / T60 at each frequency; σ = b1 + b2 k² through both points.
      const double c = 3 * std::log(10.0);
      const double s1 = c / losses.t60_low.second, s2 = c / losses.t60_high.second;
      const double k1 = s.wavenumber_squared(2 * std::numbers::pi * losses.t60_low.first);
      const double k2 = s.wavenumber_squared(2 * std::numbers::pi * losses.t60_high.first);
      const double b2 = (s2 - s1) / (k2 - k1), b1 = s1 - b2 * k1;
      if (b2 < 0 || b1 < 0)
        invalid("losses.t60: the two T60s give b1 = " + std::to_string(b1) + ", b2 = " +
                std::to_string(b2) + "; both must be ≥ 0 (T60 must not rise with frequency, "
                "nor fall faster than b2 k² allows)");
      return {b1, b2};
    }
    case Losses::Model::kPhysical:
      invalid("losses.model = \"physical\" has no (b1, b2) form; use decay_rate()");
  }
  return {0, 0};
}

long AudioOptions::samples() const { return std::lround(duration * sample_rate); }

void AudioOptions::validate() const {
  if (sample_rate != 44100 && sample_rate != 48000 && sample_rate != 96000)
    invalid("audio.sample_rate = " + std::to_string(sample_rate) + " must be 44100, 48000 or 96000");
  if (oversampling < 1 || oversampling > 64) invalid("audio.oversampling must be in [1, 64]");
  if (!(duration > 0 && std::isfinite(duration))) invalid("audio.duration must be > 0 [s]");
  if (pickups.empty()) invalid("audio.pickups must list at least one position");
  // The WAV format's 4 GiB: at most 2^30 32-bit samples over all channels
  // (checked in floating point: duration · rate may not fit a long).
  const double frames = duration * sample_rate;
  if (!(frames * channels() <= kMaxWavSamples)) {
    char buf[240];
    std::snprintf(buf, sizeof buf,
                  "audio.duration = %.6g s is %.4g samples × %d channel(s) at %d Hz, above the "
                  "%.0f a WAV file holds (4 GiB of 32-bit samples)",
                  duration, frames, channels(), sample_rate, kMaxWavSamples);
    invalid(buf);
  }
  for (double p : pickups)
    if (!is_fraction(p)) invalid("audio.pickups must be fractions of the length in (0, 1)");
  check_transverse(direction, "audio.direction");
  if (file.empty()) invalid("audio.file must be a non-empty file name");
  if (!normalize && !(gain > 0 && std::isfinite(gain))) invalid("audio.gain must be > 0");
  if (modes < 0) invalid("audio.modes = " + std::to_string(modes) + " must be ≥ 0 (0: all below Nyquist)");
}

const char* to_string(Excitation::Type t) {
  switch (t) {
    case Excitation::Type::kPluck: return "pluck";
    case Excitation::Type::kStrike: return "strike";
    case Excitation::Type::kForceFile: return "force-file";
  }
  return "?";
}
const char* to_string(AudioOptions::Quantity q) {
  switch (q) {
    case AudioOptions::Quantity::kDisplacement: return "displacement";
    case AudioOptions::Quantity::kVelocity: return "velocity";
    case AudioOptions::Quantity::kBridgeForce: return "bridge-force";
    case AudioOptions::Quantity::kAxialBridgeForce: return "axial-bridge-force";
  }
  return "?";
}
const char* to_string(AudioOptions::SampleFormat f) {
  return f == AudioOptions::SampleFormat::kFloat ? "float" : "pcm24";
}
const char* to_string(Losses::Model m) {
  switch (m) {
    case Losses::Model::kNone: return "none";
    case Losses::Model::kDecay: return "decay";
    case Losses::Model::kT60: return "t60";
    case Losses::Model::kPhysical: return "physical";
  }
  return "?";
}

double peak_of(const std::vector<std::vector<double>>& channels) {
  double p = 0;
  for (const auto& c : channels)
    for (double x : c) p = std::max(p, std::abs(x));
  return p;
}

double wav_scale(const std::vector<std::vector<double>>& channels, const AudioOptions& audio) {
  for (size_t c = 0; c < channels.size(); ++c)
    for (size_t i = 0; i < channels[c].size(); ++i)
      if (!std::isfinite(channels[c][i]))
        throw std::runtime_error("audio: sample " + std::to_string(i) + " of channel " +
                                 std::to_string(c) + " is not finite");
  const double peak = peak_of(channels);
  if (audio.normalize) return peak > 0 ? std::pow(10.0, -1.0 / 20) / peak : 1.0;
  if (audio.format == AudioOptions::SampleFormat::kPcm24 && peak * audio.gain > 1)
    throw std::runtime_error("audio: peak " + std::to_string(peak) + " × gain " +
                             std::to_string(audio.gain) +
                             " > 1 would clip the 24-bit file (lower audio.gain or set normalize)");
  return audio.gain;
}

void write_wav(const std::string& path, const std::vector<std::vector<double>>& channels,
               int sample_rate, AudioOptions::SampleFormat format, double scale) {
  if (channels.empty()) throw std::runtime_error(path + ": no channels to write");
  const size_t frames = channels.front().size();
  for (const auto& c : channels)
    if (c.size() != frames) throw std::runtime_error(path + ": channels of different lengths");
  SF_INFO info{};
  info.samplerate = sample_rate;
  info.channels = static_cast<int>(channels.size());
  info.format = SF_FORMAT_WAV |
                (format == AudioOptions::SampleFormat::kFloat ? SF_FORMAT_FLOAT : SF_FORMAT_PCM_24);
  std::unique_ptr<SNDFILE, int (*)(SNDFILE*)> f(sf_open(path.c_str(), SFM_WRITE, &info), sf_close);
  if (!f) throw std::runtime_error(path + ": cannot write WAV: " + sf_strerror(nullptr));
  // No PEAK chunk: it carries the time of writing, and the same sound must
  // give the same bytes (a resumed run's file is an uninterrupted one's).
  sf_command(f.get(), SFC_SET_ADD_PEAK_CHUNK, nullptr, SF_FALSE);
  std::vector<double> frame_block;
  constexpr size_t kBlock = 4096;
  frame_block.reserve(kBlock * channels.size());
  for (size_t i0 = 0; i0 < frames; i0 += kBlock) {
    const size_t n = std::min(kBlock, frames - i0);
    frame_block.clear();
    for (size_t i = i0; i < i0 + n; ++i)
      for (const auto& c : channels) {
        const double x = c[i] * scale;
        if (!std::isfinite(x))
          throw std::runtime_error(path + ": sample " + std::to_string(i) + " is not finite");
        frame_block.push_back(x);
      }
    if (sf_writef_double(f.get(), frame_block.data(), static_cast<sf_count_t>(n)) !=
        static_cast<sf_count_t>(n))
      throw std::runtime_error(path + ": write failed: " + sf_strerror(f.get()));
  }
}

void write_wav_atomically(const std::string& path, const std::vector<std::vector<double>>& channels,
                          int sample_rate, AudioOptions::SampleFormat format, double scale) {
  write_file_atomically(path, [&](const std::string& tmp) {
    try {
      write_wav(tmp, channels, sample_rate, format, scale);
    } catch (const std::runtime_error& e) {
      std::string m = e.what();  // named after the file, not the temporary
      if (m.rfind(tmp, 0) == 0) m = path + m.substr(tmp.size());
      throw std::runtime_error(m);
    }
  });
}

WavStream::WavStream(const std::string& path, int channels, int sample_rate) : path_(path) {
  SF_INFO info{};
  info.samplerate = sample_rate;
  info.channels = channels;
  info.format = SF_FORMAT_WAV | SF_FORMAT_FLOAT;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  if (!f) throw std::runtime_error(path + ": cannot write WAV: " + sf_strerror(nullptr));
  sf_command(f, SFC_SET_ADD_PEAK_CHUNK, nullptr, SF_FALSE);  // as write_wav
  file_ = f;
}

WavStream::~WavStream() {
  if (file_) sf_close(static_cast<SNDFILE*>(file_));
}

void WavStream::append(const std::vector<std::vector<double>>& channels, double scale) {
  SNDFILE* f = static_cast<SNDFILE*>(file_);
  const std::size_t end = channels.empty() ? 0 : channels.front().size();
  if (end <= frames_) return;
  block_.clear();
  for (std::size_t i = frames_; i < end; ++i)
    for (const auto& c : channels) block_.push_back(c[i] * scale);
  const auto n = static_cast<sf_count_t>(end - frames_);
  if (sf_writef_double(f, block_.data(), n) != n)
    throw std::runtime_error(path_ + ": write failed: " + sf_strerror(f));
  frames_ = end;
  sf_command(f, SFC_UPDATE_HEADER_NOW, nullptr, 0);
}

WavData read_wav(const std::string& path) {
  SF_INFO info{};
  std::unique_ptr<SNDFILE, int (*)(SNDFILE*)> f(sf_open(path.c_str(), SFM_READ, &info), sf_close);
  if (!f) throw std::runtime_error(path + ": cannot read WAV: " + sf_strerror(nullptr));
  WavData w;
  w.sample_rate = info.samplerate;
  std::vector<double> all(static_cast<size_t>(info.frames * info.channels));
  if (sf_readf_double(f.get(), all.data(), info.frames) != info.frames)
    throw std::runtime_error(path + ": short read");
  w.channels.assign(static_cast<size_t>(info.channels),
                    std::vector<double>(static_cast<size_t>(info.frames)));
  for (sf_count_t i = 0; i < info.frames; ++i)
    for (int c = 0; c < info.channels; ++c)
      w.channels[static_cast<size_t>(c)][static_cast<size_t>(i)] =
          all[static_cast<size_t>(i * info.channels + c)];
  return w;
}

}  // namespace liebeam
