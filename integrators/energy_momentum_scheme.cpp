// Energy–momentum scheme: the discrete equations (3.1)–(3.14) of
// energy_momentum_scheme.hpp. The element and node terms and their Jacobians
// are in energy_momentum_element.hpp; each step's system is solved by the
// coupled-scheme solver of coupled_newton.hpp.

#include "integrators/energy_momentum_scheme.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <type_traits>

#include "integrators/coupled_newton.hpp"
#include "integrators/driven_pin.hpp"
#include "integrators/energy_momentum_element.hpp"
#include "integrators/parallel.hpp"

namespace liebeam {

namespace {

using detail::em::ElementFrame;
using detail::em::ElementJacobian;
using detail::em::ElementTerms;
using detail::em::kEps;
using detail::em::Matrix12;
using detail::em::Vector12;

/// Factor of the round-off acceptance (3.14) (header: κ_r).
constexpr double kNoiseFactor = 4;

}  // namespace

template <typename Map>
EnergyMomentumElement energy_momentum_element(const Discretisation& disc, int e, const Se3& h,
                                              const Vector6& zeta_a, const Vector6& zeta_b) {
  const ElementFrame f = detail::em::make_frame<Map>(disc, e, h);
  ElementTerms<double> t;
  detail::em::element_kernel<Map, double>(f, zeta_a, zeta_b, &t, true);
  EnergyMomentumElement out;
  out.force_a = t.force_a;
  out.force_b = t.force_b;
  out.rho = t.rho;
  out.gradient = t.gradient;
  out.B = t.B;
  out.energy_new = t.energy_new;
  out.energy_old = f.energy_old;
  out.c = t.c;
  out.c_simpson = t.c_simpson;
  return out;
}

template <typename Map>
Vector6 energy_momentum_load(const Se3& g, const Vector6& spatial_load, const Vector6& zeta) {
  return detail::em::body_load_bar<Map, double>(g, spatial_load, zeta);
}

// ---------------------------------------------------------------------------

namespace {

template <typename Map>
class EnergyMomentumScheme final : public Integrator, private detail::CoupledSystem {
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
  // Integrator.
  StepStatus do_step(double h) override;
  void refresh_loads() override {
    const Discretisation& d = discretisation();
    d.spatial_loads(time(), load_now_);
  }
  bool supports_subdivision() const override { return true; }
  void save_state() override;
  void restore_state() override;
  /// The Snapshot of save_state, the element frames recomputed from the
  /// poses (the same call that made them: bit for bit).
  void write_state(detail::ByteWriter& out) const override;
  void read_state(detail::ByteReader& in) override;
  void forget_solver_state() override {
    kept_ = -1;
    solver_->invalidate();
  }

  // detail::CoupledSystem: the rows (3.4) in the tangent coordinates u_a of
  // ζ_a = ζ⁰_a ⊞ u_a (free: ζ⁰ + u; pinned: the rotational part; driven pin:
  // (ω⁰ + u_ω, v(ω⁰ + u_ω)) of (3.13); clamped: none).
  int nodes() const override { return discretisation().nodes(); }
  const Vector6& free_components(int a) const override { return free_[a]; }
  void set_point(std::span<const Vector6> u) override;
  bool evaluate(std::span<Vector6> r, detail::BlockTridiagonal* J) override;
  const Vector6& row_weight(int a) const override { return row_weight_[a]; }
  double residual_scale() const override { return residual_scale_; }
  std::pair<double, int> relative_residual() const override { return scaled_residual(current()); }
  bool within_noise() override { return noise_test(); }

  /// Loads averaged over [t, t + h] and the driven ends' targets at t + h.
  void prepare_step(double h);

