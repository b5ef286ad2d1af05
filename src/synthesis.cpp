#include "liebeam/synthesis.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "liebeam/autodiff.hpp"  // Jet6x6
#include "liebeam/discretisation.hpp"
#include "liebeam/modes.hpp"

namespace liebeam {
namespace {

[[noreturn]] void invalid(const std::string& what) { throw std::invalid_argument(what); }

std::string num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

/// (1/h) ∫₀ʰ τ g(τ) dτ, g(τ) = e^{−στ} sin(ω_d τ)/ω_d: 10-point Gauss–Legendre on
/// panels of ω·width ≤ 1 (the integrand's Taylor terms beyond degree 19 are
/// below (ω·width)^20/20! ≈ 4e-19 relative).
double first_moment_of_impulse_response(double omega, double sigma, double omega_d, double h) {
  static constexpr std::array<double, 5> x = {0.1488743389816312, 0.4333953941292472,
                                              0.6794095682990244, 0.8650633666889845,
                                              0.9739065285171717};
  static constexpr std::array<double, 5> w = {0.2955242247147529, 0.2692667193099963,
                                              0.2190863625159820, 0.1494513491505806,
                                              0.0666713443086881};
  const int panels = std::max(1, static_cast<int>(std::ceil(omega * h)));
  const double width = h / panels;
  double sum = 0;
  auto f = [&](double t) { return t * std::exp(-sigma * t) * std::sin(omega_d * t) / omega_d; };
  for (int k = 0; k < panels; ++k) {
    const double mid = (k + 0.5) * width, half = 0.5 * width;
    for (int i = 0; i < 5; ++i) sum += w[i] * half * (f(mid - half * x[i]) + f(mid + half * x[i]));
  }
  return sum / h;
}

/// ∂²V_e/∂r_b ∂ε of the last element e = (a, b): row i = spatial translation
/// component of the end node b (applied after the perturbation), columns
/// (ε_a, ε_b) (perturbations g → g τ(ε)). Nested Jets as in modes.cpp:
/// inner = the translation δ (components 0..2 of the inner Jet6), outer = ε.
template <typename Map>
Eigen::Matrix<double, 3, 12> pin_force_derivative(const Discretisation& d, const Se3& ga,
                                                  const Se3& gb) {
  const int e = d.elements() - 1;
  auto energy = [&](const Se3T<Jet6x6>& A, const Se3T<Jet6x6>& B) {
    return d.element_energy<Jet6x6>(e, d.element_strain<Map, Jet6x6>(e, A, B));
  };
  Vector6T<Jet6x6> outer;
  Vector3T<Jet6x6> delta;
  for (int i = 0; i < 6; ++i) {
    outer[i] = Jet6x6(0.0);
    outer[i].v[i].a = 1;
  }
  for (int i = 0; i < 3; ++i) {
    delta[i] = Jet6x6(0.0);
    delta[i].a.v[i] = 1;
  }
  const Se3T<Jet6x6> A0 = ga.cast<Jet6x6>(), B0 = gb.cast<Jet6x6>();
  auto translated = [&](const Se3T<Jet6x6>& g) { return Se3T<Jet6x6>(g.R, g.r + delta); };
  const Jet6x6 Va = energy(Se3T<Jet6x6>(A0 * Map::template tau<Jet6x6>(outer)), translated(B0));
  const Jet6x6 Vb = energy(A0, translated(Se3T<Jet6x6>(B0 * Map::template tau<Jet6x6>(outer))));
  Eigen::Matrix<double, 3, 12> H;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 6; ++k) {
      H(i, k) = Va.v[k].v[i];
      H(i, 6 + k) = Vb.v[k].v[i];
    }
  return H;
}

/// Element of the reference containing the fraction ξ of the length, and the
/// weight of its end node: x = (1 − w) X_e + w X_{e+1}.
std::pair<int, double> locate(const BeamModel& model, double xi) {
  const auto& poses = model.reference.poses;
  const double L0 = (poses.back().r - poses.front().r).norm();
  const double s = xi * L0;
  const int N = model.elements();
  for (int e = 0; e < N; ++e) {
    const double s0 = (poses[e].r - poses.front().r).norm(),
                 s1 = (poses[e + 1].r - poses.front().r).norm();
    if (s <= s1 || e == N - 1) return {e, std::clamp((s - s0) / (s1 - s0), 0.0, 1.0)};
  }
  return {N - 1, 1.0};
}

double along(const Mode& m, const std::pair<int, double>& at, const Vector3& d) {
  const auto [e, w] = at;
  const Vector3 u = (1 - w) * linear(m.shape[e]) + w * linear(m.shape[e + 1]);
  return d.dot(u);
}

}  // namespace

