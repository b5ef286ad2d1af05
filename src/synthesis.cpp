#include "liebeam/synthesis.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>
#include <tuple>
#include <numbers>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

#include "liebeam/autodiff.hpp"  // Jet6x6
#include "liebeam/discretisation.hpp"
#include "liebeam/modes.hpp"
#include "liebeam/second_order.hpp"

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

/// The axial pin force F_ax(q) = −E₁·R_{N−1} n_{N−1} of (3a) about the poses
/// (ga, gb) of the last element, in the eq. 20 coordinates (q_a, q_b) of its
/// nodes: gradient and Hessian (nested Jets; inner = x, outer = y; one pass
/// per pair of nodes).
template <typename Map>
void axial_force_expansion(const Discretisation& d, const Se3& ga, const Se3& gb,
                           Eigen::Matrix<double, 12, 1>* gradient,
                           Eigen::Matrix<double, 12, 12>* hessian) {
  const int e = d.elements() - 1;
  // (x node, y node): (a, a), (a, b), (b, b).
  const int passes[3][2] = {{0, 0}, {0, 1}, {1, 1}};
  for (const auto& p : passes) {
    const Vector6T<Jet6x6> qa = seed_jet6x6(p[0] == 0, p[1] == 0), qb = seed_jet6x6(p[0] == 1, p[1] == 1);
    const Jet6x6 F = -d.stress_force<Map, Jet6x6>(e, displaced_pose(ga, qa), displaced_pose(gb, qb)).x();
    const int ox = 6 * p[0], oy = 6 * p[1];
    for (int i = 0; i < 6; ++i) {
      if (p[0] == p[1]) (*gradient)[ox + i] = F.a.v[i];
      for (int k = 0; k < 6; ++k) {
        (*hessian)(oy + k, ox + i) = F.v[k].v[i];
        (*hessian)(ox + i, oy + k) = F.v[k].v[i];
      }
    }
  }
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

/// s_k −= Σ_i c_i z_{x+i} z_{y+i} for each run (ModalSynthesizer's C terms),
/// eight independent partial sums. On x86-64 also compiled for AVX2 and chosen
/// at load time (GCC function multiversioning); the clone forms the same
/// products and sums in the same order (AVX2 without FMA: no contraction).
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__)
__attribute__((target_clones("avx2", "default")))
#endif
void accumulate_runs(const int* k, const int* x, const int* y, const int* length, const long* offset,
                     size_t runs, const double* coefficients, const double* z, double* s) {
  for (size_t r = 0; r < runs; ++r) {
    const double* c = coefficients + offset[r];
    const double* a = z + x[r];
    const double* b = z + y[r];
    const int L = length[r];
    double p[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    int i = 0;
    for (; i + 7 < L; i += 8)
      for (int j = 0; j < 8; ++j) p[j] += c[i + j] * a[i + j] * b[i + j];
    for (; i < L; ++i) p[0] += c[i] * a[i] * b[i];
    s[k[r]] -= ((p[0] + p[4]) + (p[1] + p[5])) + ((p[2] + p[6]) + (p[3] + p[7]));
  }
}

/// The order-2 modes reached from the basis' modes and the terms C, D, E of
/// (4) (synthesis.hpp): every axial and torsional mode is a candidate; the
/// coefficients are projections of N₂ and G₂ onto the candidates, computed on
/// the dofs where a candidate is not zero; the modes with a term are kept.
void add_second_order_modes(const SecondOrderModel& model2, const ModesResult& modes,
                            const ModalBasis& b, SecondOrderModes* out) {
  const Linearisation& lin = model2.linear();
  const int M = b.size();
  std::vector<int> candidate;
  for (int i = 0; i < static_cast<int>(modes.modes.size()); ++i)
    if (modes.modes[i].kind == ModeKind::kAxial || modes.modes[i].kind == ModeKind::kTorsional)
      candidate.push_back(i);
  const int K = static_cast<int>(candidate.size());
  out->candidates = K;
  out->pairs = M * (M + 1) / 2;
  out->pickup.assign(b.pickup.size(), {});
  if (K == 0) return;
  std::vector<Eigen::VectorXd> phi;
  for (int i = 0; i < M; ++i) phi.push_back(dof_vector(modes.modes[b.mode[i]].shape, lin));
  Eigen::MatrixXd targets(model2.dofs(), K);
  for (int k = 0; k < K; ++k) targets.col(k) = dof_vector(modes.modes[candidate[k]].shape, lin);
  // The dofs where some candidate is not zero (above its round-off).
  const double scale = targets.cwiseAbs().maxCoeff();
  std::vector<char> rows(model2.dofs(), 0);
  std::vector<int> support, rotation_support;
  for (int i = 0; i < model2.dofs(); ++i)
    if (targets.row(i).cwiseAbs().maxCoeff() > 1e-12 * scale) {
      rows[i] = 1;
      support.push_back(i);
      if (lin.dof_component[i] < 3) rotation_support.push_back(i);
    }
  // φ_kᵀ f on the dofs `on`: column j of the compact matrix is dof on[j]'s row.
  auto compact = [&](const std::vector<int>& on) {
    Eigen::MatrixXd t(K, static_cast<Eigen::Index>(on.size()));
    for (size_t j = 0; j < on.size(); ++j) t.col(static_cast<Eigen::Index>(j)) = targets.row(on[j]).transpose();
    return t;
  };
  const Eigen::MatrixXd on_support = compact(support), on_rotations = compact(rotation_support);
  auto project = [](const Eigen::MatrixXd& t, const std::vector<int>& on,
                    const Eigen::VectorXd& f) -> Eigen::VectorXd {
    Eigen::VectorXd g(static_cast<Eigen::Index>(on.size()));
    for (size_t j = 0; j < on.size(); ++j) g[static_cast<Eigen::Index>(j)] = f[on[j]];
    return t * g;
  };
  // C: one column per pair (m ≤ n), doubled for m < n (the sum runs over both orders).
  std::vector<std::pair<int, int>> pairs;
  Eigen::MatrixXd C(K, out->pairs);
  for (int m = 0; m < M; ++m)
    for (int n = m; n < M; ++n) {
      C.col(static_cast<Eigen::Index>(pairs.size())) =
          (m == n ? 1.0 : 2.0) * project(on_support, support, model2.potential_force(phi[m], phi[n], rows));
      pairs.emplace_back(m, n);
    }
  const double largest = C.cwiseAbs().maxCoeff();
  const double floor = 1e-9 * largest;
  std::vector<QuadraticTerm> stiffness, gyroscopic, inertial;
  for (int p = 0; p < out->pairs; ++p)
    for (int k = 0; k < K; ++k)
      if (std::abs(C(k, p)) > floor) stiffness.push_back({k, pairs[p].first, pairs[p].second, C(k, p)});
  // D (the symmetric form of G₂'s velocity part) and E (G₂'s ψ, ψ̈ part):
  // rotation rows only.
  if (!rotation_support.empty()) {
    const Eigen::VectorXd zero = Eigen::VectorXd::Zero(model2.dofs());
    std::vector<Eigen::VectorXd> gv;
    for (int m = 0; m < M; ++m) gv.push_back(model2.inertial_force(zero, phi[m], zero));
    for (int p = 0; p < out->pairs; ++p) {
      const auto [m, n] = pairs[p];
      const Eigen::VectorXd f = m == n ? gv[m]
                                       : Eigen::VectorXd(model2.inertial_force(zero, phi[m] + phi[n], zero) -
                                                         gv[m] - gv[n]);
      const Eigen::VectorXd c = project(on_rotations, rotation_support, f);
      const double w = b.omega[m] * b.omega[n];
      for (int k = 0; k < K; ++k)
        if (std::abs(c[k]) * w > floor) gyroscopic.push_back({k, m, n, c[k]});
    }
    for (int m = 0; m < M; ++m)
      for (int n = 0; n < M; ++n) {
        const Eigen::VectorXd c =
            project(on_rotations, rotation_support, model2.inertial_force(phi[m], zero, phi[n]));
        const double w = b.omega[n] * b.omega[n];
        for (int k = 0; k < K; ++k)
          if (std::abs(c[k]) * w > floor) inertial.push_back({k, m, n, c[k]});
      }
  }
  // Keep the candidates with a term, renumbered in ascending ω.
  std::vector<int> kept(K, -1);
  for (const auto* list : {&stiffness, &gyroscopic, &inertial})
    for (const QuadraticTerm& t : *list) kept[t.k] = 0;
  for (int k = 0; k < K; ++k)
    if (kept[k] == 0) {
      kept[k] = out->size();
      const Mode& mode = modes.modes[candidate[k]];
      out->omega.push_back(mode.omega);
      out->n.push_back(mode.n);
      out->kind.push_back(mode.kind);
      out->mode.push_back(candidate[k]);
    }
  auto renumber = [&](std::vector<QuadraticTerm> list, std::vector<QuadraticTerm>* to) {
    for (QuadraticTerm& t : list) t.k = kept[t.k];
    std::sort(list.begin(), list.end(), [](const QuadraticTerm& x, const QuadraticTerm& y) {
      return std::tie(x.k, x.m, x.n) < std::tie(y.k, y.m, y.n);
    });
    *to = std::move(list);
  };
  renumber(std::move(stiffness), &out->stiffness);
  renumber(std::move(gyroscopic), &out->gyroscopic);
  renumber(std::move(inertial), &out->inertial);
}

}  // namespace

