// Energy–momentum scheme: the discrete equations (3.1)–(3.10) of
// energy_momentum_scheme.hpp, solved per step by Ceres.

#include "integrators/energy_momentum_scheme.hpp"
#include "integrators/driven_pin.hpp"

#include <ceres/ceres.h>
#include <ceres/jet.h>
#include <malloc.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>
#include <type_traits>

namespace liebeam {

namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
/// Threshold factor of the removable-singularity branches (header: κ).
constexpr double kKappa = 64;
/// Factor of the round-off acceptance (3.14) (header: κ_r).
constexpr double kNoiseFactor = 4;

using Jet12 = ceres::Jet<double, 12>;
using Jet6 = ceres::Jet<double, 6>;
using Vector12 = Eigen::Matrix<double, 12, 1>;
using Matrix12 = Eigen::Matrix<double, 12, 12>;

inline double value(double x) { return x; }
template <int N>
double value(const ceres::Jet<double, N>& x) {
  return x.a;
}
template <typename T>
double abs_value(const T& x) {
  return std::abs(value(x));
}

/// Ad_g ξ = (R ω, R v + r × R ω).
template <typename T>
Vector6T<T> adjoint_action(const Se3T<T>& g, const Vector6T<T>& xi) {
  const Vector3T<T> Rw = g.R * xi.template head<3>();
  return twist<T>(Rw, Vector3T<T>(g.R * xi.template tail<3>() + g.r.cross(Rw)));
}

/// σ(x) = 0 for x ≤ 1, 1 for x ≥ 2, 3u² − 2u³ (u = x − 1) between: the C¹
/// switch of the removable-singularity branches of (3.6) and (3.8).
template <typename T>
T smooth_switch(const T& x) {
  if (value(x) >= 2) return T(1);
  if (value(x) <= 1) return T(0);
  const T u = x - T(1);
  return u * u * (T(3) - T(2) * u);
}

/// Per element and step: what depends on g^j only.
struct ElementFrame {
  Se3 h, h_inv;           ///< h = (g_a^j)⁻¹ g_b^j
  Matrix6 Ad_h, Ad_h_inv;
  Matrix6 G_inv;          ///< (W₆ + Ad_{h⁻¹}ᵀ W₆ Ad_{h⁻¹})⁻¹, for Q
  Vector6 W6;             ///< diag(ℓ², ℓ², ℓ², 1, 1, 1)
  Vector6 eta0, stiffness;
  Vector6 viscosity = Vector6::Zero();  ///< diag(τ)ℂ/(ℓΔt), (3.11); zero undamped
  bool viscous = false;
  double ell = 0;
  double energy_old = 0;  ///< Φ_e(0)
};

/// dt > 0 switches on the Kelvin–Voigt term of (3.11) (if the model has one).
template <typename Map>
ElementFrame make_frame(const Discretisation& d, int e, const Se3& h, double dt = 0) {
  ElementFrame f;
  f.h = h;
  f.h_inv = h.inverse();
  f.Ad_h = h.Ad();
  f.Ad_h_inv = f.h_inv.Ad();
  f.ell = d.element_length(e);
  f.W6 << f.ell * f.ell, f.ell * f.ell, f.ell * f.ell, 1, 1, 1;
  const Matrix6 G = Matrix6(f.W6.asDiagonal()) + f.Ad_h_inv.transpose() * f.W6.asDiagonal() * f.Ad_h_inv;
  f.G_inv = G.inverse();
  f.eta0 = d.reference_strain(e);
  f.stiffness = d.stiffness();
  f.energy_old = d.element_energy(e, Vector6(Map::tau_inv(h) / f.ell));
  const Vector6& kv = d.model().damping.kelvin_voigt;
  f.viscous = dt > 0 && !kv.isZero();
  if (f.viscous) f.viscosity = kv.cwiseProduct(f.stiffness) / (f.ell * dt);
  return f;
}

/// Outputs of the element kernel in scalar T.
template <typename T>
struct ElementTerms {
  Vector6T<T> force_a, force_b;  ///< Bᵀ∇̄Φ_e
  Vector6T<T> rho, gradient;
  T energy_new;
  T dissipation = T(0);  ///< λ̄_v·ρ, (3.11)
  /// (3.14): rounding of force_a, force_b from the rank-one term of (3.8),
  /// |δ(ρ − D̃z)·∇̄Φ| |WQz|/(Qz·WQz) per component, δ(ρ − D̃z) ~ ν.
  Vector6 rounding_a = Vector6::Zero(), rounding_b = Vector6::Zero();
  Eigen::Matrix<double, 6, 12> B;  ///< only when requested (double)
};

/// (3.5)–(3.8) for one element at z = (ζ_a, ζ_b).
template <typename Map, typename T>
[[gnu::flatten]] void element_kernel(const ElementFrame& f, const Vector6T<T>& za, const Vector6T<T>& zb,
                    ElementTerms<T>* out, bool want_B) {
  using std::abs;  // ceres::abs, ceres::sqrt for Jets by ADL
  using std::sqrt;
  const Se3T<T> h = f.h.cast<T>();
  const Se3T<T> h_inv = f.h_inv.cast<T>();
  const T ell(f.ell);
  auto energy = [&](const Vector6T<T>& eta) -> T {
    const Vector6T<T> dlt = eta - f.eta0.cast<T>();
    return T(0.5) * ell * dlt.dot(Vector6T<T>(f.stiffness.cast<T>().cwiseProduct(dlt)));
  };
  // (3.5): new relative pose τ_a⁻¹ h τ_b = h τ(ρ).
  const Se3T<T> ta = Map::tau(za), tb = Map::tau(zb);
  const Se3T<T> h_new = ta.inverse() * h * tb;
  const Vector6T<T> rho = Map::tau_inv(Se3T<T>(h_inv * h_new));
  const T energy_new = energy(Vector6T<T>(Map::tau_inv(h_new) / ell));
  // ∇Φ_e(ρ/2) = dτ_{ρ/2}ᵀ Ad_hᵀ dτ⁻¹_{ℓη}ᵀ λ at η = τ⁻¹(h τ(ρ/2))/ℓ.
  const Vector6T<T> rho2 = rho / T(2);
  const Vector6T<T> x_mid = Map::tau_inv(Se3T<T>(h * Map::tau(rho2)));
  const Vector6T<T> lambda =
      f.stiffness.cast<T>().cwiseProduct(Vector6T<T>(x_mid / ell - f.eta0.cast<T>()));
  Vector6T<T> grad = Map::dtau(rho2).transpose() *
                     coadjoint<T>(h, Map::dtau_inv_transpose_times(x_mid, lambda));
  // Absolute rounding ν of ρ (and of ℓη) in the W-norm: pose products round
  // at ε times their translations and ℓ.
  auto w_norm = [&](const Vector6T<T>& x) {
    return std::sqrt(value(T(x.dot(Vector6T<T>(f.W6.cast<T>().cwiseProduct(x))))));
  };
  auto dual_norm = [&](const Vector6T<T>& y) {
    return std::sqrt(value(T(y.dot(Vector6T<T>(f.W6.cwiseInverse().cast<T>().cwiseProduct(y))))));
  };
  const double nu = kEps * (f.ell + f.h.r.norm() + w_norm(za) + w_norm(zb));
  // (3.6) with its removable singularity at ρ → 0: c is dropped when it is
  // below the rounding of ΔΦ (ε|Φ| and |∇Φ| ν).
  const T grad_rho = grad.dot(rho);
  const T c = energy_new - T(f.energy_old) - grad_rho;
  const double c_noise = kKappa * (kEps * (abs_value(energy_new) + std::abs(f.energy_old)) +
                                   dual_norm(grad) * nu);
  // Blended in over c_noise < |c| < 2 c_noise (smoothstep σ), not switched:
  // a hard switch makes the force jump by c_noise/|ρ|_W where an element's c
  // crosses the threshold, and Newton stalled on that jump (4.6e-12, a beam
  // thrown against a clamp).
  if (abs_value(c) > c_noise) {
    const Vector6T<T> Wrho = f.W6.cast<T>().cwiseProduct(rho);
    grad += (smooth_switch(T(abs(c) / c_noise)) * c / rho.dot(Wrho)) * Wrho;
  }
  // (3.11): Kelvin–Voigt stress λ̄_v = diag(τ)ℂ ρ/(ℓΔt) joins ∇̄Φ_e, so that
  // F̄ = Bᵀ(∇̄Φ_e + λ̄_v) and its work is λ̄_v·Bz = λ̄_v·ρ ≥ 0.
  if (f.viscous) {
    const Vector6T<T> lambda_v = f.viscosity.cast<T>().cwiseProduct(rho);
    out->dissipation = lambda_v.dot(rho);
    grad += lambda_v;
  }
  // (3.7): D̃ = dτ⁻¹_{ρ_m} [−A, A Ad_h], A = Ad_{h⁻¹ τ(ζ_a/2)⁻¹}, applied
  // as adjoint/coadjoint actions (no 6×6 products in the hot path).
  const Se3T<T> ta_half = Map::tau(Vector6T<T>(za / T(2)));
  const Se3T<T> tb_half = Map::tau(Vector6T<T>(zb / T(2)));
  const Se3T<T> Y = h_inv * ta_half.inverse();
  const Vector6T<T> rho_m = Map::tau_inv(Se3T<T>(Y * h * tb_half));
  // d = ζ_b − Ad_{h⁻¹}ζ_a, the non-rigid part of z (zero exactly on S):
  // D̃z and Qz are linear in d, so computing them from d loses nothing to
  // cancellation when z is nearly rigid.
  const Vector6T<T> d = zb - adjoint_action<T>(h_inv, za);
  // D̃z = dτ⁻¹_{ρ_m} Ad_Y (Ad_h ζ_b − ζ_a) = dτ⁻¹_{ρ_m} Ad_Y Ad_h d
  const Vector6T<T> Dz =
      Map::dtau_inv(rho_m) * adjoint_action<T>(Y, Vector6T<T>(adjoint_action<T>(h, d)));
  const Vector6T<T> defect = rho - Dz;  // ρ − D̃z = O(|z|·|Qz|)
  // D̃ᵀ∇̄Φ: node a −Ad_Yᵀ dτ⁻¹_{ρ_m}ᵀ∇̄Φ, node b Ad_hᵀ Ad_Yᵀ dτ⁻¹_{ρ_m}ᵀ∇̄Φ.
  const Vector6T<T> pull = coadjoint<T>(Y, Map::dtau_inv_transpose_times(rho_m, grad));
  out->force_a = -pull;
  out->force_b = coadjoint<T>(h, pull);
  if (want_B) {
    const Matrix6T<T> Dt = Map::dtau_inv(rho_m);
    const Matrix6T<T> A = Y.Ad();
    const Matrix6T<T> Da = -(Dt * A);
    const Matrix6T<T> Db = Dt * (A * f.Ad_h.cast<T>());
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < 6; ++j) {
        out->B(i, j) = value(Da(i, j));
        out->B(i, 6 + j) = value(Db(i, j));
      }
  }
  // (3.8) with its removable singularity at ρ − D̃z → 0 (|Qz| → 0).
  // Dropped when below the rounding ν of ρ itself, blended in up to 2κν (as
  // c above: no jump of the force).
  if (w_norm(defect) > kKappa * nu) {
    // Qz = Q(0, d) = (−k, d − Ad_{h⁻¹}k),  k = G⁻¹ Ad_{h⁻¹}ᵀ W₆ d.
    const Vector6T<T> W6 = f.W6.cast<T>();
    const Vector6T<T> k =
        f.G_inv.cast<T>() * coadjoint<T>(h_inv, Vector6T<T>(W6.cwiseProduct(d)));
    const Vector6T<T> ua = -k, ub = d - adjoint_action<T>(h_inv, k);
    const Vector6T<T> Wua = W6.cwiseProduct(ua), Wub = W6.cwiseProduct(ub);
    const T den = Wua.dot(ua) + Wub.dot(ub);
    const T blend = smooth_switch(T(sqrt(T(defect.dot(Vector6T<T>(W6.cwiseProduct(defect))))) / (kKappa * nu)));
    const T coef = blend * defect.dot(grad) / den;
    // (3.14): ρ and D̃z are O(|z|), their difference O(|z||Qz|), so the
    // defect carries their absolute rounding ν, amplified by |∇̄Φ|/|Qz|²_W
    // (a prestress: |∇̄Φ| ≈ T however small the motion).
    const double coef_rounding = value(blend) * nu * dual_norm(grad) / value(den);
    for (int i = 0; i < 6; ++i) {
      out->rounding_a[i] = coef_rounding * abs_value(Wua[i]);
      out->rounding_b[i] = coef_rounding * abs_value(Wub[i]);
    }
    out->force_a += coef * Wua;
    out->force_b += coef * Wub;
    if (want_B) {
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < 6; ++j) {
          out->B(i, j) += value(blend) * value(defect[i]) * value(Wua[j]) / value(den);
          out->B(i, 6 + j) += value(blend) * value(defect[i]) * value(Wub[j]) / value(den);
        }
    }
  }
  out->rho = rho;
  out->gradient = grad;
  out->energy_new = energy_new;
}