  /// Node and element terms of (3.4) at ζ = zeta_ (the values; their
  /// Jacobians are in TermJacobians).
  struct Terms {
    std::vector<detail::em::NodeMaps<double>> maps;  ///< τ(ζ_a), τ(ζ_a/2) (and dτ)
    std::vector<Vector6> node;         ///< M ζ/Δt − ½μ − ½Ad_τᵀ(μ + Δt f̄)
    std::vector<Vector12> elem;        ///< ½Δt (Ad_{τ_a}ᵀ F_a, Ad_{τ_b}ᵀ F_b)
    std::vector<Vector6> load_bar;     ///< f̄_a
    std::vector<Vector12> force;       ///< (F_a, F_b) per element
    std::vector<Vector12> rounding;    ///< ½Δt (rounding_a, rounding_b) per element, (3.14)
    std::vector<double> magnitude;     ///< Σ_terms ‖k ⊙ term‖ per node, (3.10)
    /// Per element: ΔΦ_e, its (3.11) dissipation, and its terms' magnitudes
    /// at its two nodes (summed into the totals in element order, so that
    /// the result does not depend on the thread count).
    std::vector<double> elem_energy, elem_dissipation;
    std::vector<Eigen::Vector2d> elem_magnitude;
    /// Driven pin a (3.13): its rows are pin_left·(rows of (3.4)), the
    /// reaction eliminated.
    std::vector<Matrix6> pin_left;
    double delta_energy = 0;           ///< Σ_e Φ_e(ρ) − Φ_e(0)
    double dissipation = 0;            ///< ΔD of (3.11)–(3.12)
  };
  /// The Jacobians of the last evaluation that asked for them (one set,
  /// shared by both Terms buffers: the round-off test (3.14) takes its
  /// magnitudes from a nearby point).
  struct TermJacobians {
    std::vector<Matrix6> node;   ///< ∂(node term)/∂ζ_a
    std::vector<Matrix12> elem;  ///< ∂(elem term)/∂(ζ_a, ζ_b)
    /// Driven pin a: ∂(pin_left r_a)/∂ζ_a at fixed r_a.
    std::vector<Matrix6> pin_extra;
  };
  /// Evaluates the terms at zeta_ into *t and, if asked, their Jacobians into jac_.
  void evaluate_terms(bool jacobians, Terms* t) const;
  /// One element's part of evaluate_terms.
  void element_terms(int e, bool jacobians, Terms* t) const;
  /// Node a's terms of (3.4) into *t (maps, node rows, f̄, magnitude).
  void node_terms(int a, bool jacobians, Terms* t) const;
  /// r_a = node + element contributions (all six rows of (3.4)).
  Vector6 raw_residual(const Terms& t, int a) const;
  /// The rows of node a that are equations (masked; a driven pin's reduced, (3.13)).
  Vector6 residual(const Terms& t, int a) const;
  /// max_a ‖k ⊙ r_a‖ / magnitude_a and its node; (3.10).
  std::pair<double, int> scaled_residual(const Terms& t) const;
  /// Rows of node a that are equations (6, 3 for pinned, 0 for clamped).
  const Vector6& row_mask(int a) const { return rows_[a]; }
  /// The same from the support (fills rows_).
  Vector6 support_rows(int a) const;
  /// The Jacobian of node a's rows (residual()) in ζ_b, b = a−1, a, a+1.
  Matrix6 row_jacobian(const Terms& t, int a, int b) const;
  /// … in the tangent coordinates u_b.
  Matrix6 tangent_jacobian(const Terms& t, int a, int b) const;
  /// All blocks of the tangent Jacobian.
  void assemble(const Terms& t, detail::BlockTridiagonal* J) const;
  /// (3.14) at zeta_ (evaluated into current()).
  bool noise_test();
  /// The terms of the current iterate zeta_ (its last evaluation).
  Terms& current() { return terms_[at_]; }
  const Terms& current() const { return terms_[at_]; }
  // CoupledSystem: the solver's last accepted point, kept in the other
  // buffer so that returning to it needs no evaluation.
  void keep_point() override {
    kept_ = at_;
    kept_zeta_ = zeta_;
  }
  bool restore_point() override {
    if (kept_ < 0) return false;
    zeta_ = kept_zeta_;
    at_ = kept_;
    return true;
  }
  bool driven_pin(int a) const { return driven_pin_[a] != 0; }
  /// (ω, v(ω)) of driven pin a: τ(ζ) lands on its target position.
  Vector6 driven_twist(int a, const Vector3& w) const {
    return detail::driven_pin_unknown<Map>(w, drive_d_[a], 1.0);
  }

  /// Relative pose h_e = g_a⁻¹ g_b from the rotations and the displacements:
  /// Δr = (r0_b − r0_a) + (u_b − u_a), so that its rounding does not grow
  /// with the distance from the origin.
  Se3 relative_pose(int e) const {
    const Vector3 dr = (r0_[e + 1] - r0_[e]) + (u_[e + 1] - u_[e]);
    return Se3(g_[e].R.transpose() * g_[e + 1].R, g_[e].R.transpose() * dr);
  }
  /// (3.11)'s viscosity diag(τ)ℂ/(ℓh) of every frame for steps of size h.
  void set_frame_step(double h);

