#include "liebeam/excitation.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <tuple>

#include "liebeam/discretisation.hpp"
#include "liebeam/statics.hpp"

namespace liebeam {

namespace {

[[noreturn]] void invalid(const std::string& m) { throw std::invalid_argument(m); }

/// The pluck's static shape: force F·d at node a0 of the string (pins held at
/// the equilibrium), F rescaled by the secant on w(a0) until w(a0) = amplitude.
void pluck_release(const BeamModel& string_model, const std::vector<Se3>& equilibrium,
                   NonlinearString* s) {
  const Excitation& e = s->excitation;
  const double x0 = s->length * s->excitation_node / s->elements();
  BeamModel m = string_model;
  m.loads.clear();
  m.damping = Damping{};
  Load f;
  f.kind = Load::Kind::kForce;
  f.node = s->excitation_node;
  m.loads.push_back(f);
  StaticOptions opt;
  opt.map = RetractionKind::kCayley;
  opt.load_steps = 4;
  // Linear string: w(x0) = F x0 (L − x0) / (T L).
  double force = e.amplitude * s->tension * s->length / (x0 * (s->length - x0));
  double w = 0;
  std::vector<Se3> poses;
  for (int it = 0; it < 8; ++it) {
    m.loads[0].vector = force * e.direction;
    const StaticResult r = solve_static(m, opt, equilibrium);
    if (!r.converged)
      invalid("excitation (pluck release): the static deflection with amplitude " +
              std::to_string(e.amplitude) + " m did not converge: " + r.message);
    poses = r.poses;
    w = s->displacement(poses, s->excitation_node, e.direction);
    if (std::abs(w - e.amplitude) <= 1e-9 * e.amplitude) break;
    force *= e.amplitude / w;  // secant through 0 (w ∝ F to leading order)
  }
  if (!(std::abs(w - e.amplitude) <= 1e-6 * e.amplitude))
    invalid("excitation (pluck release): could not reach amplitude " + std::to_string(e.amplitude) +
            " m (got " + std::to_string(w) + " m)");
  s->initial.poses = poses;
  s->initial.body_twists.clear();
  s->initial.velocity.setZero();
  s->initial.angular_velocity.setZero();
  s->pluck_force = force;
  s->pluck_amplitude = w;
}

Load driven_force(int node) {
  Load l;
  l.kind = Load::Kind::kForce;
  l.node = node;
  return l;  // vector set by StringDriver before every step; constant profile
}

}  // namespace

NonlinearString make_nonlinear_string(const BeamModel& model, const InitialConditions& initial,
                                      const StringSetup& string, const Excitation& excitation,
                                      const Losses& losses, double dt) {
  NonlinearString s;
  s.model = model;
  s.initial = initial;
  s.excitation = excitation;
  s.excitation.validate();
  const int N = s.model.elements();
  if (N < 2)
    invalid("a nonlinear string needs at least 2 elements (it has " + std::to_string(N) +
            "): with both ends pinned, one element has no node that can translate, to "
            "strike, pluck or hear");
  const double alpha = string.stretch;
  s.length = string.length;
  s.tension = string.tension;
  s.linear_density = s.model.properties.inertia[3] / (1 + alpha);  // ρA L0 = μ L
  for (const Se3& G : s.model.reference.poses) s.equilibrium.push_back((1 + alpha) * G.r);
  s.excitation_node = std::clamp(static_cast<int>(std::lround(s.excitation.position * N)), 1, N - 1);

  // Losses (file comment): b1 → mass-proportional, b2 → driven viscous loads.
  if (losses.model == Losses::Model::kPhysical)
    invalid("losses.model = \"physical\" is not supported by the nonlinear string (`liebeam "
            "simulate`): its per-partial 1/Q has no time-domain form in this model; use "
            "\"t60\" or \"decay\" (or `liebeam synth`)");
  if (losses.model != Losses::Model::kNone) {
    if (s.model.damping.active())
      invalid("[losses] cannot be combined with [damping] (give one)");
    StringLossParameters p;
    p.tension = s.tension;
    p.linear_density = s.linear_density;
    p.bending_stiffness = s.model.properties.stiffness[1];
    // Round section: J₁/A = r²/2 (the diameter only enters the physical model).
    p.diameter = 2 * std::sqrt(2 * s.model.properties.inertia[0] / s.model.properties.inertia[3]);
    std::tie(s.b1, s.b2) = decay_coefficients(losses, p);
    s.model.damping.mass_proportional = 2 * s.b1;
    if (s.b2 > 0) {
      const double dx = s.length / N;
      const double courant = 8 * s.b2 * dt / (dx * dx);
      if (courant > 1) {
        std::ostringstream os;
        os.precision(4);
        os << "losses: b2 = " << s.b2 << " m^2/s is too large for dt = " << dt
           << " s with " << N << " elements (8 b2 dt/dx^2 = " << courant
           << " > 1; the viscous string force is explicit): raise audio.oversampling or "
              "lower string.elements";
        invalid(os.str());
      }
      s.viscosity_load = static_cast<int>(s.model.loads.size());
      for (int a = 1; a < N; ++a) s.model.loads.push_back(driven_force(a));
    }
  }

  const Excitation& e = s.excitation;
  if (e.type == Excitation::Type::kPluck && e.pluck == Excitation::PluckShape::kRelease) {
    pluck_release(model, s.initial.poses, &s);
  } else {
    s.force_load = static_cast<int>(s.model.loads.size());
    s.model.loads.push_back(driven_force(s.excitation_node));
  }
  return s;
}

// ---------------------------------------------------------------- StringDriver

StringDriver::StringDriver(Integrator& integrator, const NonlinearString& string)
    : integrator_(integrator), s_(string), dt_(integrator.options().dt) {
  if (s_.excitation.type == Excitation::Type::kForceFile)
    series_ = read_force_file(s_.excitation.force_file);
  if (s_.viscosity_load >= 0) {
    velocities_.assign(s_.model.nodes(), Vector3::Zero());
    viscous_.assign(s_.model.nodes() - 2, Vector3::Zero());
  }
}

double StringDriver::felt(double delta) const {
  return delta > 0 ? s_.excitation.felt_stiffness * std::pow(delta, s_.excitation.felt_exponent) : 0;
}

double StringDriver::hammer_energy() const {
  const Excitation& e = s_.excitation;
  const double delta = std::max(0.0, y_ - w_);
  return 0.5 * e.hammer_mass * v_ * v_ +
         e.felt_stiffness / (e.felt_exponent + 1) * std::pow(delta, e.felt_exponent + 1);
}

double StringDriver::contact_duration() const {
  return first_contact_ < 0 ? 0 : last_contact_ - first_contact_;
}

void StringDriver::begin(const Integrator& integrator, long) {
  if (&integrator != &integrator_)
    throw std::logic_error("StringDriver: observing an integrator it was not made for");
  const Excitation& e = s_.excitation;
  const int a0 = s_.excitation_node;
  w_ = s_.displacement(integrator.poses(), a0, e.direction);
  const Se3& g = integrator.poses()[a0];
  const double w_dot = (g.R * linear(integrator.twists()[a0])).dot(e.direction);
  w_prev_ = w_ - dt_ * w_dot;
  y_ = w_;  // the hammer touches the string at t = 0
  v_ = e.hammer_velocity;
  force_ = 0;
  impulse_ = felt_impulse_ = max_force_ = work_ = 0;
  first_contact_ = last_contact_ = -1;
  prepare_step(integrator);
}

void StringDriver::observe(const Integrator& integrator) {
  if (&integrator != &integrator_)
    throw std::logic_error("StringDriver: observing an integrator it was not made for");
  if (s_.force_load >= 0) {  // the step just taken had the force step_force_
    const double t = integrator.time() - dt_;
    impulse_ += dt_ * step_force_;
    max_force_ = std::max(max_force_, std::abs(step_force_));
    if (step_force_ != 0) {
      if (first_contact_ < 0) first_contact_ = t;
      last_contact_ = t + dt_;
    }
  }
  if (s_.excitation.type == Excitation::Type::kStrike) {
    const double w = s_.displacement(integrator.poses(), s_.excitation_node, s_.excitation.direction);
    work_ += step_force_ * (w - w_);
    w_prev_ = w_;
    w_ = w;
    y_ = y_next_;
    v_ = v_next_;
    const double f = felt(y_ - w_);
    felt_impulse_ += 0.5 * dt_ * (force_ + f);
    force_ = f;
  } else if (s_.force_load >= 0) {
    const double w = s_.displacement(integrator.poses(), s_.excitation_node, s_.excitation.direction);
    work_ += step_force_ * (w - w_);
    w_ = w;
  }
  prepare_step(integrator);
}

void StringDriver::prepare_step(const Integrator& integrator) {
  const Excitation& e = s_.excitation;
  const double t = integrator.time();
  if (s_.force_load >= 0) {
    switch (e.type) {
      case Excitation::Type::kStrike: {
        const double M = e.hammer_mass;
        y_next_ = y_ + dt_ * v_ - dt_ * dt_ / (2 * M) * force_;
        const double w_hat = 2 * w_ - w_prev_;
        step_force_ = 0.5 * (force_ + felt(y_next_ - w_hat));
        v_next_ = v_ - dt_ / M * step_force_;
        break;
      }
      case Excitation::Type::kPluck: {  // raised-cosine pulse, mean over the step
        const auto pulse = [&](double tt) {
          return tt < e.pulse_duration
                     ? e.pulse_force * 0.5 * (1 - std::cos(2 * std::numbers::pi * tt / e.pulse_duration))
                     : 0.0;
        };
        step_force_ = 0.5 * (pulse(t) + pulse(t + dt_));
        break;
      }
      case Excitation::Type::kForceFile:
        step_force_ = 0.5 * (series_.at(t) + series_.at(t + dt_));
        break;
    }
    integrator_.set_load_vector(s_.force_load, step_force_ * e.direction);
  }
  if (s_.viscosity_load >= 0) {
    // 2 b2 M_a ∂²v/∂x² at the interior nodes, transverse components (file comment).
    const std::vector<Se3>& g = integrator.poses();
    const std::vector<Vector6>& xi = integrator.twists();
    const int n = s_.model.nodes();
    for (int a = 0; a < n; ++a) velocities_[a] = g[a].R * linear(xi[a]);
    const double dx = s_.length / s_.elements();
    const double c = 2 * s_.b2 / (dx * dx);
    const Discretisation& d = integrator.discretisation();
    for (int a = 1; a < n - 1; ++a) {
      Vector3 lap = velocities_[a + 1] - 2 * velocities_[a] + velocities_[a - 1];
      lap.x() = 0;  // the string axis is E₁
      viscous_[a - 1] = (c * d.node_length(a) * d.inertia()[3]) * lap;
    }
    integrator_.set_load_vectors(s_.viscosity_load, viscous_);
  }
}

// ---------------------------------------------------------------- AudioRecorder

AudioRecorder::AudioRecorder(const NonlinearString& string, const AudioOptions& audio)
    : s_(string), audio_(audio) {
  audio_.validate();
  const int N = s_.elements();
  using Quantity = AudioOptions::Quantity;
  if (audio_.quantity == Quantity::kBridgeForce || audio_.quantity == Quantity::kAxialBridgeForce) {
    channels_.resize(1);
  } else {
    for (double p : audio_.pickups) {
      const double x = p * N;
      const int a = std::clamp(static_cast<int>(std::floor(x)), 0, N - 1);
      node_.push_back(a);
      frac_.push_back(x - a);
    }
    channels_.resize(audio_.pickups.size());
  }
  sum_.assign(channels_.size(), 0.0);
}

double AudioRecorder::value(const Integrator& integrator, int c) const {
  const std::vector<Se3>& g = integrator.poses();
  const Vector3& d = audio_.direction;
  switch (audio_.quantity) {
    case AudioOptions::Quantity::kDisplacement: {
      const int a = node_[c];
      return (1 - frac_[c]) * s_.displacement(g, a, d) + frac_[c] * s_.displacement(g, a + 1, d);
    }
    case AudioOptions::Quantity::kVelocity: {
      const int a = node_[c];
      const std::vector<Vector6>& xi = integrator.twists();
      const double va = (g[a].R * linear(xi[a])).dot(d);
      const double vb = (g[a + 1].R * linear(xi[a + 1])).dot(d);
      return (1 - frac_[c]) * va + frac_[c] * vb;
    }
    case AudioOptions::Quantity::kBridgeForce:
    case AudioOptions::Quantity::kAxialBridgeForce: {
      const Discretisation& disc = integrator.discretisation();
      const int e = disc.elements() - 1;
      const bool axial = audio_.quantity == AudioOptions::Quantity::kAxialBridgeForce;
      return with_retraction(disc.map(), [&](auto m) {
        using Map = decltype(m);
        if (!axial) return -d.dot(disc.stress_force<Map, double>(e, g[e], g[e + 1]));
        // Along E₁, from the equilibrium's value (R = I, r = equilibrium).
        const Se3 ga(Matrix3::Identity(), s_.equilibrium[e]),
            gb(Matrix3::Identity(), s_.equilibrium[e + 1]);
        return -(disc.stress_force<Map, double>(e, g[e], g[e + 1]) -
                 disc.stress_force<Map, double>(e, ga, gb)).x();
      });
    }
  }
  return 0;
}

void AudioRecorder::begin(const Integrator&, long planned_steps) {
  const long samples = planned_steps / audio_.oversampling;
  for (auto& ch : channels_) {
    ch.clear();
    ch.reserve(static_cast<std::size_t>(samples));
  }
  std::fill(sum_.begin(), sum_.end(), 0.0);
  count_ = 0;
}

void AudioRecorder::observe(const Integrator& integrator) {
  for (std::size_t c = 0; c < channels_.size(); ++c) sum_[c] += value(integrator, static_cast<int>(c));
  if (++count_ == audio_.oversampling) {
    for (std::size_t c = 0; c < channels_.size(); ++c) {
      channels_[c].push_back(sum_[c] / audio_.oversampling);
      sum_[c] = 0;
    }
    count_ = 0;
  }
}

void StringDriver::save_state(detail::ByteWriter& out) const {
  for (double x : {y_, v_, w_, w_prev_, force_, step_force_, y_next_, v_next_, impulse_,
                   felt_impulse_, max_force_, work_, first_contact_, last_contact_})
    out.put(x);
  out.put(velocities_);
  out.put(viscous_);
}

void StringDriver::load_state(detail::ByteReader& in) {
  for (double* x : {&y_, &v_, &w_, &w_prev_, &force_, &step_force_, &y_next_, &v_next_, &impulse_,
                    &felt_impulse_, &max_force_, &work_, &first_contact_, &last_contact_})
    in.get(x);
  in.get(&velocities_);
  in.get(&viscous_);
}

void AudioRecorder::save_state(detail::ByteWriter& out) const {
  // The capacity begin() reserved (the run's samples): a resumed recorder
  // reserves it too and does not allocate while stepping.
  out.put(static_cast<std::uint64_t>(channels_.empty() ? 0 : channels_.front().capacity()));
  out.put(channels_);
  out.put(sum_);
  out.put(static_cast<std::int64_t>(count_));
}

void AudioRecorder::load_state(detail::ByteReader& in) {
  std::uint64_t capacity = 0;
  in.get(&capacity);
  if (capacity > (std::uint64_t(1) << 32)) throw std::runtime_error("checkpoint: implausible sample count");
  in.get(&channels_);
  for (auto& ch : channels_) ch.reserve(std::max<std::size_t>(capacity, ch.size()));
  in.get(&sum_);
  std::int64_t count = 0;
  in.get(&count);
  count_ = static_cast<int>(count);
}

void AudioRecorder::stream_to(const std::string& path) {
  stream_ = std::make_unique<WavStream>(path, static_cast<int>(channels_.size()), audio_.sample_rate);
  stream_scale_ = 0;
}

void AudioRecorder::flush() {
  if (!stream_) return;
  if (stream_scale_ == 0) {
    // wav_scale of the samples so far, once there is a signal (the stream is
    // float: it cannot clip).
    if (audio_.normalize && !(peak_of(channels_) > 0)) return;  // silence so far
    AudioOptions as_float = audio_;
    as_float.format = AudioOptions::SampleFormat::kFloat;
    try {
      stream_scale_ = wav_scale(channels_, as_float);
    } catch (const std::runtime_error&) {
      return;  // a sample that is not finite: the run stops on it elsewhere
    }
  }
  try {
    stream_->append(channels_, stream_scale_);
  } catch (const std::runtime_error& e) {
    throw RunStop(RunStop::Cause::kOutput, e.what());
  }
}

void AudioRecorder::end(const Integrator&, const RunResult&) {
  try {
    flush();
  } catch (const RunStop&) {
    // the caller's final write reports the file
  }
}

double AudioRecorder::write(const std::string& path) const {
  const double scale = wav_scale(channels_, audio_);
  write_wav(path, channels_, audio_.sample_rate, audio_.format, scale);
  return scale;
}

}  // namespace liebeam
