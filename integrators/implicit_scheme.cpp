// Implicit average-strain Lie-group variational integrator: the discrete
// Euler–Poincaré equations (3.2)–(3.4) of implicit_scheme.hpp, all nodes
// solved together by the coupled-scheme solver (coupled_newton.hpp).

#include "integrators/implicit_scheme.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>

#include "integrators/driven_pin.hpp"
#include "integrators/load_work.hpp"
#include "integrators/explicit_scheme.hpp"

namespace liebeam {

namespace {

/// Which components of a node's ξ are unknown (and which rows of (3.2) kept).
Vector6 support_mask(Support s) {
  switch (s) {
    case Support::kClamped: return Vector6::Zero();
    case Support::kPinned: return (Vector6() << 1, 1, 1, 0, 0, 0).finished();
    case Support::kFree: break;
  }
  return Vector6::Ones();
}

}  // namespace

template <typename Map>
struct ImplicitScheme<Map>::ElementTerms {
  Vector6 sigma, magnitude;
  Matrix6 Da, Db;
};

template <typename Map>
Vector6 ImplicitScheme<Map>::driven_twist(int a, const Vector3& w) const {
  return detail::driven_pin_unknown<Map>(w, drive_d_[a], step_);
}

template <typename Map>
Vector6 ImplicitScheme<Map>::column_mask(int b) const {
  const Discretisation& d = discretisation();
  if (d.support(b) == Support::kPinned && d.model().motion(b)) return Vector6::Ones();
  return support_mask(d.support(b));
}

template <typename Map>
struct ImplicitScheme<Map>::Snapshot {
  std::vector<Se3> g;
  std::vector<Vector6> xi, p, strain_rate, load;
  std::vector<double> p_scale;
  double dissipated, support_work, potential, work, work_prev;
  bool first;
};

template <typename Map>
ImplicitScheme<Map>::ImplicitScheme(Discretisation disc, const InitialConditions& initial,
                                    IntegratorOptions options)
    : Integrator(std::move(disc), options) {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  step_ = options.dt;
  g_ = initial_poses(d.model(), initial.poses);
  xi_ = initial.twists(g_);
  if (static_cast<int>(xi_.size()) != n)
    throw std::invalid_argument("initial body_twists has " + std::to_string(xi_.size()) +
                                " entries for " + std::to_string(n) + " nodes");
  inv_sqrt_inertia_ = d.inertia().cwiseSqrt().cwiseInverse();
  p_.resize(n);
  p_scale_.resize(n);
  for (int a = 0; a < n; ++a) {
    const Vector6 mask = support_mask(d.support(a));
    xi_[a] = xi_[a].cwiseProduct(mask);  // supports hold their constrained components
    // Discrete Legendre transform of the initial velocity: p^0 = m_a 𝕁 ξ(0).
    p_[a] = d.node_length(a) * d.inertia().cwiseProduct(xi_[a]);
    p_scale_[a] = inv_sqrt_inertia_.cwiseProduct(p_[a]).norm();
  }
  g_next_ = g_;
  known_.assign(n, Vector6::Zero());
  known_scale_.assign(n, 0.0);
  node_rel_.assign(n, 0.0);  // clamped nodes have no rows: 0
  weight_.resize(n);
  free_.resize(n);
  for (int a = 0; a < n; ++a) {
    // The kinetic-energy row weights 𝕁^{−½}/m_a (weighting by the stopping
    // test's per-node scales instead made Ceres's normal equations
    // ill-conditioned on a stiff wire).
    weight_[a] = inv_sqrt_inertia_.cwiseProduct(support_mask(d.support(a))) / d.node_length(a);
    free_[a] = support_mask(d.support(a));  // a driven pin's tangent: its ω
  }
  h_.resize(N);
  ell_eta_.resize(N);
  A_.resize(N);
  B_.resize(N);
  stress_mid_.assign(N, Vector6::Zero());
  stress_mag_.assign(N, Vector6::Zero());
  strain_rate_.assign(N, Vector6::Zero());
  const Damping& damping = d.model().damping;
  viscous_ = damping.kelvin_voigt.cwiseProduct(d.stiffness());
  damped_ = damping.has_kelvin_voigt();
  mass_damping_ = damping.mass_proportional;
  update_strains();
  potential_ = d.stored_energy(g_);
  load_.assign(n, Vector6::Zero());
  load_next_.assign(n, Vector6::Zero());
  d.spatial_loads(0.0, load_);

  // Prescribed end motion: g(t) = EndMotion::pose(g(0), t).
  initial_pose_ = g_;
  drive_d_.assign(n, Vector3::Zero());
  drive_target_ = g_;

  unknown_ = unknown0_ = xi_;
  element_terms_.resize(N);
  solver_ = detail::make_coupled_solver(options.solver, *this);
}

template <typename Map>
ImplicitScheme<Map>::~ImplicitScheme() = default;

template <typename Map>
Vector6 ImplicitScheme<Map>::element_stress(int e, const Vector6& ell_eta_next,
                                            Vector6* magnitude) const {
  const Discretisation& d = discretisation();
  const double l = d.element_length(e);
  const Vector6 eta_bar = (0.5 / l) * (ell_eta_[e] + ell_eta_next);
  Vector6 sigma = d.stress(e, eta_bar);
  if (magnitude) *magnitude = stress_magnitude(e, eta_bar);
  if (damped_) {
    const double k = 1 / (l * step_);  // η̇ = (η^{j+1} − η^j)/Δt
    sigma += viscous_.cwiseProduct(k * (ell_eta_next - ell_eta_[e]));
    if (magnitude) *magnitude += viscous_.cwiseProduct(k * (ell_eta_next.cwiseAbs() + ell_eta_[e].cwiseAbs()));
  }
  return sigma;
}

template <typename Map>
Vector6 ImplicitScheme<Map>::stress_magnitude(int e, const Vector6& eta) const {
  const Discretisation& d = discretisation();
  return d.stiffness().cwiseProduct(eta.cwiseAbs() + d.reference_strain(e).cwiseAbs());
}

template <typename Map>
void ImplicitScheme<Map>::update_strains() {
  for (std::size_t e = 0; e < h_.size(); ++e) {
    h_[e] = g_[e].inverse() * g_[e + 1];
    ell_eta_[e] = Map::tau_inv(h_[e]);
    A_[e] = Map::dtau_inv(ell_eta_[e]).transpose();
    // dτ⁻¹_{−x}ᵀ = Ad_{τ(x)}ᵀ dτ⁻¹_xᵀ (identity (1)), τ(x) = h: the two nodes'
    // stress terms then cancel in the momentum map to round-off.
    B_[e] = h_[e].Ad().transpose() * A_[e];
  }
}

template <typename Map>
void ImplicitScheme<Map>::element_terms(int e, const Vector6& xa, const Vector6& xb, bool jac,
                                        ElementTerms* out) const {
  const double dt = step_;
  const Vector6 x = dt * xa, y = dt * xb;
  const Se3 H = Map::tau(Vector6(-x)) * h_[e] * Map::tau(y);
  const Vector6 le = Map::tau_inv(H);
  if (jac) {
    out->Da = -dt * Map::dtau_inv(le) * Map::dtau(Vector6(-x));
    out->Db = dt * Map::dtau_inv(Vector6(-le)) * Map::dtau(Vector6(-y));
  }
  out->sigma = element_stress(e, le, &out->magnitude);
}

template <typename Map>
Vector6 ImplicitScheme<Map>::node_residual(int a, const Vector6& known, double known_scale,
                                           const Vector6& xi_left, const Vector6& xi,
                                           const Vector6& xi_right, double* scale,
                                           std::array<Matrix6, 3>* jac, Vector6* reaction,
                                           const ElementTerms* left, const ElementTerms* right) const {
  const Discretisation& d = discretisation();
  const int N = d.elements();
  const double dt = step_;
  const double m = d.node_length(a);
  const Vector6 w = inv_sqrt_inertia_.cwiseProduct(support_mask(d.support(a)));
  auto norm = [&](const Vector6& v) { return w.cwiseProduct(v).norm(); };
  // Kinetic with mass-proportional damping (3.6): −(1 + cΔt/2) m_a dτ⁻¹_{Δtξ}ᵀ 𝕁 ξ.
  const double kin = 1 + 0.5 * mass_damping_ * dt;
  Matrix6 JK;
  const Vector6 fk =
      (kin * m) * ExplicitNodeEquation<Map>::momentum(xi, d.inertia(), dt, jac ? &JK : nullptr);
  Vector6 r = known - fk;
  // Round-off scale of each term: |M| |v| for a product M v (cross products of
  // large factors can be small), ℂ(|η̄| + |η0|) for a stress.
  double s = known_scale;
  if (scale)
    s += kin * m * norm(Vector6(Map::dtau_inv(Vector6(dt * xi)).transpose().cwiseAbs() *
                          d.inertia().cwiseProduct(xi).cwiseAbs()));
  if (jac) {
    (*jac)[0].setZero();
    (*jac)[1] = -(kin * m) * JK;
    (*jac)[2].setZero();
  }
  ElementTerms own;
  // ∂σ/∂(ℓη^{j+1}) = (ℂ/2 + τℂ/Δt)/ℓ.
  const Vector6 half_c = 0.5 * d.stiffness() + viscous_ / dt;
  if (a < N) {  // node a is the left node of element a: +(Δt/2) A_a λ̄_a
    const ElementTerms& t = right ? *right : (element_terms(a, xi, xi_right, jac, &own), own);
    r += (0.5 * dt) * (A_[a] * t.sigma);
    if (scale) s += 0.5 * dt * norm(Vector6(A_[a].cwiseAbs() * t.magnitude));
    if (jac) {
      const Matrix6 C = (0.5 * dt / d.element_length(a)) * A_[a] * half_c.asDiagonal();
      (*jac)[1] += C * t.Da;
      (*jac)[2] += C * t.Db;
    }
  }
  if (a > 0) {  // node a is the right node of element a−1: −(Δt/2) B_{a−1} λ̄_{a−1}
    const ElementTerms& t = left ? *left : (element_terms(a - 1, xi_left, xi, jac, &own), own);
    r -= (0.5 * dt) * (B_[a - 1] * t.sigma);
    if (scale) s += 0.5 * dt * norm(Vector6(B_[a - 1].cwiseAbs() * t.magnitude));
    if (jac) {
      const Matrix6 C = (0.5 * dt / d.element_length(a - 1)) * B_[a - 1] * half_c.asDiagonal();
      (*jac)[0] -= C * t.Da;
      (*jac)[1] -= C * t.Db;
    }
  }
  const Vector6 rows = support_mask(d.support(a));
  if (reaction) *reaction = r - r.cwiseProduct(rows);  // the dropped rows: −Δt × support wrench
  r = r.cwiseProduct(rows);
  if (jac) {
    for (int k = 0; k < 3; ++k) {
      const int b = a - 1 + k;
      const Vector6 cols = (b >= 0 && b <= N) ? column_mask(b) : Vector6::Zero();
      (*jac)[k] = rows.asDiagonal() * (*jac)[k] * cols.asDiagonal();
    }
  }
  if (scale) *scale = s;
  return r;
}

template <typename Map>
double ImplicitScheme<Map>::node_relative(const Vector6& r, double scale) const {
  const double num = inv_sqrt_inertia_.cwiseProduct(r).norm();
  const double den = std::max(scale, 1e-10 * max_known_scale_);
  const double rel = den > 0 ? num / den : (num == 0 ? 0.0 : std::numeric_limits<double>::infinity());
  return std::isfinite(rel) ? rel : std::numeric_limits<double>::infinity();  // also catches NaN
}

template <typename Map>
std::pair<double, int> ImplicitScheme<Map>::relative_residual() const {
  // A node whose terms are tiny next to the others' (nearly at rest, unstressed)
  // keeps a floor of 1e-10 of the largest known scale (node_relative), as the
  // generic path does.
  const Discretisation& d = discretisation();
  double worst_rel = 0;
  int worst = -1;
  for (int a = 0; a < d.nodes(); ++a) {
    if (d.support(a) == Support::kClamped) continue;
    if (!(node_rel_[a] <= worst_rel)) {
      worst_rel = node_rel_[a];
      worst = a;
    }
  }
  return {worst_rel, worst};
}

template <typename Map>
void ImplicitScheme<Map>::set_point(std::span<const Vector6> u) {
  const Discretisation& d = discretisation();
  for (int a = 0; a < d.nodes(); ++a) {
    if (d.support(a) == Support::kClamped)
      unknown_[a] = unknown0_[a];
    else if (d.support(a) == Support::kPinned && d.model().motion(a))
      unknown_[a] = driven_twist(a, Vector3(angular(unknown0_[a]) + angular(u[a])));
    else
      unknown_[a] = unknown0_[a] + u[a].cwiseProduct(free_[a]);
  }
}

template <typename Map>
void ImplicitScheme<Map>::tangent_blocks(int a, std::array<Matrix6, 3>* jac) const {
  const Discretisation& d = discretisation();
  const int N = d.elements();
  for (int k = 0; k < 3; ++k) {
    const int b = a - 1 + k;
    if (b < 0 || b > N) continue;
    if (d.support(b) == Support::kPinned && d.model().motion(b)) {
      // ξ_b = (ω, v(ω)), v = translation_inverse(Δtω, d)/Δt: ∂v/∂ω at Δtω.
      (*jac)[k] = detail::driven_pin_columns(
          (*jac)[k], detail::translation_inverse_jacobian<Map>(
                         Vector3(step_ * angular(unknown_[b])), drive_d_[b]));
    }
  }
}

template <typename Map>
bool ImplicitScheme<Map>::evaluate(std::span<Vector6> r, detail::BlockTridiagonal* J) {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  for (int e = 0; e < N; ++e)
    element_terms(e, unknown_[e], unknown_[e + 1], J != nullptr, &element_terms_[e]);
  bool finite = true;
  for (int a = 0; a < n; ++a) {
    double scale = 0;
    std::array<Matrix6, 3> jac;
    r[a] = node_residual(a, known_[a], known_scale_[a], a > 0 ? unknown_[a - 1] : zero_, unknown_[a],
                         a < N ? unknown_[a + 1] : zero_, &scale, J ? &jac : nullptr, nullptr,
                         a > 0 ? &element_terms_[a - 1] : nullptr,
                         a < N ? &element_terms_[a] : nullptr);
    node_rel_[a] = node_relative(r[a], scale);
    finite = finite && r[a].allFinite();
    if (J) {
      tangent_blocks(a, &jac);
      J->lower[a] = jac[0];
      J->diag[a] = jac[1];
      J->upper[a] = jac[2];
      finite = finite && jac[0].allFinite() && jac[1].allFinite() && jac[2].allFinite();
    }
  }
  return finite;
}

template <typename Map>
bool ImplicitScheme<Map>::noise_test() const {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  constexpr double eps = std::numeric_limits<double>::epsilon();
  constexpr double kNoiseFactor = 4;
  double max_scale = 0;
  for (int a = 0; a < n; ++a) max_scale = std::max(max_scale, known_scale_[a]);
  bool ok = true;
  for (int a = 0; a < n; ++a) {
    double s = 0;
    std::array<Matrix6, 3> J;
    const Vector6 r = node_residual(a, known_[a], known_scale_[a], a > 0 ? unknown_[a - 1] : zero_,
                                    unknown_[a], a < N ? unknown_[a + 1] : zero_, &s, &J);
    if (d.support(a) != Support::kClamped) {
      // ν_a: the change of R_a when every unknown moves by one ulp.
      Vector6 change = Vector6::Zero();
      for (int k = 0; k < 3; ++k) {
        const int b = a - 1 + k;
        if (b < 0 || b > N) continue;
        const Vector6 ulp = eps * (unknown_[b].cwiseAbs().array() + unknown_[b].norm()).matrix();
        change += J[k].cwiseAbs() * ulp;
      }
      const double noise = inv_sqrt_inertia_.cwiseProduct(change).norm();
      const double bound =
          options().tolerance * std::max(s, 1e-10 * max_scale) + kNoiseFactor * noise;
      if (!(inv_sqrt_inertia_.cwiseProduct(r).norm() <= bound)) ok = false;
    }
    if (!ok) return false;
  }
  return ok;
}

template <typename Map>
Eigen::VectorXd ImplicitScheme<Map>::residual_and_jacobian(std::span<const Vector6> xi,
                                                           Eigen::MatrixXd* jacobian) const {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  if (static_cast<int>(xi.size()) != n)
    throw std::invalid_argument("residual_and_jacobian: xi size = " + std::to_string(xi.size()) +
                                " violates size = " + std::to_string(n));
  Eigen::VectorXd r = Eigen::VectorXd::Zero(6 * n);
  if (jacobian) jacobian->setZero(6 * n, 6 * n);
  const Vector6 zero = Vector6::Zero();
  for (int a = 0; a < n; ++a) {
    // As in a step: known = p^j + Δt f(g^j, t_j).
    const Vector6 known = p_[a] + options().dt * Discretisation::to_body(g_[a], load_[a]);
    std::array<Matrix6, 3> J;
    r.segment<6>(6 * a) = node_residual(a, known, 0.0, a > 0 ? xi[a - 1] : zero, xi[a],
                                        a < N ? xi[a + 1] : zero, nullptr, jacobian ? &J : nullptr);
    if (jacobian)
      for (int k = 0; k < 3; ++k) {
        const int b = a - 1 + k;
        if (b >= 0 && b <= N) jacobian->block<6, 6>(6 * a, 6 * b) = J[k];
      }
  }
  return r;
}

template <typename Map>
StepStatus ImplicitScheme<Map>::do_step(double h) {
  const Discretisation& d = discretisation();
  if (h != step_) solver_->invalidate();  // the Jacobian depends on Δt
  step_ = h;
  const double dt = h;
  const double t = time();
  const int n = d.nodes(), N = d.elements();
  // (3.2): known part p^j + Δt f^j (load_ holds the spatial load at t_j).
  for (int a = 0; a < n; ++a) {
    const Vector6 f = dt * Discretisation::to_body(g_[a], load_[a]);
    known_[a] = p_[a] + f;
    known_scale_[a] =
        p_scale_[a] +
        inv_sqrt_inertia_.cwiseProduct(support_mask(d.support(a))).cwiseProduct(f).norm();
    unknown0_[a] = xi_[a];  // initial guess: the previous step's twist
    if (const EndMotion* motion = d.model().motion(a)) {
      drive_target_[a] = motion->pose(initial_pose_[a], t + dt);
      if (d.support(a) == Support::kClamped) {  // the whole ξ is known
        unknown0_[a] = Map::tau_inv(Se3(g_[a].inverse() * drive_target_[a])) / dt;
      } else {  // pinned: ξ = (ω, v(ω))
        drive_d_[a] = g_[a].R.transpose() * (drive_target_[a].r - g_[a].r);
        unknown0_[a] = driven_twist(a, Vector3(angular(xi_[a])));
      }
    }
  }
  max_known_scale_ = *std::max_element(known_scale_.begin(), known_scale_.end());
  // Go on below the tolerance while Newton still gains: the momentum map
  // then drifts by round-off only (header, stopping test).
  StepStatus status =
      detail::solve_time_step(*solver_, *this, options(), 0.01, 0, "implicit", t, dt);
  if (!status.converged) return status;  // state unchanged

  // Commit: g^{j+1} = g^j τ(Δt ξ^j); kinetic part of p^{j+1} (3.3), formed as
  // Ad_{τ(x)}ᵀ dτ⁻¹_xᵀ(m𝕁ξ) = dτ⁻¹_{−x}ᵀ(m𝕁ξ) (identity (1); the momentum map
  // then closes to one rounding, as in the explicit scheme).
  // Work of the prescribed supports over [t_j − Δt/2, t_j + Δt/2]: their wrench
  // (−R_a's dropped rows / Δt) times ½(ξ^{j−1} + ξ^j) (first step: ξ^0 over Δt/2).
  for (int a = 0; a < n; ++a) {
    if (!d.model().motion(a)) continue;
    Vector6 reaction;
    node_residual(a, known_[a], known_scale_[a], a > 0 ? unknown_[a - 1] : zero_, unknown_[a],
                  a < N ? unknown_[a + 1] : zero_, nullptr, nullptr, &reaction);
    const Vector6 mean = first_ ? Vector6(0.5 * unknown_[a]) : Vector6(0.5 * (xi_[a] + unknown_[a]));
    support_work_ -= reaction.dot(mean);
  }
  for (int a = 0; a < n; ++a) {
    const Vector6 x = dt * unknown_[a];
    const Se3 step = Map::tau(x);
    g_next_[a] = g_[a] * step;
    // Driven ends land on their targets exactly (not to one rounding of τ).
    if (d.model().motion(a)) {
      if (d.support(a) == Support::kClamped) g_next_[a] = drive_target_[a];
      else g_next_[a].r = drive_target_[a].r;
    }
    const Vector6 mu = d.node_length(a) * d.inertia().cwiseProduct(unknown_[a]);
    const double kin = 1 - 0.5 * mass_damping_ * dt;  // (3.6)
    p_[a] = kin * coadjoint<double>(step, Map::dtau_inv_transpose_times(x, mu));
    p_scale_[a] = std::abs(kin) * inv_sqrt_inertia_.cwiseProduct(support_mask(d.support(a)))
                      .cwiseProduct(Map::dtau_inv(Vector6(-x)).transpose().cwiseAbs() * mu.cwiseAbs())
                      .norm();
  }
  // σ^{j+½} from the relative poses of the solve, V(η̄^{j+½}) for (3.5), and
  // the dissipation (3.7).
  double V = 0, D = 0;
  const bool first = first_;
  for (int e = 0; e < N; ++e) {
    const double l = d.element_length(e);
    const Se3 H = Map::tau(Vector6(-dt * unknown_[e])) * h_[e] * Map::tau(Vector6(dt * unknown_[e + 1]));
    const Vector6 le = Map::tau_inv(H);
    stress_mid_[e] = element_stress(e, le, &stress_mag_[e]);
    V += d.element_energy(e, Vector6((0.5 / l) * (ell_eta_[e] + le)));
    if (damped_) {
      const Vector6 rate = (le - ell_eta_[e]) / (l * dt);
      if (first) {
        D += 0.5 * dt * l * rate.dot(viscous_.cwiseProduct(rate));
      } else {
        const Vector6 sum = rate + strain_rate_[e];
        D += 0.25 * dt * l * sum.dot(viscous_.cwiseProduct(sum));
      }
      strain_rate_[e] = rate;
    }
  }
  if (mass_damping_ > 0) {
    for (int a = 0; a < n; ++a) {
      const Vector6 sum = first ? Vector6(std::sqrt(2.0) * unknown_[a]) : Vector6(unknown_[a] + xi_[a]);
      D += 0.25 * mass_damping_ * dt * d.node_length(a) * sum.dot(d.inertia().cwiseProduct(sum));
    }
  }
  dissipated_ += D;
  // External work, trapezoidal in the load along the discrete path.
  work_prev_ = work_;
  work_ += detail::trapezoidal_load_work(d, t + dt, g_, g_next_, &load_, &load_next_);
  std::swap(g_, g_next_);
  for (int a = 0; a < n; ++a) xi_[a] = unknown_[a];
  potential_ = V;
  // Strains at j+1 (A, B for p^{j+1} and the next step), then the stress part of p^{j+1}.
  update_strains();
  for (int a = 0; a < n; ++a) {
    const Vector6 w = inv_sqrt_inertia_.cwiseProduct(support_mask(d.support(a)));
    double s = p_scale_[a];
    if (a < N) {
      p_[a] += (0.5 * dt) * (A_[a] * stress_mid_[a]);
      s += 0.5 * dt * w.cwiseProduct(A_[a].cwiseAbs() * stress_mag_[a]).norm();
    }
    if (a > 0) {
      p_[a] -= (0.5 * dt) * (B_[a - 1] * stress_mid_[a - 1]);
      s += 0.5 * dt * w.cwiseProduct(B_[a - 1].cwiseAbs() * stress_mag_[a - 1]).norm();
    }
    // Drop the reaction rows at fixed supports; a driven support keeps all of p
    // (its dropped rows of (3.2) give the support's wrench for its work).
    if (!d.model().motion(a)) p_[a] = p_[a].cwiseProduct(support_mask(d.support(a)));
    p_scale_[a] = s;
  }
  first_ = false;
  return status;
}

template <typename Map>
void ImplicitScheme<Map>::save_state() {
  if (!snapshot_) snapshot_ = std::make_unique<Snapshot>();
  Snapshot& s = *snapshot_;
  s.g = g_;
  s.xi = xi_;
  s.p = p_;
  s.strain_rate = strain_rate_;
  s.load = load_;
  s.p_scale = p_scale_;
  s.dissipated = dissipated_;
  s.support_work = support_work_;
  s.potential = potential_;
  s.work = work_;
  s.work_prev = work_prev_;
  s.first = first_;
}

template <typename Map>
void ImplicitScheme<Map>::restore_state() {
  if (!snapshot_) return;
  const Snapshot& s = *snapshot_;
  g_ = s.g;
  xi_ = s.xi;
  p_ = s.p;
  strain_rate_ = s.strain_rate;
  load_ = s.load;
  p_scale_ = s.p_scale;
  dissipated_ = s.dissipated;
  support_work_ = s.support_work;
  potential_ = s.potential;
  work_ = s.work;
  work_prev_ = s.work_prev;
  first_ = s.first;
  update_strains();
  solver_->invalidate();
}

template <typename Map>
void ImplicitScheme<Map>::write_state(detail::ByteWriter& out) const {
  out.put(g_);
  out.put(xi_);
  out.put(p_);
  out.put(strain_rate_);
  out.put(load_);
  out.put(p_scale_);
  for (double x : {dissipated_, support_work_, potential_, work_, work_prev_}) out.put(x);
  out.put(static_cast<std::uint8_t>(first_));
}

template <typename Map>
void ImplicitScheme<Map>::read_state(detail::ByteReader& in) {
  save_state();  // a Snapshot of the right sizes, then filled from the bytes
  Snapshot& s = *snapshot_;
  in.get(&s.g);
  in.get(&s.xi);
  in.get(&s.p);
  in.get(&s.strain_rate);
  in.get(&s.load);
  in.get(&s.p_scale);
  for (double* x : {&s.dissipated, &s.support_work, &s.potential, &s.work, &s.work_prev}) in.get(x);
  std::uint8_t first = 0;
  in.get(&first);
  s.first = first != 0;
  restore_state();
}

template <typename Map>
void ImplicitScheme<Map>::forget_solver_state() {
  // What restore_state() does beyond copying: the strains recomputed from g
  // (bit for bit what a resumed run computes) and no kept Jacobian.
  update_strains();
  solver_->invalidate();
}

template <typename Map>
Diagnostics ImplicitScheme<Map>::diagnostics() const {
  const Discretisation& d = discretisation();
  Diagnostics out;
  out.time = time();
  out.kinetic = d.kinetic_energy(xi_);
  out.potential = potential_;
  // Centred like the rest of (3.5) (at t − Δt/2): ½(W^{k−1} + W^k).
  out.external_work = 0.5 * (work_prev_ + work_) + support_work_;
  out.momentum = spatial_momentum(g_, p_);
  out.dissipated = dissipated_;
  return out;
}

template <typename Map>
void ImplicitScheme<Map>::refresh_loads() {
  const Discretisation& d = discretisation();
  d.spatial_loads(time(), load_);
}

template class ImplicitScheme<CayleyMap>;
template class ImplicitScheme<ExpMap>;

std::unique_ptr<Integrator> make_implicit_scheme(Discretisation disc, const InitialConditions& initial,
                                                 const IntegratorOptions& options) {
  return with_retraction(options.map, [&](auto m) -> std::unique_ptr<Integrator> {
    using Map = decltype(m);
    return std::make_unique<ImplicitScheme<Map>>(std::move(disc), initial, options);
  });
}

}  // namespace liebeam