/// (3.9): s with ω × s = t(ζ) − v.
template <typename Map, typename T>
Vector3T<T> load_arm(const Vector6T<T>& zeta) {
  if constexpr (std::is_same_v<Map, CayleyMap>) {
    // t − v = (I − ω^/2)⁻¹ v − v = ½ ω × t.
    return T(0.5) * CayleyMap::tau<T>(zeta).r;
  } else {
    // t − v = (b W + c W²) v = ω × (b v + c ω × v).
    const Vector3T<T> w = zeta.template head<3>(), v = zeta.template tail<3>();
    const auto k = detail::so3_coefficients(T(w.squaredNorm()));
    return k.b * v + k.c * w.cross(v);
  }
}

template <typename Map, typename T>
Vector6T<T> body_load_bar(const Se3& g, const Vector6& spatial, const Vector6T<T>& zeta) {
  const Vector3 M = g.R.transpose() * spatial.head<3>();
  const Vector3 F = g.R.transpose() * spatial.tail<3>();
  const Vector3T<T> s = load_arm<Map, T>(zeta);
  return twist<T>(Vector3T<T>(M.cast<T>() + s.cross(F.cast<T>())), F.cast<T>());
}

using detail::translation_inverse;  // (3.13) driven pin: ζ_v with t(ζ_ω, ζ_v) = d