void SynthOptions::validate() const {
  if (order != 1 && order != 2)
    invalid("synthesis: order = " + std::to_string(order) + " violates order ∈ {1, 2}");
}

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
  if (!axial_bridge.empty()) same(axial_bridge.size(), "axial_bridge");
  if (!initial_velocity.empty()) same(initial_velocity.size(), "initial_velocity");
  for (double v : initial_velocity)
    if (!std::isfinite(v)) invalid("modal basis: an initial velocity is not finite");
  if (!mode.empty()) same(mode.size(), "mode");
  if (order != 1 && order != 2)
    invalid("modal basis: order = " + std::to_string(order) + " violates order ∈ {1, 2}");
  const size_t k2 = second.omega.size();
  auto same2 = [&](size_t k, const char* name) {
    if (k != k2)
      invalid(std::string("modal basis: second.") + name + " has " + std::to_string(k) +
              " entries for " + std::to_string(k2) + " order-2 modes");
  };
  same2(second.sigma.size(), "sigma");
  same2(second.initial.size(), "initial");
  same2(second.bridge.size(), "bridge");
  same2(second.axial_bridge.size(), "axial_bridge");
  if (k2 > 0 || !second.pickup.empty()) {
    if (second.pickup.size() != pickup.size())
      invalid("modal basis: second.pickup has " + std::to_string(second.pickup.size()) +
              " pickups for " + std::to_string(pickup.size()));
    for (const auto& p : second.pickup) same2(p.size(), "pickup");
  }
  for (size_t k = 0; k < k2; ++k)
    if (!(second.omega[k] > 0 && std::isfinite(second.omega[k]) && second.sigma[k] >= 0 &&
          second.sigma[k] < second.omega[k]))
      invalid("modal basis: order-2 mode " + std::to_string(k) + " has omega = " +
              num(second.omega[k]) + ", sigma = " + num(second.sigma[k]) +
              " (needs 0 ≤ sigma < omega)");
  auto terms = [&](const std::vector<QuadraticTerm>& list, const char* name) {
    for (const QuadraticTerm& t : list)
      if (t.m < 0 || t.n < 0 || static_cast<size_t>(t.m) >= m || static_cast<size_t>(t.n) >= m ||
          t.k < 0 || static_cast<size_t>(t.k) >= k2 || !std::isfinite(t.c))
        invalid(std::string("modal basis: a term of second.") + name + " is out of range or not finite");
  };
  terms(second.stiffness, "stiffness");
  terms(second.gyroscopic, "gyroscopic");
  terms(second.inertial, "inertial");
  const auto& W = second.axial_bridge_hessian;
  const auto& S = second.axial_bridge_shapes;
  if (W.rows() != W.cols() || S.rows() != W.rows() || (S.rows() > 0 && S.cols() != static_cast<Eigen::Index>(m)))
    invalid("modal basis: second.axial_bridge_hessian is " + std::to_string(W.rows()) + "×" +
            std::to_string(W.cols()) + ", second.axial_bridge_shapes " + std::to_string(S.rows()) +
            "×" + std::to_string(S.cols()) + " (needs r×r and r×" + std::to_string(m) + ")");
  if (!W.allFinite() || !S.allFinite()) invalid("modal basis: the axial bridge form is not finite");
  if (order == 1 && (k2 > 0 || S.rows() > 0))
    invalid("modal basis: order 1 with order-2 modes or terms");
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
                       const AudioOptions& audio, RetractionKind map, const SynthOptions& synth) {
  const auto start = std::chrono::steady_clock::now();
  model.validate();
  excitation.validate();
  losses.validate();
  audio.validate();
  synth.validate();
  if (synth.order == 2 && losses.model == Losses::Model::kPhysical)
    invalid("synthesis: synth.order = 2 does not support losses.model = \"physical\" (its laws are "
            "for transverse waves; the order-2 modes are axial or torsional): use decay or t60");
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

  // Pin force derivatives (3) and (3a) of the last element.
  const Discretisation d(model, map);
  const int N = model.elements();
  Eigen::Matrix<double, 3, 12> H;
  Eigen::Matrix<double, 12, 1> axial_gradient;
  Eigen::Matrix<double, 12, 12> axial_hessian;
  with_retraction(map, [&](auto m) {
    using Map = decltype(m);
    H = pin_force_derivative<Map>(d, g[N - 1], g[N]);
    axial_force_expansion<Map>(d, g[N - 1], g[N], &axial_gradient, &axial_hessian);
  });
  auto last_element = [&](const Mode& m) {
    Eigen::Matrix<double, 12, 1> phi;
    phi << m.shape[N - 1], m.shape[N];
    return phi;
  };
  // β of (3a); exactly 0 below round-off of |∇F_ax| |φ| (the straight
  // string's transverse modes), so that an order-1 axial force is silent
  // rather than normalised round-off.
  auto axial_weight = [&](const Mode& m) {
    const Eigen::Matrix<double, 12, 1> phi = last_element(m);
    const double beta = axial_gradient.dot(phi);
    return std::abs(beta) <= 1e-9 * axial_gradient.norm() * phi.norm() ? 0.0 : beta;
  };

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
  for (int index = 0; index < static_cast<int>(modes.modes.size()); ++index) {
    const Mode& m = modes.modes[index];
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
    b.bridge.push_back(-dout.dot(H * last_element(m)));
    b.axial_bridge.push_back(axial_weight(m));
    b.mode.push_back(index);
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
  b.order = synth.order;
  if (synth.order == 2) {
    const auto start2 = std::chrono::steady_clock::now();
    const SecondOrderModel model2(model, map, g);
    SecondOrderModes& s = b.second;
    add_second_order_modes(model2, modes, b, &s);
    // Per-mode data of the reached modes.
    const double b1 = losses.model == Losses::Model::kNone ? 0.0 : decay_coefficients(losses, lp).first;
    for (int k = 0; k < s.size(); ++k) {
      const Mode& m = modes.modes[s.mode[k]];
      s.sigma.push_back(b1);
      for (size_t p = 0; p < at_pickup.size(); ++p) s.pickup[p].push_back(along(m, at_pickup[p], dout));
      s.bridge.push_back(-dout.dot(H * last_element(m)));
      s.axial_bridge.push_back(axial_weight(m));
    }
    // The quadratic part of (3a) on the last element's dofs that move.
    Eigen::Matrix<double, 12, Eigen::Dynamic> shapes(12, b.size());
    for (int i = 0; i < b.size(); ++i) shapes.col(i) = last_element(modes.modes[b.mode[i]]);
    const double largest = shapes.cwiseAbs().maxCoeff();
    std::vector<int> moving;
    for (int r = 0; r < 12; ++r)
      if (shapes.row(r).cwiseAbs().maxCoeff() > 1e-12 * largest) moving.push_back(r);
    const int r = static_cast<int>(moving.size());
    s.axial_bridge_shapes.resize(r, b.size());
    s.axial_bridge_hessian.resize(r, r);
    for (int i = 0; i < r; ++i) {
      s.axial_bridge_shapes.row(i) = shapes.row(moving[i]);
      for (int j = 0; j < r; ++j) s.axial_bridge_hessian(i, j) = 0.5 * axial_hessian(moving[i], moving[j]);
    }
    // A release starts from the order-2 static solution.
    s.initial.assign(s.size(), 0.0);
    if (release) {
      for (const QuadraticTerm& t : s.stiffness)
        s.initial[t.k] -= t.c * b.initial[t.m] * b.initial[t.n];
      for (int k = 0; k < s.size(); ++k) s.initial[k] /= s.omega[k] * s.omega[k];
    }
    s.setup_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start2).count();
  }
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
  // Order 2: the same exact update per reached mode (any ω: the update is
  // exact for a source linear over the step, whatever ωh), and the terms.
  const SecondOrderModes& s2 = basis_.second;
  const int k2 = s2.size();
  for (auto* a : {&b11_, &b12_, &b21_, &b22_, &h0q_, &h0v_, &h1q_, &h1v_}) a->resize(k2);
  for (int k = 0; k < k2; ++k) {
    const OscillatorStep s = OscillatorStep::make(s2.omega[k], s2.sigma[k], h_);
    b11_[k] = s.phi[0][0];
    b12_[k] = s.phi[0][1];
    b21_[k] = s.phi[1][0];
    b22_[k] = s.phi[1][1];
    h0q_[k] = s.gamma0[0];
    h0v_[k] = s.gamma0[1];
    h1q_[k] = s.gamma1[0];
    h1v_[k] = s.gamma1[1];
  }
  auto unpack = [](const std::vector<QuadraticTerm>& list, std::vector<int>* k, std::vector<int>* m,
                   std::vector<int>* n, std::vector<double>* c) {
    for (const QuadraticTerm& t : list) {
      k->push_back(t.k);
      m->push_back(t.m);
      n->push_back(t.n);
      c->push_back(t.c);
    }
  };
  unpack(s2.gyroscopic, &dk_, &dm_, &dn_, &dc_);
  unpack(s2.inertial, &ek_, &em_, &en_, &ec_);
  // Runs of C: from each unused term, extend along (m + 1, n + 1) or (m + 1, n − 1).
  std::map<std::tuple<int, int, int>, size_t> where;
  for (size_t t = 0; t < s2.stiffness.size(); ++t)
    where[{s2.stiffness[t].k, s2.stiffness[t].m, s2.stiffness[t].n}] = t;
  std::vector<char> used(s2.stiffness.size(), 0);
  for (size_t t = 0; t < s2.stiffness.size(); ++t) {
    if (used[t]) continue;
    const QuadraticTerm& first = s2.stiffness[t];
    auto next = [&](int i, int stride) -> long {
      const auto it = where.find({first.k, first.m + i, first.n + stride * i});
      return it == where.end() || used[it->second] ? -1 : static_cast<long>(it->second);
    };
    const int stride = next(1, 1) >= 0 ? 1 : -1;
    run_offset_.push_back(static_cast<long>(rc_.size()));
    int length = 0;
    for (long u = static_cast<long>(t); u >= 0; u = next(length, stride)) {
      used[static_cast<size_t>(u)] = 1;
      rc_.push_back(s2.stiffness[static_cast<size_t>(u)].c);
      ++length;
    }
    run_k_.push_back(first.k);
    run_x_.push_back(first.m);
    run_y_.push_back(stride > 0 ? first.n : m + (m - 1 - first.n));  // z_{M+M−1−j} = q_j
    run_length_.push_back(length);
  }
  axial_motion_.assign(static_cast<size_t>(s2.axial_bridge_shapes.rows()), 0.0);
  for (Eigen::Index i = 0; i < s2.axial_bridge_shapes.rows(); ++i)
    for (Eigen::Index n = 0; n < s2.axial_bridge_shapes.cols(); ++n)
      axial_shapes_.push_back(s2.axial_bridge_shapes(i, n));
  s_.assign(k2, 0.0);
  s_next_.assign(k2, 0.0);
  z_.assign(2 * static_cast<size_t>(m), 0.0);
  acc_.assign(m, 0.0);
  reset();
}

