// Implicit average-strain Lie-group variational integrator: the discrete
// Euler–Poincaré equations (3.2)–(3.4) of implicit_scheme.hpp, all nodes
// solved together by Ceres.

#include "integrators/implicit_scheme.hpp"

#include <malloc.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <type_traits>

#include "integrators/driven_pin.hpp"
#include "integrators/explicit_scheme.hpp"

namespace liebeam {

namespace {

/// Ceres allocates its workspace on every Solve; glibc would serve the larger
/// blocks by mmap/munmap each time. Once per process.
void tune_malloc_once() {
  static std::once_flag flag;
  std::call_once(flag, [] {
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
    mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  });
}

/// Which components of a node's ξ are unknown (and which rows of (3.2) kept).
Vector6 support_mask(Support s) {
  switch (s) {
    case Support::kClamped: return Vector6::Zero();
    case Support::kPinned: return (Vector6() << 1, 1, 1, 0, 0, 0).finished();
    case Support::kFree: break;
  }
  return Vector6::Ones();
}

using detail::translation_inverse;

}  // namespace

template <typename Map>
struct ImplicitScheme<Map>::ElementTerms {
  Vector6 sigma, magnitude;
  Matrix6 Da, Db;
};

/// Before Ceres evaluates the residual blocks at a point (written to unknown_
/// first), every element's terms there.
template <typename Map>
class ImplicitScheme<Map>::Prepare final : public ceres::EvaluationCallback {
 public:
  explicit Prepare(ImplicitScheme* scheme) : scheme_(scheme) {}
  void PrepareForEvaluation(bool evaluate_jacobians, bool) override {
    const auto& u = scheme_->unknown_;
    for (std::size_t e = 0; e < scheme_->element_terms_.size(); ++e)
      scheme_->element_terms(static_cast<int>(e), u[e], u[e + 1], evaluate_jacobians,
                             &scheme_->element_terms_[e]);
  }

 private:
  ImplicitScheme* scheme_;
};

template <typename Map>
Vector6 ImplicitScheme<Map>::driven_twist(int a, const Vector3& w) const {
  return detail::driven_pin_unknown<Map>(w, drive_d_[a], options().dt);
}

template <typename Map>
Vector6 ImplicitScheme<Map>::column_mask(int b) const {
  const Discretisation& d = discretisation();
  if (d.support(b) == Support::kPinned && d.model().motion(b)) return Vector6::Ones();
  return support_mask(d.support(b));
}

/// The rows of node a, weighted by 𝕁^{−½}/m_a (the kinetic-energy norm: the
/// weights do not change the Newton step of the square system, only the
/// conditioning of Ceres' normal equations; weighting by the stopping test's
/// per-node scales instead made them ill-conditioned on a stiff wire, Newton
/// then converging only linearly), and their blocks in ξ_{a−1}, ξ_a, ξ_{a+1}.
/// An end node's missing neighbour is the constant zero_ block.
template <typename Map>
class ImplicitScheme<Map>::NodeCost final : public ceres::SizedCostFunction<6, 6, 6, 6> {
 public:
  NodeCost(const ImplicitScheme* scheme, int a) : scheme_(scheme), a_(a) {}

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Vector6> xl(parameters[0]), x(parameters[1]), xr(parameters[2]);
    std::array<Matrix6, 3> J;
    double scale = 0;
    const int N = static_cast<int>(scheme_->element_terms_.size());
    const Vector6 r = scheme_->node_residual(
        a_, scheme_->known_[a_], scheme_->known_scale_[a_], xl, x, xr, jacobians ? &scale : nullptr,
        jacobians ? &J : nullptr, nullptr, a_ > 0 ? &scheme_->element_terms_[a_ - 1] : nullptr,
        a_ < N ? &scheme_->element_terms_[a_] : nullptr);
    // With the Jacobian Ceres is at an accepted iterate: keep the stopping
    // test's value there (Stop then needs no residual pass of its own).
    if (jacobians) scheme_->node_rel_[a_] = scheme_->node_relative(r, scale);
    Eigen::Map<Vector6> res(residuals);
    const Vector6& weight = scheme_->weight_[a_];
    res = weight.cwiseProduct(r);
    bool finite = r.allFinite();
    if (jacobians) {
      for (int k = 0; k < 3; ++k) {
        if (!jacobians[k]) continue;
        Eigen::Map<Eigen::Matrix<double, 6, 6, Eigen::RowMajor>> block(jacobians[k]);
        block = weight.asDiagonal() * J[k];
        finite = finite && J[k].allFinite();
      }
    }
    return finite;
  }