/// (3.13) driven pin: X(ζ) r_v = R_τᵀ((s − t) × R_τ r_v), the rotational rows
/// of Ad_τᵀ (s × F, F) for the reaction F = R_τ r_v (τ = τ(ζ) = (R_τ, t), s of (3.9)).
template <typename Map, typename T>
Vector3T<T> pin_arm_times(const Vector6T<T>& zeta, const Vector3T<T>& rv) {
  const Se3T<T> tau = Map::tau(zeta);
  const Vector3T<T> arm = load_arm<Map, T>(zeta) - tau.r;
  return tau.R.transpose() * Vector3T<T>(arm.cross(Vector3T<T>(tau.R * rv)));
}

}  // namespace

template <typename Map>
EnergyMomentumElement energy_momentum_element(const Discretisation& disc, int e, const Se3& h,
                                              const Vector6& zeta_a, const Vector6& zeta_b) {
  const ElementFrame f = make_frame<Map>(disc, e, h);
  ElementTerms<double> t;
  element_kernel<Map, double>(f, zeta_a, zeta_b, &t, true);
  EnergyMomentumElement out;
  out.force_a = t.force_a;
  out.force_b = t.force_b;
  out.rho = t.rho;
  out.gradient = t.gradient;
  out.B = t.B;
  out.energy_new = t.energy_new;
  out.energy_old = f.energy_old;
  return out;
}

template <typename Map>
Vector6 energy_momentum_load(const Se3& g, const Vector6& spatial_load, const Vector6& zeta) {
  return body_load_bar<Map, double>(g, spatial_load, zeta);
}

// ---------------------------------------------------------------------------

namespace {

template <typename Map>
class EnergyMomentumScheme final : public Integrator {
 public:
  EnergyMomentumScheme(Discretisation disc, const InitialConditions& initial,
                       IntegratorOptions options);
  ~EnergyMomentumScheme() override = default;

  const std::vector<Se3>& poses() const override { return g_; }
  const std::vector<Vector6>& twists() const override { return xi_; }
  Diagnostics diagnostics() const override;

  /// (3.10) and the round-off test (3.14) at increments `zeta` for the step
  /// from the current state (for tests; the state is left unchanged).
  EnergyMomentumAcceptance acceptance_at(const std::vector<Vector6>& zeta);
  /// The increments ζ of the last accepted step.
  const std::vector<Vector6>& last_increments() const { return zeta_prev_; }

 private:
  StepStatus do_step() override;
  void refresh_loads() override {
    const Discretisation& d = discretisation();
    for (int a = 0; a < d.nodes(); ++a) load_now_[a] = d.spatial_load(a, time());
  }
  /// Loads averaged over [t, t + Δt] and the driven ends' targets at t + Δt.
  void prepare_step();

  /// Node and element terms of (3.4) at ζ = zeta_, with Jacobians if asked.
  struct Terms {
    std::vector<Vector6> node;         ///< M ζ/Δt − ½μ − ½Ad_τᵀ(μ + Δt f̄)
    std::vector<Matrix6> node_jac;
    std::vector<Vector12> elem;        ///< ½Δt (Ad_{τ_a}ᵀ F_a, Ad_{τ_b}ᵀ F_b)
    std::vector<Matrix12> elem_jac;
    std::vector<Vector6> load_bar;     ///< f̄_a
    std::vector<Vector12> force;       ///< (F_a, F_b) per element
    std::vector<Vector12> rounding;    ///< ½Δt (rounding_a, rounding_b) per element, (3.14)
    std::vector<double> magnitude;     ///< Σ_terms ‖k ⊙ term‖ per node, (3.10)
    /// Driven pin a (3.13): its rows are pin_left·(rows of (3.4)), the
    /// reaction eliminated; pin_extra = ∂(pin_left r_a)/∂ζ_a at fixed r_a.
    std::vector<Matrix6> pin_left, pin_extra;
    double delta_energy = 0;           ///< Σ_e Φ_e(ρ) − Φ_e(0)
    double dissipation = 0;            ///< ΔD of (3.11)–(3.12)
  };
  void evaluate(bool jacobians, Terms* t) const;
  /// r_a = node + element contributions (all six rows of (3.4)).
  Vector6 raw_residual(const Terms& t, int a) const;
  /// The rows of node a that are equations (masked; a driven pin's reduced, (3.13)).
  Vector6 residual(const Terms& t, int a) const;
  /// max_a ‖k ⊙ r_a‖ / magnitude_a and its node; (3.10).
  std::pair<double, int> scaled_residual(const Terms& t) const;
  /// Rows of node a that are equations (6, 3 for pinned, 0 for clamped).
  Vector6 row_mask(int a) const;
  /// The Jacobian of node a's rows (residual()) in ζ_b, b = a−1, a, a+1.
  Matrix6 row_jacobian(const Terms& t, int a, int b) const;
  /// (3.14): every node's residual within the round-off of its own
  /// evaluation (Jacobian evaluation at zeta_ into noise_).
  bool within_noise();
  bool driven_pin(int a) const { return motion_[a] && discretisation().support(a) == Support::kPinned; }
  /// (ω, v(ω)) of driven pin a: τ(ζ) lands on its target position.
  Vector6 driven_twist(int a, const Vector3& w) const {
    return detail::driven_pin_unknown<Map>(w, drive_d_[a], 1.0);
  }

  class NodeCost;
  class Prepare;
  class Stop;

  /// Relative pose h_e = g_a⁻¹ g_b from the rotations and the displacements:
  /// Δr = (r0_b − r0_a) + (u_b − u_a), so that its rounding does not grow
  /// with the distance from the origin.
  Se3 relative_pose(int e) const {
    const Vector3 dr = (r0_[e + 1] - r0_[e]) + (u_[e + 1] - u_[e]);
    return Se3(g_[e].R.transpose() * g_[e + 1].R, g_[e].R.transpose() * dr);
  }