  std::vector<Se3> g_, g_next_;
  /// Positions r = r0 + u: the state keeps the displacement u from the initial
  /// position r0, so that the rounding of r^{j+1} = r^j + R^j t(ζ) is ε|u|, not
  /// ε|r| (a beam far from the origin).
  std::vector<Vector3> r0_, u_;
  std::vector<Vector6> mu_, mu_next_, xi_;
  std::vector<Vector6> zeta_, zeta0_, zeta_prev_, zeta_prev2_;
  double h_prev_ = 0, h_prev2_ = 0;    ///< sizes of the steps of zeta_prev_, zeta_prev2_
  std::vector<ElementFrame> frames_;
  double frame_h_ = 0;                 ///< h that frames_' viscosity is for
  std::vector<Vector6> load_now_, load_mean_;
  std::vector<Vector6> load_next_;  ///< scratch: the loads at the end of the step being solved
  Vector6 k_scale_ = Vector6::Ones();  ///< 𝕁^{−½}
  /// Two buffers of terms: terms_[at_] is the evaluation at zeta_; while the
  /// solver keeps a point (keep_point), its buffer terms_[kept_] is not
  /// overwritten.
  Terms terms_[2];
  int at_ = 0, kept_ = -1;
  std::vector<Vector6> kept_zeta_;
  mutable TermJacobians jac_;
  mutable bool jacobian_available_ = false;  ///< jac_ holds Jacobian blocks (of some point)
  std::vector<Vector6> ulp_;           ///< (3.14): one rounding of the state per node
  std::vector<Vector6> rows_;         ///< row_mask per node
  std::vector<char> driven_pin_;      ///< driven_pin per node
  std::vector<Vector6> free_, row_weight_;  ///< tangent components; 𝕁^{−½}/√m_a on the rows
  std::vector<Eigen::Vector2d> weight_max_;  ///< max of row_weight_'s rotational, translational parts
  std::vector<Vector6> mass_;                ///< M_a = m_a 𝕁
  double residual_scale_ = 1;
  bool scale_pending_ = false;         ///< residual_scale_ from the next evaluate()
  double h_ = 0;                       ///< size of the step being solved
  double potential_ = 0, work_ = 0, dissipated_ = 0;
  double mass_damping_ = 0;            ///< c of (3.12)
  long history_ = 0;                   ///< previous increments available (0, 1, 2)
  /// Driven ends (3.13): the motion of node a (null if none), its initial
  /// pose g₀, its target g(t_{j+1}); a driven pin's d = (R^j)ᵀ(r(t_{j+1}) − r^j).
  std::vector<const EndMotion*> motion_;
  std::vector<Se3> motion_origin_, drive_target_;
  std::vector<Vector3> drive_d_;
  double driver_work_ = 0;
  int threads_ = 1;                    ///< element-loop threads (parallel.hpp)

  /// What save_state keeps (a subdivided step that fails is rolled back).
  struct Snapshot {
    std::vector<Se3> g;
    std::vector<Vector3> u;
    std::vector<Vector6> mu, xi, zeta_prev, zeta_prev2, load_now;
    std::vector<ElementFrame> frames;
    double h_prev, h_prev2, frame_h, potential, work, dissipated, driver_work;
    long history;
  };
  std::optional<Snapshot> snapshot_;