 private:
  const ImplicitScheme* scheme_;
  int a_;
};

/// Ends the Ceres solve (whose own tolerances are off) once the scaled
/// residual of the header is ≤ tolerance and Newton has reached round-off:
/// either it is ≤ tolerance/100, or the last iteration reduced it by less than
/// 10× (the floor). Quadratic convergence makes the extra iteration this
/// sometimes costs cheap, and the momentum map then drifts by round-off only.
/// Reads the per-node values NodeCost stored at Ceres' Jacobian evaluation of
/// the current iterate (the state Ceres writes back every iteration).
template <typename Map>
class ImplicitScheme<Map>::Stop final : public ceres::IterationCallback {
 public:
  explicit Stop(ImplicitScheme* scheme) : scheme_(scheme) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& it) override {
    if (it.iteration == 0) previous_ = std::numeric_limits<double>::infinity();
    rel_ = scheme_->evaluated_relative_residual(&worst_);
    const double tol = scheme_->options().tolerance;
    const bool stalled = it.iteration > 0 && rel_ > 0.1 * previous_;
    previous_ = rel_;
    if (stalled && rel_ > tol && scheme_->within_noise()) return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    return done(rel_, tol, stalled) ? ceres::SOLVER_TERMINATE_SUCCESSFULLY : ceres::SOLVER_CONTINUE;
  }
  static bool done(double rel, double tol, bool stalled) {
    return rel <= 0.01 * tol || (rel <= tol && stalled);
  }
  /// The relative residual and worst node at the last callback's iterate.
  double rel() const { return rel_; }
  int worst() const { return worst_; }

 private:
  ImplicitScheme* scheme_;
  double previous_ = std::numeric_limits<double>::infinity();
  double rel_ = std::numeric_limits<double>::infinity();
  int worst_ = -1;
};