  std::vector<Se3> g_, g_next_;
  /// Positions r = r0 + u: the state keeps the displacement u from the initial
  /// position r0, so that the rounding of r^{j+1} = r^j + R^j t(ζ) is ε|u|, not
  /// ε|r| (a beam far from the origin).
  std::vector<Vector3> r0_, u_;
  std::vector<Vector6> mu_, mu_next_, xi_;
  std::vector<Vector6> zeta_, zeta_prev_, zeta_prev2_;
  std::vector<ElementFrame> frames_;
  std::vector<Vector6> load_now_, load_mean_;
  Vector6 k_scale_ = Vector6::Ones();  ///< 𝕁^{−½}
  Terms terms_, check_, noise_;
  std::vector<Vector6> ulp_;           ///< (3.14): one rounding of the state per node
  std::vector<Vector6> weight_;        ///< Ceres row weights, fixed per solve
  double potential_ = 0, work_ = 0, dissipated_ = 0;
  double mass_damping_ = 0;            ///< c of (3.12)
  long history_ = 0;                   ///< previous increments available (0, 1, 2)
  /// Driven ends (3.13): the motion of node a (null if none), its initial
  /// pose g₀, its target g(t_{j+1}); a driven pin's d = (R^j)ᵀ(r(t_{j+1}) − r^j).
  std::vector<const EndMotion*> motion_;
  std::vector<Se3> motion_origin_, drive_target_;
  std::vector<Vector3> drive_d_;
  double driver_work_ = 0;

  std::unique_ptr<Prepare> prepare_;
  std::unique_ptr<ceres::Problem> problem_;
  ceres::Solver::Options solver_options_;
  std::unique_ptr<Stop> stop_;
};

/// Fills the shared element and node terms once per Ceres evaluation point.
template <typename Map>
class EnergyMomentumScheme<Map>::Prepare final : public ceres::EvaluationCallback {
 public:
  explicit Prepare(EnergyMomentumScheme* s) : s_(s) {}
  void PrepareForEvaluation(bool evaluate_jacobians, bool) override {
    s_->evaluate(evaluate_jacobians, &s_->terms_);
  }

 private:
  EnergyMomentumScheme* s_;
};

/// The rows of node a: (3.4) times its fixed weight; parameter blocks
/// ζ_{a−1}, ζ_a, ζ_{a+1} (those that exist).
template <typename Map>
class EnergyMomentumScheme<Map>::NodeCost final : public ceres::CostFunction {
 public:
  NodeCost(const EnergyMomentumScheme* s, int a, int n) : s_(s), a_(a) {
    lo_ = a > 0 ? a - 1 : a;
    hi_ = a < n - 1 ? a + 1 : a;
    set_num_residuals(6);
    for (int b = lo_; b <= hi_; ++b) mutable_parameter_block_sizes()->push_back(6);
  }
  int lo() const { return lo_; }
  int hi() const { return hi_; }

  bool Evaluate(double const* const*, double* residuals, double** jacobians) const override {
    const Terms& t = s_->terms_;
    const Vector6& w = s_->weight_[a_];
    const Vector6 r = s_->residual(t, a_);
    Eigen::Map<Vector6> res(residuals);
    res = w.cwiseProduct(r);
    if (!r.allFinite()) return false;
    if (!jacobians) return true;
    using RowMajor6 = Eigen::Matrix<double, 6, 6, Eigen::RowMajor>;
    for (int b = lo_; b <= hi_; ++b) {
      double* jb = jacobians[b - lo_];
      if (!jb) continue;
      Eigen::Map<RowMajor6> jm(jb);
      jm = w.asDiagonal() * s_->row_jacobian(t, a_, b);
    }
    return true;
  }

 private:
  const EnergyMomentumScheme* s_;
  int a_, lo_ = 0, hi_ = 0;
};

/// Stops Ceres on (3.10), evaluated at the accepted state Ceres writes back.
template <typename Map>
class EnergyMomentumScheme<Map>::Stop final : public ceres::IterationCallback {
 public:
  explicit Stop(EnergyMomentumScheme* s) : s_(s) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& it) override {
    if (it.iteration == 0) previous_ = std::numeric_limits<double>::infinity();
    s_->evaluate(false, &s_->check_);
    last_ = s_->scaled_residual(s_->check_);
    const bool stalled = it.iteration > 0 && !(last_.first < 0.1 * previous_);
    previous_ = last_.first;
    if (last_.first <= s_->options().tolerance) return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    // (3.14), tried only once Newton has stopped gaining a factor 10.
    if (stalled && s_->within_noise()) return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    return ceres::SOLVER_CONTINUE;
  }
  std::pair<double, int> last_{0, -1};

 private:
  EnergyMomentumScheme* s_;
  double previous_ = std::numeric_limits<double>::infinity();
};