OscillatorStep OscillatorStep::make(double omega, double sigma, double h) {
  if (!(omega > 0 && std::isfinite(omega))) invalid("oscillator: omega = " + num(omega) + " violates > 0");
  if (!(sigma >= 0 && sigma < omega))
    invalid("oscillator: sigma = " + num(sigma) + " violates 0 ≤ sigma < omega = " + num(omega) +
            " (an underdamped mode)");
  if (!(h > 0 && std::isfinite(h))) invalid("oscillator: h = " + num(h) + " violates > 0");
  const double wd = std::sqrt((omega - sigma) * (omega + sigma));
  const double th = wd * h, c = std::cos(th), s = std::sin(th), e = std::exp(-sigma * h);
  const double sd = s / wd;
  OscillatorStep st;
  st.phi[0][0] = e * (c + sigma * sd);
  st.phi[0][1] = e * sd;
  st.phi[1][0] = -omega * omega * e * sd;
  st.phi[1][1] = e * (c - sigma * sd);
  // 1 − Φ₁₁ = (1 − e^{−σh}) + e^{−σh}(1 − cos θ) − e^{−σh} σ s/ω_d, each
  // term without cancellation (1 − cos θ = 2 sin²(θ/2)).
  const double sh = std::sin(0.5 * th);
  const double one_minus_phi11 = -std::expm1(-sigma * h) + e * 2 * sh * sh - e * sigma * sd;
  const double A0q = one_minus_phi11 / (omega * omega), A0v = st.phi[0][1];
  const double A1q = first_moment_of_impulse_response(omega, sigma, wd, h);
  const double A1v = A0v - A0q / h;  // (1/h)∫ τ g′ dτ = g(h) − (1/h)∫ g
  st.gamma0[0] = A1q;
  st.gamma0[1] = A1v;
  st.gamma1[0] = A0q - A1q;
  st.gamma1[1] = A0v - A1v;
  return st;
}

double ModalBasis::max_frequency_error() const {
  double e = 0;
  for (size_t i = 0; i < continuum_omega.size() && i < omega.size(); ++i)
    e = std::max(e, std::abs(omega[i] / continuum_omega[i] - 1));
  return e;
}

void ModalBasis::validate() const {
  const size_t m = omega.size();
  auto same = [&](size_t k, const char* name) {
    if (k != m)
      invalid(std::string("modal basis: ") + name + " has " + std::to_string(k) + " entries for " +
              std::to_string(m) + " modes");
  };
  same(sigma.size(), "sigma");
  same(n.size(), "n");
  same(plane.size(), "plane");
  same(excitation.size(), "excitation");
  same(bridge.size(), "bridge");
  same(initial.size(), "initial");
  if (m == 0) invalid("modal basis: no modes");
  if (pickup.empty()) invalid("modal basis: no pickups");
  for (const auto& p : pickup) same(p.size(), "pickup");
  if (!continuum_omega.empty()) same(continuum_omega.size(), "continuum_omega");
  for (size_t i = 0; i < m; ++i) {
    if (!(omega[i] > 0 && std::isfinite(omega[i])))
      invalid("modal basis: omega[" + std::to_string(i) + "] = " + num(omega[i]) + " violates > 0");
    if (!(sigma[i] >= 0 && sigma[i] < omega[i]))
      invalid("modal basis: sigma[" + std::to_string(i) + "] = " + num(sigma[i]) +
              " violates 0 ≤ sigma < omega (losses too large for an underdamped mode)");
    if (!std::isfinite(excitation[i]) || !std::isfinite(bridge[i]) || !std::isfinite(initial[i]))
      invalid("modal basis: a weight of mode " + std::to_string(i) + " is not finite");
  }
  if (!(length > 0)) invalid("modal basis: length = " + num(length) + " violates > 0");
}