void ModalSynthesizer::reset() {
  q_ = basis_.initial;
  v_ = basis_.initial_velocity;
  v_.resize(q_.size(), 0.0);
  step_ = 0;
  y_ = 0;
  vh_ = excitation_.type == Excitation::Type::kStrike ? excitation_.hammer_velocity : 0;
  in_contact_ = excitation_.type == Excitation::Type::kStrike;
  contact_start_ = 0;
  last_delta_ = 0;
  contact_ = ContactReport{};
  if (in_contact_) contact_.contacts = 1;
  force_ = external_force(0);
  b_ = basis_.second.initial;
  bv_.assign(b_.size(), 0.0);
  if (!b_.empty()) second_order_source(s_.data());
}

void ModalSynthesizer::second_order_source(double* s) const {
  const int k2 = static_cast<int>(b_.size());
  std::fill(s, s + k2, 0.0);
  const double* q = q_.data();
  const double* v = v_.data();
  const int M = static_cast<int>(q_.size());
  double* z = z_.data();
  for (int j = 0; j < M; ++j) z[j] = z[2 * M - 1 - j] = q[j];
  accumulate_runs(run_k_.data(), run_x_.data(), run_y_.data(), run_length_.data(),
                  run_offset_.data(), run_k_.size(), rc_.data(), z, s);
  for (size_t t = 0; t < dc_.size(); ++t) s[dk_[t]] -= dc_[t] * v[dm_[t]] * v[dn_[t]];
  if (!ec_.empty()) {
    // ä_n = e_n F − ω_n² a_n − 2σ_n ȧ_n at the current state (acc_ is scratch).
    double* acc = acc_.data();
    for (size_t n = 0; n < q_.size(); ++n)
      acc[n] = basis_.excitation[n] * force_ - basis_.omega[n] * basis_.omega[n] * q[n] -
               2 * basis_.sigma[n] * v[n];
    for (size_t t = 0; t < ec_.size(); ++t) s[ek_[t]] -= ec_[t] * q[em_[t]] * acc[en_[t]];
  }
}