template <typename Map>
EnergyMomentumScheme<Map>::EnergyMomentumScheme(Discretisation disc,
                                                const InitialConditions& initial,
                                                IntegratorOptions options)
    : Integrator(std::move(disc), options) {
  // Small repeated Ceres solves: keep glibc from mmap/munmap-ing their
  // buffers on every solve (it dominated the solve time). Process-wide, once.
  static std::once_flag malloc_tuned;
  std::call_once(malloc_tuned, [] {
    mallopt(M_MMAP_THRESHOLD, 256 * 1024 * 1024);
    mallopt(M_TRIM_THRESHOLD, 512 * 1024 * 1024);
  });
  const Discretisation& d = discretisation();
  const int n = d.nodes();
  g_ = initial_poses(d.model(), initial.poses);
  xi_ = initial.twists(g_);
  mu_.resize(n);
  motion_.assign(n, nullptr);
  motion_origin_ = drive_target_ = g_;
  drive_d_.assign(n, Vector3::Zero());
  for (int a = 0; a < n; ++a) {
    if (d.support(a) == Support::kClamped) xi_[a].setZero();
    if (d.support(a) == Support::kPinned) xi_[a].tail<3>().setZero();
    // (3.13): a driven end starts at g(0) with the driver's mean velocity
    // over the first step (as the explicit scheme; a pin's rotation stays free).
    if ((motion_[a] = d.model().motion(a)) != nullptr) {
      g_[a] = motion_[a]->pose(motion_origin_[a], 0.0);
      const Se3 next = motion_[a]->pose(motion_origin_[a], options.dt);
      if (d.support(a) == Support::kClamped)
        xi_[a] = Map::tau_inv(Se3(g_[a].inverse() * next)) / options.dt;
      else
        xi_[a].tail<3>() = g_[a].R.transpose() * (next.r - g_[a].r) / options.dt;
    }
    mu_[a] = d.node_length(a) * d.inertia().cwiseProduct(xi_[a]);
  }
  g_next_ = g_;
  for (const Se3& g : g_) r0_.push_back(g.r);
  u_.assign(n, Vector3::Zero());
  mu_next_ = mu_;
  zeta_.assign(n, Vector6::Zero());
  zeta_prev_ = zeta_prev2_ = zeta_;
  weight_.assign(n, Vector6::Zero());
  ulp_.assign(n, Vector6::Zero());
  k_scale_ = d.inertia().cwiseSqrt().cwiseInverse();
  mass_damping_ = d.model().damping.mass_proportional;
  frames_.resize(d.elements());
  potential_ = 0;
  for (int e = 0; e < d.elements(); ++e) {
    frames_[e] = make_frame<Map>(d, e, relative_pose(e), options.dt);
    potential_ += frames_[e].energy_old;
  }
  load_now_.assign(n, Vector6::Zero());
  load_mean_.assign(n, Vector6::Zero());
  for (int a = 0; a < n; ++a) load_now_[a] = d.spatial_load(a, 0.0);
  for (Terms* t : {&terms_, &check_, &noise_}) {
    t->pin_left.assign(n, Matrix6::Identity());
    t->pin_extra.assign(n, Matrix6::Zero());
    t->node.assign(n, Vector6::Zero());
    t->node_jac.assign(n, Matrix6::Zero());
    t->elem.assign(d.elements(), Vector12::Zero());
    t->elem_jac.assign(d.elements(), Matrix12::Zero());
    t->load_bar.assign(n, Vector6::Zero());
    t->force.assign(d.elements(), Vector12::Zero());
    t->rounding.assign(d.elements(), Vector12::Zero());
    t->magnitude.assign(n, 0.0);
  }

  // The problem, built once: a cost per node that has rows.
  prepare_ = std::make_unique<Prepare>(this);
  ceres::Problem::Options po;
  po.evaluation_callback = prepare_.get();
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::TAKE_OWNERSHIP;
  problem_ = std::make_unique<ceres::Problem>(po);
  for (int a = 0; a < n; ++a) {
    if (d.support(a) == Support::kClamped) continue;
    auto* cost = new NodeCost(this, a, n);
    std::vector<double*> blocks;
    for (int b = cost->lo(); b <= cost->hi(); ++b) blocks.push_back(zeta_[b].data());
    problem_->AddResidualBlock(cost, nullptr, blocks);
  }
  for (int a = 0; a < n; ++a) {
    double* x = zeta_[a].data();
    if (!problem_->HasParameterBlock(x)) continue;
    if (d.support(a) == Support::kClamped) problem_->SetParameterBlockConstant(x);
    if (d.support(a) == Support::kPinned) {
      if (motion_[a])
        problem_->SetManifold(x, new detail::DrivenPinManifold<Map>(&drive_d_[a], 1.0));
      else
        problem_->SetManifold(x, new ceres::SubsetManifold(6, {3, 4, 5}));
    }
  }
  stop_ = std::make_unique<Stop>(this);
  ceres::Solver::Options& so = solver_options_;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.initial_trust_region_radius = 1e16;  // μ ≈ 0: Newton steps
  so.max_trust_region_radius = 1e16;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = options.max_iterations;
  // (3.10) decides; Ceres's own tests are set near zero so they never stop it first.
  so.function_tolerance = 1e-30;
  so.gradient_tolerance = 1e-40;
  so.parameter_tolerance = 1e-30;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.num_threads = 1;
  so.update_state_every_iteration = true;  // Stop reads zeta_
  so.callbacks.push_back(stop_.get());
}

template <typename Map>
Vector6 EnergyMomentumScheme<Map>::row_mask(int a) const {
  switch (discretisation().support(a)) {
    case Support::kClamped: return Vector6::Zero();
    case Support::kPinned: return (Vector6() << 1, 1, 1, 0, 0, 0).finished();
    case Support::kFree: break;
  }
  return Vector6::Ones();
}