ModalBasis modal_basis(const BeamModel& model, const StringSetup& string,
                       const Excitation& excitation, const Losses& losses,
                       const AudioOptions& audio, RetractionKind map) {
  const auto start = std::chrono::steady_clock::now();
  model.validate();
  excitation.validate();
  losses.validate();
  audio.validate();
  if (model.start != Support::kPinned || model.end != Support::kPinned)
    invalid("synthesis: the string must be pinned at both ends");
  if (!(string.length > 0 && string.stretch > 0 && string.tension > 0))
    invalid("synthesis: the string setup needs length, stretch and tension > 0");
  const double alpha = string.stretch;
  std::vector<Se3> g;  // paper eq. 19
  for (const Se3& G : model.reference.poses) g.emplace_back(G.R, (1 + alpha) * G.r);
  const ModesResult modes = compute_modes(model, map, g, 0);
  if (modes.unstable_modes > 0)
    throw std::runtime_error("synthesis: the string's equilibrium is unstable (" +
                             std::to_string(modes.unstable_modes) + " negative eigenvalues)");

  // Pin force derivative (3) of the last element.
  const Discretisation d(model, map);
  Eigen::Matrix<double, 3, 12> H;
  with_retraction(map, [&](auto m) {
    using Map = decltype(m);
    H = pin_force_derivative<Map>(d, g[model.elements() - 1], g[model.elements()]);
  });

  // Loss parameters of the stretched string (μ = ρA/(1+α); the diameter of
  // the solid circle with the section's ρJ₁/ρA = r²/2).
  const BeamProperties& P = model.properties;
  StringLossParameters lp;
  lp.tension = string.tension;
  lp.linear_density = P.inertia[3] / (1 + alpha);
  lp.diameter = 2 * std::sqrt(2 * P.inertia[0] / P.inertia[3]);

  const Vector3& de = excitation.direction;
  const Vector3& dout = audio.direction;
  const auto at_x0 = locate(model, excitation.position);
  std::vector<std::pair<int, double>> at_pickup;
  for (double p : audio.pickups) at_pickup.push_back(locate(model, p));
  const double nyquist = 0.5 * audio.sample_rate;

  const StringClosedForms continuum{P, alpha, string.reference_length};
  ModalBasis b;
  b.length = string.length;
  b.pickup.assign(audio.pickups.size(), {});
  double static_compliance = 0;  // Σ e²/ω² over the plane(s): d·u(x0) per unit force
  for (const Mode& m : modes.modes) {
    if (m.kind != ModeKind::kTransverse && m.kind != ModeKind::kShear) continue;
    const double dp = m.plane == 2 ? de.y() : de.z();
    if (std::abs(dp) <= 1e-12) continue;
    ++b.plane_modes;
    const double e = along(m, at_x0, de);
    if (m.kind == ModeKind::kTransverse) static_compliance += e * e / (m.omega * m.omega);
    if (m.frequency_hz >= nyquist) continue;
    ++b.available;
    if (audio.modes > 0 && b.size() >= audio.modes) continue;
    const double k = m.n * std::numbers::pi / string.length;
    lp.bending_stiffness = m.plane == 2 ? P.stiffness[2] : P.stiffness[1];
    b.omega.push_back(m.omega);
    b.sigma.push_back(decay_rate(losses, lp, m.omega, k));
    b.n.push_back(m.n);
    b.plane.push_back(m.plane);
    b.excitation.push_back(e);
    for (size_t p = 0; p < at_pickup.size(); ++p) b.pickup[p].push_back(along(m, at_pickup[p], dout));
    Eigen::Matrix<double, 12, 1> phi;
    phi << m.shape[model.elements() - 1], m.shape[model.elements()];
    b.bridge.push_back(-dout.dot(H * phi));
    b.initial.push_back(e / (m.omega * m.omega));  // scaled below
    b.continuum_omega.push_back(2 * std::numbers::pi * continuum.frequency_hz(m.kind, m.n, m.plane));
  }
  if (b.omega.empty())
    invalid("synthesis: no mode of the excited plane below the Nyquist frequency " + num(nyquist) +
            " Hz");
  const bool release =
      excitation.type == Excitation::Type::kPluck && excitation.pluck == Excitation::PluckShape::kRelease;
  const double P0 = release ? excitation.amplitude / static_compliance : 0;
  for (double& q : b.initial) q *= P0;
  b.validate();
  b.setup_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return b;
}