  std::unique_ptr<detail::CoupledSolver> solver_;
};

template <typename Map>
EnergyMomentumScheme<Map>::EnergyMomentumScheme(Discretisation disc,
                                                const InitialConditions& initial,
                                                IntegratorOptions options)
    : Integrator(std::move(disc), options) {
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
    if (d.support(a) == Support::kPinned) linear(xi_[a]).setZero();
    // (3.13): a driven end starts at g(0) with the driver's mean velocity
    // over the first step (as the explicit scheme; a pin's rotation stays free).
    if ((motion_[a] = d.model().motion(a)) != nullptr) {
      g_[a] = motion_[a]->pose(motion_origin_[a], 0.0);
      const Se3 next = motion_[a]->pose(motion_origin_[a], options.dt);
      if (d.support(a) == Support::kClamped)
        xi_[a] = Map::tau_inv(Se3(g_[a].inverse() * next)) / options.dt;
      else
        linear(xi_[a]) = g_[a].R.transpose() * (next.r - g_[a].r) / options.dt;
    }
    mu_[a] = d.node_length(a) * d.inertia().cwiseProduct(xi_[a]);
  }
  g_next_ = g_;
  for (const Se3& g : g_) r0_.push_back(g.r);
  u_.assign(n, Vector3::Zero());
  mu_next_ = mu_;
  zeta_.assign(n, Vector6::Zero());
  zeta0_ = zeta_prev_ = zeta_prev2_ = zeta_;
  ulp_.assign(n, Vector6::Zero());
  k_scale_ = d.inertia().cwiseSqrt().cwiseInverse();
  mass_damping_ = d.model().damping.mass_proportional;
  threads_ = detail::element_threads(options.threads, d.elements());
  free_.resize(n);
  row_weight_.resize(n);
  weight_max_.resize(n);
  mass_.resize(n);
  for (int a = 0; a < n; ++a) {
    rows_.push_back(support_rows(a));
    driven_pin_.push_back(motion_[a] && d.support(a) == Support::kPinned);
    // Tangent coordinates: a driven pin's unknown is its ω; a clamp has none.
    free_[a] = d.support(a) == Support::kClamped ? Vector6::Zero() : row_mask(a);
    // The kinetic-energy norm of node a's rows, 𝕁^{−½}/√m_a.
    row_weight_[a] = (k_scale_ / std::sqrt(d.node_length(a))).cwiseProduct(row_mask(a));
    weight_max_[a] << angular(row_weight_[a]).maxCoeff(), linear(row_weight_[a]).maxCoeff();
    mass_[a] = d.node_length(a) * d.inertia();
  }
  frames_.resize(d.elements());
  potential_ = 0;
  frame_h_ = options.dt;
  for (int e = 0; e < d.elements(); ++e) {
    frames_[e] = detail::em::make_frame<Map>(d, e, relative_pose(e), frame_h_);
    potential_ += frames_[e].energy_old;
  }
  load_now_.assign(n, Vector6::Zero());
  load_mean_.assign(n, Vector6::Zero());
  load_next_.assign(n, Vector6::Zero());
  d.spatial_loads(0.0, load_now_);
  jac_.node.assign(n, Matrix6::Zero());
  jac_.elem.assign(d.elements(), Matrix12::Zero());
  jac_.pin_extra.assign(n, Matrix6::Zero());
  kept_zeta_ = zeta_;
  for (Terms* t : {&terms_[0], &terms_[1]}) {
    t->maps.resize(n);
    t->pin_left.assign(n, Matrix6::Identity());
    t->node.assign(n, Vector6::Zero());
    t->elem.assign(d.elements(), Vector12::Zero());
    t->load_bar.assign(n, Vector6::Zero());
    t->force.assign(d.elements(), Vector12::Zero());
    t->rounding.assign(d.elements(), Vector12::Zero());
    t->magnitude.assign(n, 0.0);
    t->elem_energy.assign(d.elements(), 0.0);
    t->elem_dissipation.assign(d.elements(), 0.0);
    t->elem_magnitude.assign(d.elements(), Eigen::Vector2d::Zero());
  }
  solver_ = detail::make_coupled_solver(options.solver, *this);
}

template <typename Map>
Vector6 EnergyMomentumScheme<Map>::support_rows(int a) const {
  switch (discretisation().support(a)) {
    case Support::kClamped: return Vector6::Zero();
    case Support::kPinned: return (Vector6() << 1, 1, 1, 0, 0, 0).finished();
    case Support::kFree: break;
  }
  return Vector6::Ones();
}

template <typename Map>
void EnergyMomentumScheme<Map>::set_frame_step(double h) {
  if (h == frame_h_) return;
  const Discretisation& d = discretisation();
  const Vector6& kv = d.model().damping.kelvin_voigt;
  for (ElementFrame& f : frames_)
    if (f.viscous) f.viscosity = kv.cwiseProduct(f.stiffness) / (f.ell * h);
  frame_h_ = h;
}

template <typename Map>
LIEBEAM_FLATTEN void EnergyMomentumScheme<Map>::element_terms(int e, bool jacobians, Terms* t) const {
  const double dt = h_;
  const ElementFrame& f = frames_[e];
  ElementTerms<double> out;
  ElementJacobian jac;
  const detail::em::NodeMaps<double>& ma = t->maps[e];
  const detail::em::NodeMaps<double>& mb = t->maps[e + 1];
  detail::em::element_kernel_inlined<Map>(f, zeta_[e], zeta_[e + 1], ma, mb, &out, false,
                                          jacobians ? &jac : nullptr);
  const Se3& ta = ma.tau;
  const Se3& tb = mb.tau;
  t->elem[e].template head<6>() = 0.5 * dt * coadjoint<double>(ta, out.force_a);
  t->elem[e].template tail<6>() = 0.5 * dt * coadjoint<double>(tb, out.force_b);
  if (jacobians) {
    // ½Δt Ad_τᵀ F: δ = ½Δt Ad_τᵀ (δF + F̃ dτ δζ) (energy_momentum_element.hpp).
    Eigen::Matrix<double, 6, 12> Ja = jac.force_a, Jb = jac.force_b;
    Ja.leftCols<6>() += detail::em::coadjoint_matrix(out.force_a) * ma.dtau;
    Jb.rightCols<6>() += detail::em::coadjoint_matrix(out.force_b) * mb.dtau;
    jac_.elem[e].template topRows<6>() = (0.5 * dt) * (ta.Ad().transpose() * Ja);
    jac_.elem[e].template bottomRows<6>() = (0.5 * dt) * (tb.Ad().transpose() * Jb);
  }
  t->force[e].template head<6>() = out.force_a;
  t->force[e].template tail<6>() = out.force_b;
  t->elem_energy[e] = out.energy_new - f.energy_old;
  t->rounding[e] << 0.5 * dt * out.rounding_a, 0.5 * dt * out.rounding_b;
  t->elem_dissipation[e] = out.dissipation;
  // (3.10): an element's rows round at the size of the terms inside them:
  // the rotational rows carry r × F products with |r| ~ ℓ + |h.r|.
  auto term_magnitude = [&](int a, const Vector6& F) {
    const Eigen::Vector2d& km = weight_max_[a];
    const double fw = angular(F).norm(), fv = linear(F).norm();
    return 0.5 * dt * (km[0] * (fw + 3 * (f.ell + f.hr_norm) * fv) + km[1] * fv);
  };
  t->elem_magnitude[e] << term_magnitude(e, out.force_a), term_magnitude(e + 1, out.force_b);
}

template <typename Map>
LIEBEAM_FLATTEN void EnergyMomentumScheme<Map>::node_terms(int a, bool jacobians, Terms* t) const {
  const double dt = h_;
  const double c = mass_damping_;
  const Vector6& M = mass_[a];
  const Vector6& ks = row_weight_[a];
  detail::em::node_maps<Map, double>(zeta_[a], jacobians, &t->maps[a]);
  t->node[a] = detail::em::node_residual<Map, double>(zeta_[a], t->maps[a], M, mu_[a], g_[a],
                                                      load_mean_[a], dt, c, &t->load_bar[a],
                                                      jacobians ? &jac_.node[a] : nullptr);
  t->magnitude[a] = c != 0 ? 0.5 * c * ks.cwiseProduct(Vector6(M.cwiseProduct(zeta_[a]))).norm() : 0;
  t->magnitude[a] += ks.cwiseProduct(Vector6((M / dt).cwiseProduct(zeta_[a]))).norm() +
                     ks.cwiseProduct(mu_[a]).norm() +
                     0.5 * dt * ks.cwiseProduct(t->load_bar[a]).norm();
}

template <typename Map>
void EnergyMomentumScheme<Map>::evaluate_terms(bool jacobians, Terms* t) const {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  const double dt = h_;
  const double c = mass_damping_;
  for (int a = 0; a < n; ++a) node_terms(a, jacobians, t);
  detail::parallel_for(threads_, N, [&](int e) { element_terms(e, jacobians, t); });
  if (jacobians) jacobian_available_ = true;
  t->delta_energy = 0;
  t->dissipation = 0;
  for (int e = 0; e < N; ++e) {
    t->delta_energy += t->elem_energy[e];
    t->dissipation += t->elem_dissipation[e];
    t->magnitude[e] += t->elem_magnitude[e][0];
    t->magnitude[e + 1] += t->elem_magnitude[e][1];
  }
  if (c != 0)
    for (int a = 0; a < n; ++a)
      t->dissipation += c / dt * zeta_[a].dot(mass_[a].cwiseProduct(zeta_[a]));  // (3.12)
  // (3.13) driven pins: the reaction F = (2/Δt) R_τ r_v is eliminated from
  // the rotational rows, r_ω − X r_v = 0 with X r_v = R_τᵀ((s − t) × R_τ r_v).
  for (int a = 0; a < n; ++a) {
    if (!driven_pin(a)) continue;
    const Vector6 r = raw_residual(*t, a);
    Matrix6 L = Matrix6::Identity();
    for (int i = 0; i < 3; ++i)
      L.template block<3, 1>(0, 3 + i) =
          -detail::em::pin_arm_times<Map, double>(zeta_[a], Vector3(Vector3::Unit(i)));
    L.template bottomRows<3>().setZero();
    t->pin_left[a] = L;
    if (jacobians) {
      jac_.pin_extra[a].setZero();
      jac_.pin_extra[a].template topRows<3>() =
          -detail::em::pin_arm_jacobian<Map>(zeta_[a], Vector3(linear(r)));
    }
    // (3.10) for these rows: the translational terms times the arm |s − t|.
    const double m = d.node_length(a);
    const Vector6 M = m * d.inertia();
    const double ks = angular(k_scale_).maxCoeff() / std::sqrt(m);
    double terms = linear((M / dt).cwiseProduct(zeta_[a])).norm() + linear(mu_[a]).norm() +
                   0.5 * dt * linear(t->load_bar[a]).norm();
    if (a > 0) terms += 0.5 * dt * linear(t->force[a - 1]).norm();
    if (a < N) terms += 0.5 * dt * t->force[a].template segment<3>(3).norm();
    const Vector3 arm = detail::em::load_arm<Map, double>(zeta_[a]) - Map::tau(zeta_[a]).r;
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
    J = jac_.node[a];
    if (a > 0) J += jac_.elem[a - 1].template block<6, 6>(6, 6);
    if (a < static_cast<int>(t.elem.size())) J += jac_.elem[a].template block<6, 6>(0, 0);
  } else if (b == a - 1) {
    J = jac_.elem[a - 1].template block<6, 6>(6, 0);
  } else {
    J = jac_.elem[a].template block<6, 6>(0, 6);
  }
  if (driven_pin(a)) {
    J = t.pin_left[a] * J;
    if (b == a) J += jac_.pin_extra[a];
  }
  return J;
}

template <typename Map>
Matrix6 EnergyMomentumScheme<Map>::tangent_jacobian(const Terms& t, int a, int b) const {
  const Vector6 rows = row_mask(a);
  const Matrix6 J = rows.asDiagonal() * row_jacobian(t, a, b);
  if (driven_pin(b)) {
    // ζ_b = (ω, v(ω)): columns chained with [I; ∂v/∂ω] (driven_pin.hpp, h = 1).
    return detail::driven_pin_columns(
        J, detail::translation_inverse_jacobian<Map>(Vector3(angular(zeta_[b])), drive_d_[b]));
  }
  return J * free_[b].asDiagonal();
}

template <typename Map>
void EnergyMomentumScheme<Map>::assemble(const Terms& t, detail::BlockTridiagonal* J) const {
  const int n = nodes();
  for (int a = 0; a < n; ++a) {
    J->diag[a] = tangent_jacobian(t, a, a);
    if (a > 0) J->lower[a] = tangent_jacobian(t, a, a - 1);
    if (a + 1 < n) J->upper[a] = tangent_jacobian(t, a, a + 1);
  }
}

template <typename Map>
void EnergyMomentumScheme<Map>::set_point(std::span<const Vector6> u) {
  const Discretisation& d = discretisation();
  for (int a = 0; a < d.nodes(); ++a) {
    if (d.support(a) == Support::kClamped)
      zeta_[a] = zeta0_[a];
    else if (driven_pin(a))
      zeta_[a] = driven_twist(a, Vector3(angular(zeta0_[a]) + angular(u[a])));
    else
      zeta_[a] = zeta0_[a] + u[a].cwiseProduct(free_[a]);
  }
}

template <typename Map>
bool EnergyMomentumScheme<Map>::evaluate(std::span<Vector6> r, detail::BlockTridiagonal* J) {
  // Into the buffer that does not hold the kept point.
  if (at_ == kept_) at_ = 1 - at_;
  evaluate_terms(J != nullptr, &current());
  const Terms& check = current();
  if (scale_pending_) {
    // The rows' global scale for this solve: (3.10)'s largest term at the
    // initial guess (Ceres's row scaling; fixed per solve).
    residual_scale_ = 0;
    for (double m : check.magnitude) residual_scale_ = std::max(residual_scale_, m);
    if (!(residual_scale_ > 0)) residual_scale_ = 1;
    scale_pending_ = false;
  }
  bool finite = true;
  for (int a = 0; a < nodes(); ++a) {
    r[a] = residual(check, a);
    finite = finite && r[a].allFinite();
  }
  if (J) {
    assemble(check, J);
    for (int a = 0; a < nodes() && finite; ++a)
      finite = J->diag[a].allFinite() && J->lower[a].allFinite() && J->upper[a].allFinite();
  }
  return finite;
}

template <typename Map>
bool EnergyMomentumScheme<Map>::noise_test() {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  // The values at zeta_ are in current(); the Jacobian blocks are those of the
  // last Jacobian evaluation (this point or a nearby one: they enter only
  // as magnitudes), evaluated here if there has been none.
  if (!jacobian_available_) evaluate_terms(true, &current());
  const Terms& t = current();
  double max_mag = 0;
  for (double m : t.magnitude) max_mag = std::max(max_mag, m);
  // ulp_b: one rounding of ζ_b, ε(|ζ_b,i| + |ζ_b|), plus that of the relative
  // poses it acts through, ε(ℓ + |h.r|) in the W-norm (rounding h is a
  // perturbation of ζ_b of that size, see ν under (3.8)).
  for (int b = 0; b < n; ++b) {
    double ell = 0, hr = 0;
    for (int e : {b - 1, b})
      if (e >= 0 && e < N) {
        ell = std::max(ell, frames_[e].ell);
        hr = std::max(hr, frames_[e].hr_norm);
      }
    const double pose = kEps * (ell + hr);
    ulp_[b] = kEps * (zeta_[b].cwiseAbs().array() + zeta_[b].norm()).matrix();
    angular(ulp_[b]).array() += pose / ell;
    linear(ulp_[b]).array() += pose;
  }
  for (int a = 0; a < n; ++a) {
    if (d.support(a) == Support::kClamped) continue;
    Vector6 change = Vector6::Zero();
    for (int b = std::max(0, a - 1); b <= std::min(N, a + 1); ++b)
      change += row_jacobian(t, a, b).cwiseAbs() * ulp_[b];
    const Vector6 ks = (k_scale_ / std::sqrt(d.node_length(a))).cwiseProduct(row_mask(a));
    Vector6 rounding = Vector6::Zero();
    if (a > 0) rounding += t.rounding[a - 1].template tail<6>();
    if (a < N) rounding += t.rounding[a].template head<6>();
    const double noise = ks.cwiseProduct(change).norm() + ks.cwiseProduct(rounding).norm();
    const double s = std::max(t.magnitude[a], 0.1 * max_mag);
    const double r = ks.cwiseProduct(residual(t, a)).norm();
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
    const double r = row_weight_[a].cwiseProduct(residual(t, a)).norm();
    const double e = s > 0 ? r / s : r;
    if (!(e <= worst)) {  // also catches NaN
      worst = std::isfinite(e) ? e : std::numeric_limits<double>::infinity();
      worst_node = a;
    }
  }
  return {worst, worst_node};
}

template <typename Map>
StepStatus EnergyMomentumScheme<Map>::do_step(double h) {
  const Discretisation& d = discretisation();
  const int n = d.nodes();
  const double t = time();
  if (h != h_) solver_->invalidate();  // M/h changes the Jacobian
  h_ = h;
  prepare_step(h);
  set_frame_step(h);
  // Initial guess: the previous increments extrapolated linearly in time
  // (ξ = ζ/h at the steps' midpoints; 2ζ^{j−1} − ζ^{j−2} for equal steps).
  for (int a = 0; a < n; ++a) {
    if (history_ >= 2 && h == h_prev_ && h == h_prev2_) {
      zeta0_[a] = 2 * zeta_prev_[a] - zeta_prev2_[a];
    } else if (history_ >= 2) {
      const Vector6 x1 = zeta_prev_[a] / h_prev_, x2 = zeta_prev2_[a] / h_prev2_;
      zeta0_[a] = h * (x1 + (x1 - x2) * ((h_prev_ + h) / (h_prev_ + h_prev2_)));
    } else if (history_ == 1) {
      zeta0_[a] = zeta_prev_[a] * (h / h_prev_);
    } else {
      zeta0_[a] = h * (mu_[a].cwiseQuotient(d.node_length(a) * d.inertia()));
    }
    if (!motion_[a]) {
      zeta0_[a] = zeta0_[a].cwiseProduct(row_mask(a));
    } else if (d.support(a) == Support::kClamped) {
      // (3.13): a driven clamp's increment is known.
      const Se3& target = drive_target_[a];
      zeta0_[a] = Map::tau_inv(Se3(g_[a].R.transpose() * target.R,
                                   g_[a].R.transpose() * ((target.r - r0_[a]) - u_[a])));
    } else {
      zeta0_[a] = driven_twist(a, Vector3(angular(zeta0_[a])));
    }
    zeta_[a] = zeta0_[a];
  }
  scale_pending_ = true;  // residual_scale() from the solve's first evaluation
  kept_ = -1;
  StepStatus status =
      detail::solve_time_step(*solver_, *this, options(), 1, 8 * kEps, "energy-momentum", t, h);
  if (!status.converged) return status;  // state unchanged
  // Commit (3.1)–(3.2) from the terms at the solution (current(): the solver
  // leaves the system evaluated at its final iterate).
  const Terms& solution = current();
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
    Vector6 p = mu_[a] + h * solution.load_bar[a];
    if (mass_damping_ != 0)  // (3.12): −Δt c M ζ/Δt
      p -= (mass_damping_ * d.node_length(a) * d.inertia()).cwiseProduct(zeta_[a]);
    if (a > 0) p -= h * solution.force[a - 1].template tail<6>();
    if (a < n - 1) p -= h * solution.force[a].template head<6>();
    mu_next_[a] = coadjoint<double>(step, p).cwiseProduct(row_mask(a));
    work_ += solution.load_bar[a].dot(zeta_[a]);
    if (motion_[a]) {
      // (3.13): μ from (3.3); the node lands on its target exactly; the
      // driver's work ΔK_a + (F̄_a − f̄_a)·ζ_a + ΔD_a.
      const Vector6 M = d.node_length(a) * d.inertia();
      mu_next_[a] = 2 * M.cwiseProduct(zeta_[a]) / h - mu_[a];
      if (d.support(a) == Support::kClamped)
        g_next_[a] = drive_target_[a];
      else
        g_next_[a].r = drive_target_[a].r;
      u_[a] = drive_target_[a].r - r0_[a];
      Vector6 F = Vector6::Zero();
      if (a > 0) F += solution.force[a - 1].template tail<6>();
      if (a < n - 1) F += solution.force[a].template head<6>();
      driver_work_ += 0.5 * (mu_next_[a].dot(mu_next_[a].cwiseQuotient(M)) -
                             mu_[a].dot(mu_[a].cwiseQuotient(M))) +
                      (F - solution.load_bar[a]).dot(zeta_[a]) +
                      mass_damping_ / h * zeta_[a].dot(M.cwiseProduct(zeta_[a]));
    }
  }
  dissipated_ += solution.dissipation;
  std::swap(g_, g_next_);
  std::swap(mu_, mu_next_);
  potential_ = 0;
  for (int e = 0; e < d.elements(); ++e) {
    frames_[e] = detail::em::make_frame<Map>(d, e, relative_pose(e), h);
    potential_ += frames_[e].energy_old;
  }
  frame_h_ = h;
  for (int a = 0; a < n; ++a) {
    xi_[a] = mu_[a].cwiseQuotient(d.node_length(a) * d.inertia());
    zeta_prev2_[a] = zeta_prev_[a];
    zeta_prev_[a] = zeta_[a];
  }
  h_prev2_ = h_prev_;
  h_prev_ = h;
  history_ = std::min<long>(history_ + 1, 2);
  if (d.has_loads()) std::swap(load_now_, load_next_);  // loads at t + h, from prepare_step
  return status;
}