template <typename Map>
void EnergyMomentumScheme<Map>::evaluate(bool jacobians, Terms* t) const {
  const Discretisation& d = discretisation();
  const int n = d.nodes();
  const double dt = options().dt;
  t->delta_energy = 0;
  t->dissipation = 0;
  const double c = mass_damping_;
  for (int a = 0; a < n; ++a) {
    const double m = d.node_length(a);
    const Vector6 M = m * d.inertia();
    const Vector6 mask = row_mask(a);
    const Vector6 ks = k_scale_.cwiseProduct(mask) / std::sqrt(m);
    if (jacobians) {
      Vector6T<Jet6> z;
      for (int i = 0; i < 6; ++i) z[i] = Jet6(zeta_[a][i], i);
      const Vector6T<Jet6> fbar = body_load_bar<Map, Jet6>(g_[a], load_mean_[a], z);
      Vector6T<Jet6> kick = mu_[a].cast<Jet6>() + Jet6(dt) * fbar;
      if (c != 0) kick -= (c * M).cast<Jet6>().cwiseProduct(z);  // (3.12)
      const Vector6T<Jet6> r = (M / dt).cast<Jet6>().cwiseProduct(z) -
                               Jet6(0.5) * mu_[a].cast<Jet6>() -
                               Jet6(0.5) * coadjoint<Jet6>(Map::tau(z), kick);
      for (int i = 0; i < 6; ++i) {
        t->node[a][i] = r[i].a;
        t->node_jac[a].row(i) = r[i].v.transpose();
        t->load_bar[a][i] = fbar[i].a;
      }
    } else {
      const Vector6& z = zeta_[a];
      t->load_bar[a] = body_load_bar<Map, double>(g_[a], load_mean_[a], z);
      Vector6 kick = mu_[a] + dt * t->load_bar[a];
      if (c != 0) kick -= (c * M).cwiseProduct(z);  // (3.12)
      t->node[a] = (M / dt).cwiseProduct(z) - 0.5 * mu_[a] -
                   0.5 * coadjoint<double>(Map::tau(z), kick);
    }
    if (c != 0) {
      t->dissipation += c / dt * zeta_[a].dot(M.cwiseProduct(zeta_[a]));  // (3.12)
      t->magnitude[a] = 0.5 * c * ks.cwiseProduct(Vector6(M.cwiseProduct(zeta_[a]))).norm();
    } else {
      t->magnitude[a] = 0;
    }
    t->magnitude[a] += ks.cwiseProduct(Vector6((M / dt).cwiseProduct(zeta_[a]))).norm() +
                      ks.cwiseProduct(mu_[a]).norm() +
                      0.5 * dt * ks.cwiseProduct(t->load_bar[a]).norm();
  }
  for (int e = 0; e < d.elements(); ++e) {
    const ElementFrame& f = frames_[e];
    if (jacobians) {
      Vector6T<Jet12> za, zb;
      for (int i = 0; i < 6; ++i) {
        za[i] = Jet12(zeta_[e][i], i);
        zb[i] = Jet12(zeta_[e + 1][i], 6 + i);
      }
      ElementTerms<Jet12> out;
      element_kernel<Map, Jet12>(f, za, zb, &out, false);
      const Vector6T<Jet12> ga =
          Jet12(0.5 * dt) * coadjoint<Jet12>(Map::tau(za), out.force_a);
      const Vector6T<Jet12> gb =
          Jet12(0.5 * dt) * coadjoint<Jet12>(Map::tau(zb), out.force_b);
      for (int i = 0; i < 6; ++i) {
        t->elem[e][i] = ga[i].a;
        t->elem[e][6 + i] = gb[i].a;
        t->elem_jac[e].row(i) = ga[i].v.transpose();
        t->elem_jac[e].row(6 + i) = gb[i].v.transpose();
        t->force[e][i] = out.force_a[i].a;
        t->force[e][6 + i] = out.force_b[i].a;
      }
      t->delta_energy += out.energy_new.a - f.energy_old;
      t->rounding[e] << 0.5 * dt * out.rounding_a, 0.5 * dt * out.rounding_b;
      t->dissipation += out.dissipation.a;
    } else {
      ElementTerms<double> out;
      element_kernel<Map, double>(f, zeta_[e], zeta_[e + 1], &out, false);
      t->elem[e].template head<6>() = 0.5 * dt * coadjoint<double>(Map::tau(zeta_[e]), out.force_a);
      t->elem[e].template tail<6>() = 0.5 * dt * coadjoint<double>(Map::tau(zeta_[e + 1]), out.force_b);
      t->force[e].template head<6>() = out.force_a;
      t->force[e].template tail<6>() = out.force_b;
      t->delta_energy += out.energy_new - f.energy_old;
      t->rounding[e] << 0.5 * dt * out.rounding_a, 0.5 * dt * out.rounding_b;
      t->dissipation += out.dissipation;
    }
    // (3.10): an element's rows round at the size of the terms inside them:
    // the rotational rows carry r × F products with |r| ~ ℓ + |h.r|.
    auto term_magnitude = [&](int a, const Vector6& F) {
      const Vector6 ks = k_scale_.cwiseProduct(row_mask(a)) / std::sqrt(d.node_length(a));
      const double fw = F.head<3>().norm(), fv = F.tail<3>().norm();
      return 0.5 * dt *
             (ks.head<3>().maxCoeff() * (fw + 3 * (f.ell + f.h.r.norm()) * fv) +
              ks.tail<3>().maxCoeff() * fv);
    };
    t->magnitude[e] += term_magnitude(e, t->force[e].template head<6>());
    t->magnitude[e + 1] += term_magnitude(e + 1, t->force[e].template tail<6>());
  }
  // (3.13) driven pins: the reaction F = (2/Δt) R_τ r_v is eliminated from
  // the rotational rows, r_ω − X r_v = 0 with X r_v = R_τᵀ((s − t) × R_τ r_v).
  for (int a = 0; a < n; ++a) {
    if (!driven_pin(a)) continue;
    const Vector6 r = raw_residual(*t, a);
    Matrix6 L = Matrix6::Identity();
    for (int i = 0; i < 3; ++i)
      L.template block<3, 1>(0, 3 + i) = -pin_arm_times<Map, double>(zeta_[a], Vector3(Vector3::Unit(i)));
    L.template bottomRows<3>().setZero();
    t->pin_left[a] = L;
    if (jacobians) {
      Vector6T<Jet6> z;
      for (int i = 0; i < 6; ++i) z[i] = Jet6(zeta_[a][i], i);
      const Vector3T<Jet6> y = pin_arm_times<Map, Jet6>(z, Vector3(r.tail<3>()).cast<Jet6>());
      t->pin_extra[a].setZero();
      for (int i = 0; i < 3; ++i) t->pin_extra[a].row(i) = -y[i].v.transpose();
    }
    // (3.10) for these rows: the translational terms times the arm |s − t|.
    const double m = d.node_length(a);
    const Vector6 M = m * d.inertia();
    const double ks = k_scale_.head<3>().maxCoeff() / std::sqrt(m);
    double terms = (M / dt).cwiseProduct(zeta_[a]).tail<3>().norm() + mu_[a].tail<3>().norm() +
                   0.5 * dt * t->load_bar[a].template tail<3>().norm();
    if (a > 0) terms += 0.5 * dt * t->force[a - 1].template tail<3>().norm();
    if (a < d.elements()) terms += 0.5 * dt * t->force[a].template segment<3>(3).norm();
    const Vector3 arm = load_arm<Map, double>(zeta_[a]) - Map::tau(zeta_[a]).r;
    t->magnitude[a] += ks * arm.norm() * terms;
  }
}

template <typename Map>
Vector6 EnergyMomentumScheme<Map>::raw_residual(const Terms& t, int a) const {
  Vector6 r = t.node[a];
  if (a > 0) r += t.elem[a - 1].template tail<6>();
  if (a < static_cast<int>(t.elem.size())) r += t.elem[a].template head<6>();
  return r;
}

template <typename Map>
Vector6 EnergyMomentumScheme<Map>::residual(const Terms& t, int a) const {
  const Vector6 r = raw_residual(t, a);
  if (driven_pin(a)) return Vector6(t.pin_left[a] * r).cwiseProduct(row_mask(a));
  return r.cwiseProduct(row_mask(a));
}

template <typename Map>
Matrix6 EnergyMomentumScheme<Map>::row_jacobian(const Terms& t, int a, int b) const {
  Matrix6 J = Matrix6::Zero();
  if (b == a) {
    J = t.node_jac[a];
    if (a > 0) J += t.elem_jac[a - 1].template block<6, 6>(6, 6);
    if (a < static_cast<int>(t.elem.size())) J += t.elem_jac[a].template block<6, 6>(0, 0);
  } else if (b == a - 1) {
    J = t.elem_jac[a - 1].template block<6, 6>(6, 0);
  } else {
    J = t.elem_jac[a].template block<6, 6>(0, 6);
  }
  if (driven_pin(a)) {
    J = t.pin_left[a] * J;
    if (b == a) J += t.pin_extra[a];
  }
  return J;
}