ModalSynthesizer::ModalSynthesizer(ModalBasis basis, Excitation excitation, AudioOptions audio)
    : basis_(std::move(basis)), excitation_(std::move(excitation)), audio_(std::move(audio)) {
  basis_.validate();
  excitation_.validate();
  audio_.validate();
  if (basis_.pickup.size() != audio_.pickups.size())
    invalid("synthesis: the basis has " + std::to_string(basis_.pickup.size()) +
            " pickup(s), audio.pickups " + std::to_string(audio_.pickups.size()));
  h_ = audio_.time_step();
  if (excitation_.type == Excitation::Type::kForceFile) series_ = read_force_file(excitation_.force_file);
  const int m = basis_.size();
  for (auto* a : {&a11_, &a12_, &a21_, &a22_, &g0q_, &g0v_, &g1q_, &g1v_}) a->resize(m);
  compliance_ = 0;
  for (int i = 0; i < m; ++i) {
    if (basis_.omega[i] * h_ >= std::numbers::pi)
      invalid("synthesis: mode " + std::to_string(i) + " (" + num(basis_.omega[i] / (2 * std::numbers::pi)) +
              " Hz) is above the internal Nyquist frequency");
    const OscillatorStep s = OscillatorStep::make(basis_.omega[i], basis_.sigma[i], h_);
    const double e = basis_.excitation[i];
    a11_[i] = s.phi[0][0];
    a12_[i] = s.phi[0][1];
    a21_[i] = s.phi[1][0];
    a22_[i] = s.phi[1][1];
    g0q_[i] = s.gamma0[0] * e;
    g0v_[i] = s.gamma0[1] * e;
    g1q_[i] = s.gamma1[0] * e;
    g1v_[i] = s.gamma1[1] * e;
    compliance_ += s.gamma1[0] * e * e;
  }
  reset();
}

void ModalSynthesizer::reset() {
  q_ = basis_.initial;
  v_.assign(q_.size(), 0.0);
  step_ = 0;
  y_ = 0;
  vh_ = excitation_.type == Excitation::Type::kStrike ? excitation_.hammer_velocity : 0;
  in_contact_ = excitation_.type == Excitation::Type::kStrike;
  contact_start_ = 0;
  last_delta_ = 0;
  contact_ = ContactReport{};
  if (in_contact_) contact_.contacts = 1;
  force_ = external_force(0);
}

double ModalSynthesizer::external_force(double t) const {
  switch (excitation_.type) {
    case Excitation::Type::kPluck:
      if (excitation_.pluck == Excitation::PluckShape::kPulse && t < excitation_.pulse_duration)
        return excitation_.pulse_force * 0.5 *
               (1 - std::cos(2 * std::numbers::pi * t / excitation_.pulse_duration));
      return 0;
    case Excitation::Type::kForceFile: return series_.at(t);
    case Excitation::Type::kStrike: return 0;
  }
  return 0;
}

double ModalSynthesizer::compression() const {
  double w = 0;
  for (size_t i = 0; i < q_.size(); ++i) w += basis_.excitation[i] * q_[i];
  return y_ - w;
}

double ModalSynthesizer::string_energy() const {
  double E = 0;
  for (size_t i = 0; i < q_.size(); ++i)
    E += 0.5 * (v_[i] * v_[i] + basis_.omega[i] * basis_.omega[i] * q_[i] * q_[i]);
  return E;
}

double ModalSynthesizer::hammer_energy() const {
  if (excitation_.type != Excitation::Type::kStrike) return 0;
  const double delta = std::max(0.0, compression()), p = excitation_.felt_exponent;
  return 0.5 * excitation_.hammer_mass * vh_ * vh_ +
         excitation_.felt_stiffness * std::pow(delta, p + 1) / (p + 1);
}

double ModalSynthesizer::output(int p) const {
  double s = 0;
  const int m = basis_.size();
  switch (audio_.quantity) {
    case AudioOptions::Quantity::kDisplacement: {
      const double* c = basis_.pickup[p].data();
      for (int i = 0; i < m; ++i) s += c[i] * q_[i];
      break;
    }
    case AudioOptions::Quantity::kVelocity: {
      const double* c = basis_.pickup[p].data();
      for (int i = 0; i < m; ++i) s += c[i] * v_[i];
      break;
    }
    case AudioOptions::Quantity::kBridgeForce:
      for (int i = 0; i < m; ++i) s += basis_.bridge[i] * q_[i];
      break;
  }
  return s;
}