template <typename Map>
void EnergyMomentumScheme<Map>::prepare_step(double h) {
  const Discretisation& d = discretisation();
  const int n = d.nodes();
  const double t = time();
  // Loads averaged over the step.
  if (d.has_loads()) {
    d.spatial_loads(t + h, load_next_);
    for (int a = 0; a < n; ++a) load_mean_[a] = 0.5 * (load_now_[a] + load_next_[a]);
  }
  for (int a = 0; a < n; ++a) {
    if (!motion_[a]) continue;
    drive_target_[a] = motion_[a]->pose(motion_origin_[a], t + h);
    drive_d_[a] = g_[a].R.transpose() * ((drive_target_[a].r - r0_[a]) - u_[a]);
  }
}

template <typename Map>
void EnergyMomentumScheme<Map>::save_state() {
  snapshot_ = Snapshot{g_,        u_,           mu_,      xi_,      zeta_prev_, zeta_prev2_,
                       load_now_, frames_,      h_prev_,  h_prev2_, frame_h_,   potential_,
                       work_,     dissipated_,  driver_work_, history_};
}

template <typename Map>
void EnergyMomentumScheme<Map>::restore_state() {
  if (!snapshot_) return;
  Snapshot& s = *snapshot_;
  g_ = s.g;
  u_ = s.u;
  mu_ = s.mu;
  xi_ = s.xi;
  zeta_prev_ = s.zeta_prev;
  zeta_prev2_ = s.zeta_prev2;
  load_now_ = s.load_now;
  frames_ = s.frames;
  h_prev_ = s.h_prev;
  h_prev2_ = s.h_prev2;
  frame_h_ = s.frame_h;
  potential_ = s.potential;
  work_ = s.work;
  dissipated_ = s.dissipated;
  driver_work_ = s.driver_work;
  history_ = s.history;
  kept_ = -1;
  solver_->invalidate();
}