template <typename Map>
bool EnergyMomentumScheme<Map>::within_noise() {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  evaluate(true, &noise_);
  double max_mag = 0;
  for (double m : noise_.magnitude) max_mag = std::max(max_mag, m);
  // ulp_b: one rounding of ζ_b, ε(|ζ_b,i| + |ζ_b|), plus that of the relative
  // poses it acts through, ε(ℓ + |h.r|) in the W-norm (rounding h is a
  // perturbation of ζ_b of that size, see ν under (3.8)).
  for (int b = 0; b < n; ++b) {
    double ell = 0, hr = 0;
    for (int e : {b - 1, b})
      if (e >= 0 && e < N) {
        ell = std::max(ell, frames_[e].ell);
        hr = std::max(hr, frames_[e].h.r.norm());
      }
    const double pose = kEps * (ell + hr);
    ulp_[b] = kEps * (zeta_[b].cwiseAbs().array() + zeta_[b].norm()).matrix();
    ulp_[b].head<3>().array() += pose / ell;
    ulp_[b].tail<3>().array() += pose;
  }
  for (int a = 0; a < n; ++a) {
    if (d.support(a) == Support::kClamped) continue;
    Vector6 change = Vector6::Zero();
    for (int b = std::max(0, a - 1); b <= std::min(N, a + 1); ++b)
      change += row_jacobian(noise_, a, b).cwiseAbs() * ulp_[b];
    const Vector6 ks = (k_scale_ / std::sqrt(d.node_length(a))).cwiseProduct(row_mask(a));
    Vector6 rounding = Vector6::Zero();
    if (a > 0) rounding += noise_.rounding[a - 1].template tail<6>();
    if (a < N) rounding += noise_.rounding[a].template head<6>();
    const double noise = ks.cwiseProduct(change).norm() + ks.cwiseProduct(rounding).norm();
    const double s = std::max(noise_.magnitude[a], 0.1 * max_mag);
    const double r = ks.cwiseProduct(residual(noise_, a)).norm();
    if (!(r <= options().tolerance * s + kNoiseFactor * noise)) return false;
  }
  return true;
}

template <typename Map>
std::pair<double, int> EnergyMomentumScheme<Map>::scaled_residual(const Terms& t) const {
  const Discretisation& d = discretisation();
  double max_mag = 0;
  for (double m : t.magnitude) max_mag = std::max(max_mag, m);
  double worst = 0;
  int worst_node = -1;
  for (int a = 0; a < d.nodes(); ++a) {
    if (d.support(a) == Support::kClamped) continue;
    // A node whose terms are small next to the others' is measured against a
    // floor of 1/10 of the largest: the coupled Newton solve resolves every
    // row only to round-off of the largest terms (a beam at rest hit at one
    // end: the far nodes' own terms are ~1e-5 of the loaded node's and their
    // residual stalled at 7e-12 of them). The energy error such a node can
    // leave, r_a·ζ_a, is far below the loaded nodes' allowance since ζ_a is small.
    const double s = std::max(t.magnitude[a], 0.1 * max_mag);
    const double r = (k_scale_ / std::sqrt(d.node_length(a))).cwiseProduct(residual(t, a)).norm();
    const double e = s > 0 ? r / s : r;
    if (!(e <= worst)) {  // also catches NaN
      worst = std::isfinite(e) ? e : std::numeric_limits<double>::infinity();
      worst_node = a;
    }
  }
  return {worst, worst_node};
}

template <typename Map>
StepStatus EnergyMomentumScheme<Map>::do_step() {
  const Discretisation& d = discretisation();
  const int n = d.nodes();
  const double dt = options().dt;
  const double t = time();
  StepStatus status;
  prepare_step();
  // Initial guess: linear extrapolation of the increments.
  for (int a = 0; a < n; ++a) {
    if (history_ >= 2)
      zeta_[a] = 2 * zeta_prev_[a] - zeta_prev2_[a];
    else if (history_ == 1)
      zeta_[a] = zeta_prev_[a];
    else
      zeta_[a] = dt * (mu_[a].cwiseQuotient(d.node_length(a) * d.inertia()));
    if (!motion_[a]) {
      zeta_[a] = zeta_[a].cwiseProduct(row_mask(a));
    } else if (d.support(a) == Support::kClamped) {
      // (3.13): a driven clamp's increment is known (a constant block).
      const Se3& target = drive_target_[a];
      zeta_[a] = Map::tau_inv(Se3(g_[a].R.transpose() * target.R,
                                  g_[a].R.transpose() * ((target.r - r0_[a]) - u_[a])));
    } else {
      zeta_[a] = driven_twist(a, Vector3(zeta_[a].head<3>()));  // on DrivenPinManifold
    }
  }
  evaluate(false, &check_);
  auto [worst, worst_node] = scaled_residual(check_);
  int iterations = 0;
  std::string report;
  if (worst > options().tolerance) {
    // Fixed row weights for this solve: the kinetic-energy norm of every
    // node, divided by one global scale ((3.10)'s largest term at the initial
    // guess). Not the per-node scales of (3.10): a node at rest has a scale
    // near 0, and weights spread over 10 orders of magnitude ruin the normal
    // equations (a beam at rest hit at one end did not converge at all).
    // The global scale is (tolerance · largest term): the weighted rows are
    // O(1) at convergence and every Jacobian column's norm is ≫ 1, which
    // Ceres's Jacobi scaling 1/(1 + ‖column‖) needs to normalise it (header,
    // Solver). With 1/largest term alone the piano string's torsion columns
    // had norm ~1e-3, stayed unscaled, and the normal equations lost enough
    // accuracy that Newton stalled at 1.1e-12 (1.4e-13 with this scale).
    double max_mag = 0;
    for (double m : check_.magnitude) max_mag = std::max(max_mag, m);
    for (int a = 0; a < n; ++a)
      weight_[a] = (k_scale_ / std::sqrt(d.node_length(a))).cwiseProduct(row_mask(a)) /
                   ((max_mag > 0 ? max_mag : 1.0) * options().tolerance);
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options_, problem_.get(), &summary);
    iterations = std::max(0, static_cast<int>(summary.iterations.size()) - 1);
    status.solve_seconds = summary.total_time_in_seconds;
    evaluate(false, &check_);
    std::tie(worst, worst_node) = scaled_residual(check_);
    report = std::string(ceres::TerminationTypeToString(summary.termination_type)) + ": " +
             summary.message;
  }
  status.max_iterations = iterations;
  status.max_residual = worst;
  status.worst_node = worst_node;
  // (3.14): above the tolerance, accepted only at the round-off floor of the
  // residual's own evaluation, and only after at least one Newton iteration.
  const bool at_floor = !(worst <= options().tolerance) && iterations > 0 && within_noise();
  if (!(worst <= options().tolerance) && !at_floor) {
    std::ostringstream os;
    os.precision(3);
    os << "energy-momentum solve: node " << worst_node << " relative residual " << worst
       << " > tolerance " << options().tolerance << " after " << iterations
       << " iterations (t = " << t << " s; ceres: " << report << ")";
    status.converged = false;
    status.message = os.str();
    return status;  // state unchanged
  }
  // Commit (3.1)–(3.2) from the terms at the solution (check_).
  for (int a = 0; a < n; ++a) {
    const Se3 step = Map::tau(zeta_[a]);
    // g^{j+1} = g^j τ(ζ): R^{j+1} = R^j R_τ, u^{j+1} = u^j + R^j t_τ.
    // One Newton–Schulz step, R ← ½R(3I − RᵀR), keeps RᵀR = I to rounding:
    // unchecked, the products' rounding random-walks (7e-14 after 1e5 steps)
    // and Rᵀ stops being the inverse that Ad and the momentum map assume.
    const Matrix3 R = g_[a].R * step.R;
    g_next_[a].R = d.support(a) == Support::kClamped
                       ? R
                       : Matrix3(0.5 * R * (3 * Matrix3::Identity() - R.transpose() * R));
    u_[a] += g_[a].R * step.r;
    g_next_[a].r = r0_[a] + u_[a];
    Vector6 p = mu_[a] + dt * check_.load_bar[a];
    if (mass_damping_ != 0)  // (3.12): −Δt c M ζ/Δt
      p -= (mass_damping_ * d.node_length(a) * d.inertia()).cwiseProduct(zeta_[a]);
    if (a > 0) p -= dt * check_.force[a - 1].template tail<6>();
    if (a < n - 1) p -= dt * check_.force[a].template head<6>();
    mu_next_[a] = coadjoint<double>(step, p).cwiseProduct(row_mask(a));
    work_ += check_.load_bar[a].dot(zeta_[a]);
    if (motion_[a]) {
      // (3.13): μ from (3.3); the node lands on its target exactly; the
      // driver's work ΔK_a + (F̄_a − f̄_a)·ζ_a + ΔD_a.
      const Vector6 M = d.node_length(a) * d.inertia();
      mu_next_[a] = 2 * M.cwiseProduct(zeta_[a]) / dt - mu_[a];
      if (d.support(a) == Support::kClamped)
        g_next_[a] = drive_target_[a];
      else
        g_next_[a].r = drive_target_[a].r;
      u_[a] = drive_target_[a].r - r0_[a];
      Vector6 F = Vector6::Zero();
      if (a > 0) F += check_.force[a - 1].template tail<6>();
      if (a < n - 1) F += check_.force[a].template head<6>();
      driver_work_ += 0.5 * (mu_next_[a].dot(mu_next_[a].cwiseQuotient(M)) -
                             mu_[a].dot(mu_[a].cwiseQuotient(M))) +
                      (F - check_.load_bar[a]).dot(zeta_[a]) +
                      mass_damping_ / dt * zeta_[a].dot(M.cwiseProduct(zeta_[a]));
    }
  }
  dissipated_ += check_.dissipation;
  std::swap(g_, g_next_);
  std::swap(mu_, mu_next_);
  potential_ = 0;
  for (int e = 0; e < d.elements(); ++e) {
    frames_[e] = make_frame<Map>(d, e, relative_pose(e), options().dt);
    potential_ += frames_[e].energy_old;
  }
  for (int a = 0; a < n; ++a) {
    xi_[a] = mu_[a].cwiseQuotient(d.node_length(a) * d.inertia());
    zeta_prev2_[a] = zeta_prev_[a];
    zeta_prev_[a] = zeta_[a];
  }
  history_ = std::min<long>(history_ + 1, 2);
  if (d.has_loads())
    for (int a = 0; a < n; ++a) load_now_[a] = d.spatial_load(a, t + dt);
  return status;
}