void ModalSynthesizer::step() {
  step_first_order();
  if (!b_.empty()) step_second_order();
}

void ModalSynthesizer::step_second_order() {
  second_order_source(s_next_.data());
  const int k2 = static_cast<int>(b_.size());
  double* b = b_.data();
  double* v = bv_.data();
  for (int k = 0; k < k2; ++k) {
    const double x = b[k], y = v[k];
    b[k] = b11_[k] * x + b12_[k] * y + h0q_[k] * s_[k] + h1q_[k] * s_next_[k];
    v[k] = b21_[k] * x + b22_[k] * y + h0v_[k] * s_[k] + h1v_[k] * s_next_[k];
  }
  std::swap(s_, s_next_);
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
  // s + Σ w_i x_i, in order (the order-2 weights are empty at order 1).
  auto add = [](const std::vector<double>& w, const std::vector<double>& x, double s) {
    for (size_t i = 0; i < w.size(); ++i) s += w[i] * x[i];
    return s;
  };
  const SecondOrderModes& s2 = basis_.second;
  switch (audio_.quantity) {
    case AudioOptions::Quantity::kDisplacement: {
      const double s = add(basis_.pickup[p], q_, 0);
      return b_.empty() ? s : add(s2.pickup[p], b_, s);
    }
    case AudioOptions::Quantity::kVelocity: {
      const double s = add(basis_.pickup[p], v_, 0);
      return b_.empty() ? s : add(s2.pickup[p], bv_, s);
    }
    case AudioOptions::Quantity::kBridgeForce:
      return add(s2.bridge, b_, add(basis_.bridge, q_, 0));
    case AudioOptions::Quantity::kAxialBridgeForce: {
      double s = add(basis_.axial_bridge, q_, 0);
      if (!axial_motion_.empty()) {
        // yᵀ W y, y = S a (S row-major in axial_shapes_).
        const int m = basis_.size(), r = static_cast<int>(axial_motion_.size());
        double* y = axial_motion_.data();
        for (int i = 0; i < r; ++i) {
          const double* row = axial_shapes_.data() + static_cast<size_t>(i) * m;
          double acc = 0;
          for (int n = 0; n < m; ++n) acc += row[n] * q_[n];
          y[i] = acc;
        }
        const auto& W = s2.axial_bridge_hessian;
        for (int i = 0; i < r; ++i)
          for (int j = 0; j < r; ++j) s += y[i] * W(i, j) * y[j];
      }
      return add(s2.axial_bridge, b_, s);
    }
  }
  return 0;
}

void ModalSynthesizer::step_first_order() {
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
  const int channels = audio_.channels();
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