template <typename Map>
void EnergyMomentumScheme<Map>::write_state(detail::ByteWriter& out) const {
  out.put(g_);
  out.put(u_);
  out.put(mu_);
  out.put(xi_);
  out.put(zeta_prev_);
  out.put(zeta_prev2_);
  out.put(load_now_);
  for (double x : {h_prev_, h_prev2_, frame_h_, potential_, work_, dissipated_, driver_work_})
    out.put(x);
  out.put(static_cast<std::int64_t>(history_));
}

template <typename Map>
void EnergyMomentumScheme<Map>::read_state(detail::ByteReader& in) {
  in.get(&g_);
  in.get(&u_);
  in.get(&mu_);
  in.get(&xi_);
  in.get(&zeta_prev_);
  in.get(&zeta_prev2_);
  in.get(&load_now_);
  for (double* x : {&h_prev_, &h_prev2_, &frame_h_, &potential_, &work_, &dissipated_, &driver_work_})
    in.get(x);
  std::int64_t history = 0;
  in.get(&history);
  history_ = history;
  const Discretisation& d = discretisation();
  for (int e = 0; e < d.elements(); ++e)
    frames_[e] = detail::em::make_frame<Map>(d, e, relative_pose(e), frame_h_);
  forget_solver_state();
}

template <typename Map>
EnergyMomentumAcceptance EnergyMomentumScheme<Map>::acceptance_at(const std::vector<Vector6>& zeta) {
  const int n = discretisation().nodes();
  if (static_cast<int>(zeta.size()) != n)
    throw std::invalid_argument("energy_momentum_acceptance: " + std::to_string(zeta.size()) +
                                " increments for " + std::to_string(n) + " nodes");
  h_ = options().dt;
  prepare_step(h_);
  set_frame_step(h_);
  const std::vector<Vector6> saved = zeta_;
  zeta_ = zeta;
  kept_ = -1;
  evaluate_terms(false, &current());
  EnergyMomentumAcceptance out;
  std::tie(out.scaled_residual, out.worst_node) = scaled_residual(current());
  out.within_noise = noise_test();
  zeta_ = saved;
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