template <typename Map>
void EnergyMomentumScheme<Map>::prepare_step() {
  const Discretisation& d = discretisation();
  const int n = d.nodes();
  const double t = time(), dt = options().dt;
  // Loads averaged over the step.
  if (d.has_loads())
    for (int a = 0; a < n; ++a) load_mean_[a] = 0.5 * (load_now_[a] + d.spatial_load(a, t + dt));
  for (int a = 0; a < n; ++a) {
    if (!motion_[a]) continue;
    drive_target_[a] = motion_[a]->pose(motion_origin_[a], t + dt);
    drive_d_[a] = g_[a].R.transpose() * ((drive_target_[a].r - r0_[a]) - u_[a]);
  }
}

template <typename Map>
EnergyMomentumAcceptance EnergyMomentumScheme<Map>::acceptance_at(const std::vector<Vector6>& zeta) {
  const int n = discretisation().nodes();
  if (static_cast<int>(zeta.size()) != n)
    throw std::invalid_argument("energy_momentum_acceptance: " + std::to_string(zeta.size()) +
                                " increments for " + std::to_string(n) + " nodes");
  prepare_step();
  const std::vector<Vector6> saved = zeta_;
  for (int a = 0; a < n; ++a) zeta_[a] = zeta[a];  // in place: Ceres holds these addresses
  evaluate(false, &check_);
  EnergyMomentumAcceptance out;
  std::tie(out.scaled_residual, out.worst_node) = scaled_residual(check_);
  out.within_noise = within_noise();
  for (int a = 0; a < n; ++a) zeta_[a] = saved[a];
  return out;
}

template <typename Map>
Diagnostics EnergyMomentumScheme<Map>::diagnostics() const {
  const Discretisation& d = discretisation();
  Diagnostics out;
  out.time = time();
  double K = 0;
  for (int a = 0; a < d.nodes(); ++a)
    K += 0.5 * mu_[a].dot(mu_[a].cwiseQuotient(d.node_length(a) * d.inertia()));
  out.kinetic = K;
  out.potential = potential_;
  out.external_work = work_ + driver_work_;
  out.dissipated = dissipated_;
  out.momentum = spatial_momentum(g_, mu_);
  return out;
}

}  // namespace

template EnergyMomentumElement energy_momentum_element<CayleyMap>(const Discretisation&, int,
                                                                  const Se3&, const Vector6&,
                                                                  const Vector6&);
template EnergyMomentumElement energy_momentum_element<ExpMap>(const Discretisation&, int,
                                                               const Se3&, const Vector6&,
                                                               const Vector6&);
template Vector6 energy_momentum_load<CayleyMap>(const Se3&, const Vector6&, const Vector6&);
template Vector6 energy_momentum_load<ExpMap>(const Se3&, const Vector6&, const Vector6&);

namespace {
template <typename F>
auto with_scheme(Integrator& integrator, F&& f) {
  if (auto* s = dynamic_cast<EnergyMomentumScheme<CayleyMap>*>(&integrator)) return f(*s);
  if (auto* s = dynamic_cast<EnergyMomentumScheme<ExpMap>*>(&integrator)) return f(*s);
  throw std::invalid_argument("not an energy-momentum integrator");
}
}  // namespace

EnergyMomentumAcceptance energy_momentum_acceptance(Integrator& integrator,
                                                    const std::vector<Vector6>& zeta) {
  return with_scheme(integrator, [&](auto& s) { return s.acceptance_at(zeta); });
}

std::vector<Vector6> energy_momentum_increments(Integrator& integrator) {
  return with_scheme(integrator, [](auto& s) { return s.last_increments(); });
}

std::unique_ptr<Integrator> make_energy_momentum_scheme(Discretisation disc,
                                                        const InitialConditions& initial,
                                                        const IntegratorOptions& options) {
  return with_retraction(options.map, [&](auto m) -> std::unique_ptr<Integrator> {
    using Map = decltype(m);
    return std::make_unique<EnergyMomentumScheme<Map>>(std::move(disc), initial, options);
  });
}

}  // namespace liebeam