void ModalSynthesizer::step() {
  const int m = basis_.size();
  const double F0 = force_;
  const double t1 = static_cast<double>(step_ + 1) * h_;
  double* q = q_.data();
  double* v = v_.data();
  if (excitation_.type != Excitation::Type::kStrike) {
    const double F1 = external_force(t1);
    if (F0 == 0 && F1 == 0) {  // free vibration
      for (int i = 0; i < m; ++i) {
        const double qi = q[i], vi = v[i];
        q[i] = a11_[i] * qi + a12_[i] * vi;
        v[i] = a21_[i] * qi + a22_[i] * vi;
      }
      force_ = 0;
      ++step_;
      return;
    }
    for (int i = 0; i < m; ++i) {
      const double qi = q[i], vi = v[i];
      q[i] = a11_[i] * qi + a12_[i] * vi + g0q_[i] * F0 + g1q_[i] * F1;
      v[i] = a21_[i] * qi + a22_[i] * vi + g0v_[i] * F0 + g1v_[i] * F1;
    }
    force_ = F1;
    ++step_;
    return;
  }
  // Strike: the update with F_{j+1} = 0, and w* = Σ e_n q_n* on the way.
  const double* e = basis_.excitation.data();
  double w_free = 0;
  if (F0 == 0) {  // free vibration (after the contact): the bare 2×2 update
    for (int i = 0; i < m; ++i) {
      const double qi = q[i], vi = v[i];
      q[i] = a11_[i] * qi + a12_[i] * vi;
      v[i] = a21_[i] * qi + a22_[i] * vi;
      w_free += e[i] * q[i];
    }
  } else {
    for (int i = 0; i < m; ++i) {
      const double qi = q[i], vi = v[i];
      q[i] = a11_[i] * qi + a12_[i] * vi + g0q_[i] * F0;
      v[i] = a21_[i] * qi + a22_[i] * vi + g0v_[i] * F0;
      w_free += e[i] * q[i];
    }
  }
  const double M = excitation_.hammer_mass, K = excitation_.felt_stiffness,
               p = excitation_.felt_exponent;
  const double y_free = y_ + h_ * vh_ - h_ * h_ * F0 / (3 * M);
  const double delta_free = y_free - w_free;
  double F1 = 0, delta = delta_free;
  if (delta_free > 0) {
    // K D u^p + u − δ* = 0 for u = δ_{j+1} ∈ (0, δ*): Newton from u = δ*,
    // monotone for an increasing convex function.
    const double D = compliance_ + h_ * h_ / (6 * M);
    double u = delta_free;
    int it = 0;
    for (; it < 60; ++it) {
      const double up = std::pow(u, p);
      const double r = K * D * up + u - delta_free;
      const double du = r / (K * D * p * up / u + 1);
      u -= du;
      if (!(u > 0)) u = 0.5 * (u + du);  // stay in (0, δ*]: halve toward the previous iterate
      if (std::abs(du) <= 1e-15 * u) break;
    }
    contact_.max_newton_iterations = std::max(contact_.max_newton_iterations, it + 1);
    delta = u;
    F1 = (delta_free - u) / D;
    for (int i = 0; i < m; ++i) {
      q[i] += g1q_[i] * F1;
      v[i] += g1v_[i] * F1;
    }
  }
  y_ = y_free - h_ * h_ * F1 / (6 * M);
  vh_ -= h_ * (F0 + F1) / (2 * M);
  contact_.impulse += 0.5 * h_ * (F0 + F1);
  // Contact intervals: δ crossing zero, interpolated linearly within the step.
  if (in_contact_ && F1 == 0) {
    in_contact_ = false;
    const double t0 = t1 - h_;
    const double tc = last_delta_ > 0 ? t0 + h_ * last_delta_ / (last_delta_ - delta) : t0;
    if (!contact_.ended) {
      contact_.ended = true;
      contact_.duration = tc - contact_start_;
      contact_.release_velocity = vh_;
    }
  } else if (!in_contact_ && F1 > 0) {
    in_contact_ = true;
    ++contact_.contacts;
    contact_start_ = t1 - h_ * delta / (delta - last_delta_);
  }
  contact_.max_force = std::max(contact_.max_force, F1);
  contact_.max_compression = std::max(contact_.max_compression, delta);
  if (!contact_.ended) contact_.release_velocity = vh_;
  last_delta_ = delta;
  force_ = F1;
  ++step_;
}

SynthesisResult ModalSynthesizer::run() {
  reset();
  SynthesisResult out;
  const long samples = audio_.samples();
  const int channels = audio_.quantity == AudioOptions::Quantity::kBridgeForce
                           ? 1
                           : static_cast<int>(audio_.pickups.size());
  out.channels.assign(static_cast<size_t>(channels), std::vector<double>(static_cast<size_t>(samples)));
  const auto start = std::chrono::steady_clock::now();
  for (long i = 0; i < samples; ++i) {
    for (int c = 0; c < channels; ++c) out.channels[c][static_cast<size_t>(i)] = output(c);
    if (i + 1 < samples)
      for (int k = 0; k < audio_.oversampling; ++k) step();
  }
  out.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.internal_steps = step_;
  if (excitation_.type == Excitation::Type::kStrike && !contact_.ended)
    contact_.duration = time() - contact_start_;  // still in contact at the end
  out.real_time_factor = out.wall_seconds > 0 ? audio_.duration / out.wall_seconds : 0;
  out.contact = contact_;
  return out;
}

}  // namespace liebeam