template <typename Map>
ImplicitScheme<Map>::ImplicitScheme(Discretisation disc, const InitialConditions& initial,
                                    IntegratorOptions options)
    : Integrator(std::move(disc), options) {
  tune_malloc_once();
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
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
  weight_.assign(n, Vector6::Zero());
  node_rel_.assign(n, 0.0);  // clamped nodes have no rows: 0
  for (int a = 0; a < n; ++a)  // the kinetic-energy row weights 𝕁^{−½}/m_a (NodeCost)
    weight_[a] = inv_sqrt_inertia_.cwiseProduct(support_mask(d.support(a))) / d.node_length(a);
  h_.resize(N);
  ell_eta_.resize(N);
  A_.resize(N);
  B_.resize(N);
  stress_mid_.assign(N, Vector6::Zero());
  stress_mag_.assign(N, Vector6::Zero());
  strain_rate_.assign(N, Vector6::Zero());
  const Damping& damping = d.model().damping;
  viscous_ = damping.kelvin_voigt.cwiseProduct(d.stiffness());
  damped_ = !damping.kelvin_voigt.isZero();
  mass_damping_ = damping.mass_proportional;
  update_strains();
  potential_ = d.stored_energy(g_);
  load_.assign(n, Vector6::Zero());
  for (int a = 0; a < n; ++a) load_[a] = d.spatial_load(a, 0.0);

  // Prescribed end motion: g(t) = EndMotion::pose(g(0), t).
  initial_pose_ = g_;
  drive_d_.assign(n, Vector3::Zero());
  drive_target_ = g_;

  // One Ceres problem for the whole run.
  unknown_ = xi_;
  element_terms_.resize(N);
  prepare_ = std::make_unique<Prepare>(this);
  ceres::Problem::Options po;
  po.enable_fast_removal = false;
  po.evaluation_callback = prepare_.get();
  problem_ = std::make_unique<ceres::Problem>(po);
  problem_->AddParameterBlock(zero_.data(), 6);
  problem_->SetParameterBlockConstant(zero_.data());
  for (int a = 0; a < n; ++a) {
    problem_->AddParameterBlock(unknown_[a].data(), 6);
    if (d.support(a) == Support::kClamped) problem_->SetParameterBlockConstant(unknown_[a].data());
    if (d.support(a) == Support::kPinned) {
      if (d.model().motion(a))
        problem_->SetManifold(unknown_[a].data(),
                              new detail::DrivenPinManifold<Map>(&drive_d_[a], this->options().dt));
      else
        problem_->SetManifold(unknown_[a].data(), new ceres::SubsetManifold(6, {3, 4, 5}));
    }
  }
  for (int a = 0; a < n; ++a) {
    if (d.support(a) == Support::kClamped) continue;  // no rows
    double* left = a > 0 ? unknown_[a - 1].data() : zero_.data();
    double* right = a < N ? unknown_[a + 1].data() : zero_.data();
    problem_->AddResidualBlock(new NodeCost(this, a), nullptr, left, unknown_[a].data(), right);
  }
  stop_ = std::make_unique<Stop>(this);
  ceres::Solver::Options& so = solver_options_;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.initial_trust_region_radius = 1e30;  // μ ≈ 0: Newton steps
  so.max_trust_region_radius = 1e30;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.max_num_iterations = this->options().max_iterations;
  so.function_tolerance = 0;  // the decision is Stop's
  so.gradient_tolerance = 0;
  so.parameter_tolerance = 0;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.num_threads = 1;
  so.update_state_every_iteration = true;  // Stop reads unknown_
  // The rows are already in the kinetic-energy norm; column scaling only costs
  // a pass over Jᵀ J (−2 % Ir, N = 64) and, μ ≈ 0, does not change the step.
  so.jacobi_scaling = false;
  so.callbacks.push_back(stop_.get());
  std::string why;
  if (!so.IsValid(&why)) throw std::logic_error("implicit scheme: Ceres options: " + why);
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
    const double k = 1 / (l * options().dt);  // η̇ = (η^{j+1} − η^j)/Δt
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
  const double dt = options().dt;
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
  const double dt = options().dt;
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
double ImplicitScheme<Map>::relative_residual(int* worst) {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  // A node whose terms are tiny next to the others' (nearly at rest, unstressed)
  // keeps a floor of 1e-10 of the largest known scale, as the generic path does.
  double worst_rel = 0;
  *worst = -1;
  for (int a = 0; a < n; ++a) {
    if (d.support(a) == Support::kClamped) continue;
    double s = 0;
    const Vector6 r = node_residual(a, known_[a], known_scale_[a], a > 0 ? unknown_[a - 1] : zero_,
                                    unknown_[a],
                                    a < N ? unknown_[a + 1] : zero_, &s, nullptr);
    const double rel = node_relative(r, s);
    if (!(rel <= worst_rel)) {
      worst_rel = rel;
      *worst = a;
    }
  }
  return worst_rel;
}

template <typename Map>
double ImplicitScheme<Map>::node_relative(const Vector6& r, double scale) const {
  const double num = inv_sqrt_inertia_.cwiseProduct(r).norm();
  const double den = std::max(scale, 1e-10 * max_known_scale_);
  const double rel = den > 0 ? num / den : (num == 0 ? 0.0 : std::numeric_limits<double>::infinity());
  return std::isfinite(rel) ? rel : std::numeric_limits<double>::infinity();  // also catches NaN
}

template <typename Map>
double ImplicitScheme<Map>::evaluated_relative_residual(int* worst) const {
  const Discretisation& d = discretisation();
  double worst_rel = 0;
  *worst = -1;
  for (int a = 0; a < d.nodes(); ++a) {
    if (d.support(a) == Support::kClamped) continue;
    if (!(node_rel_[a] <= worst_rel)) {
      worst_rel = node_rel_[a];
      *worst = a;
    }
  }
  return worst_rel;
}

template <typename Map>
bool ImplicitScheme<Map>::within_noise() const {
  const Discretisation& d = discretisation();
  const int n = d.nodes(), N = d.elements();
  constexpr double eps = std::numeric_limits<double>::epsilon();
  constexpr double kNoiseFactor = 4;
  double max_scale = 0;
  for (int a = 0; a < n; ++a) max_scale = std::max(max_scale, known_scale_[a]);
  for (int a = 0; a < n; ++a) {
    if (d.support(a) == Support::kClamped) continue;
    double s = 0;
    std::array<Matrix6, 3> J;
    const Vector6 r = node_residual(a, known_[a], known_scale_[a], a > 0 ? unknown_[a - 1] : zero_,
                                    unknown_[a], a < N ? unknown_[a + 1] : zero_, &s, &J);
    // ν_a: the change of R_a when every unknown moves by one ulp.
    Vector6 change = Vector6::Zero();
    for (int k = 0; k < 3; ++k) {
      const int b = a - 1 + k;
      if (b < 0 || b > N) continue;
      const Vector6 ulp = eps * (unknown_[b].cwiseAbs().array() + unknown_[b].norm()).matrix();
      change += J[k].cwiseAbs() * ulp;
    }
    const double noise = inv_sqrt_inertia_.cwiseProduct(change).norm();
    const double bound = options().tolerance * std::max(s, 1e-10 * max_scale) + kNoiseFactor * noise;
    if (!(inv_sqrt_inertia_.cwiseProduct(r).norm() <= bound)) return false;
  }
  return true;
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
StepStatus ImplicitScheme<Map>::do_step() {
  const Discretisation& d = discretisation();
  const double dt = options().dt;
  const double t = time();
  const int n = d.nodes(), N = d.elements();
  // (3.2): known part p^j + Δt f^j (load_ holds the spatial load at t_j).
  for (int a = 0; a < n; ++a) {
    const Vector6 f = dt * Discretisation::to_body(g_[a], load_[a]);
    known_[a] = p_[a] + f;
    known_scale_[a] =
        p_scale_[a] +
        inv_sqrt_inertia_.cwiseProduct(support_mask(d.support(a))).cwiseProduct(f).norm();
    unknown_[a] = xi_[a];  // initial guess: the previous step's twist
    if (const EndMotion* motion = d.model().motion(a)) {
      drive_target_[a] = motion->pose(initial_pose_[a], t + dt);
      if (d.support(a) == Support::kClamped) {  // the whole ξ is known (a constant block)
        unknown_[a] = Map::tau_inv(Se3(g_[a].inverse() * drive_target_[a])) / dt;
      } else {  // pinned: ξ = (ω, v(ω)) on DrivenPinManifold
        drive_d_[a] = g_[a].R.transpose() * (drive_target_[a].r - g_[a].r);
        unknown_[a] = driven_twist(a, Vector3(xi_[a].head<3>()));
      }
    }
  }
  max_known_scale_ = *std::max_element(known_scale_.begin(), known_scale_.end());
  StepStatus status;
  int worst = -1;
  double rel = 0;
  int iterations = 0;
  {
    // Iteration 0 of Ceres evaluates the initial guess; Stop ends the solve
    // there if it already passes (the residual and Jacobian it costs replace
    // a separate residual pass).
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options_, problem_.get(), &summary);
    status.solve_seconds = summary.total_time_in_seconds;
    // summary.iterations starts with iteration 0 (the initial guess).
    iterations = std::max(0, static_cast<int>(summary.iterations.size()) - 1);
    if (summary.termination_type == ceres::USER_SUCCESS) {  // Stop's test at the final iterate
      rel = stop_->rel();
      worst = stop_->worst();
    } else {
      rel = relative_residual(&worst);
    }
    if (!(rel <= options().tolerance) && !within_noise()) {
      std::ostringstream os;
      os.precision(3);
      os << "implicit solve: node " << worst << " relative residual " << rel << " > tolerance "
         << options().tolerance << " after " << iterations << " iterations (t = " << t
         << " s; ceres: " << ceres::TerminationTypeToString(summary.termination_type) << ": "
         << summary.message << ")";
      status.converged = false;
      status.max_iterations = iterations;
      status.max_residual = rel;
      status.worst_node = worst;
      status.message = os.str();
      return status;  // state unchanged
    }
  }
  status.max_iterations = iterations;
  status.max_residual = rel;
  status.worst_node = worst;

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
    const Vector6 mean = steps() == 0 ? Vector6(0.5 * unknown_[a]) : Vector6(0.5 * (xi_[a] + unknown_[a]));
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
  const bool first = steps() == 0;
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
  if (d.has_loads()) {
    for (int a = 0; a < n; ++a) {
      const Vector6 next = d.spatial_load(a, t + dt);
      const Vector6 mean = 0.5 * (load_[a] + next);
      const Vector3 theta = so3_log<double>(Matrix3(g_[a].R.transpose() * g_next_[a].R));
      work_ += mean.tail<3>().dot(g_next_[a].r - g_[a].r) + mean.head<3>().dot(g_[a].R * theta);
      load_[a] = next;
    }
  }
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
  return status;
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
  for (int a = 0; a < d.nodes(); ++a) load_[a] = d.spatial_load(a, time());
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
