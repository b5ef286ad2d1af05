// Static equilibrium by load stepping and Newton with automatic derivatives
// (ceres::Jet): strain unknowns for a cantilever, node increments otherwise.
// See statics.hpp for the equations.

#include "liebeam/statics.hpp"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <Eigen/Sparse>
#include <Eigen/SparseLU>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "liebeam/discretisation.hpp"

namespace liebeam {

void StaticOptions::validate() const {
  if (load_steps < 1)
    throw std::invalid_argument("static load_steps = " + std::to_string(load_steps) +
                                " violates load_steps >= 1");
  if (!(tolerance > 0 && tolerance < 1)) {
    std::ostringstream os;
    os << "static tolerance = " << tolerance << " violates 0 < tolerance < 1";
    throw std::invalid_argument(os.str());
  }
  if (max_iterations < 1)
    throw std::invalid_argument("static max_iterations = " + std::to_string(max_iterations) +
                                " violates max_iterations >= 1");
  if (max_bisections < 0 || max_bisections > 30)
    throw std::invalid_argument("static max_bisections = " + std::to_string(max_bisections) +
                                " violates 0 <= max_bisections <= 30");
}

namespace {

/// What the residuals read: the discretisation, the poses the increments are
/// applied to, and the (scaled) spatial loads of the current load step.
struct Context {
  const Discretisation* disc = nullptr;
  std::vector<Se3> base;
  std::vector<Vector6> load;  ///< spatial (moment, force) at each node, scaled
  double inv_length = 1;      ///< 1/ℓ̄: moments → forces in the residual
};

/// The node balance R_a and its three terms, for poses of nodes a−1, a, a+1
/// (null where absent): t⁺ = dτ⁻¹_{ℓη_a}ᵀλ_a, t⁻ = dτ⁻¹_{−ℓη_{a−1}}ᵀλ_{a−1}
/// (as Ad_hᵀ dτ⁻¹_{ℓη}ᵀλ, identity (1) of retraction.hpp), f = body load.
template <typename Map, typename T>
Vector6T<T> node_balance(const Context& c, int a, const Se3T<T>* prev, const Se3T<T>& g,
                         const Se3T<T>* next, Vector6T<T>* t_plus, Vector6T<T>* t_minus,
                         Vector6T<T>* f) {
  const Discretisation& d = *c.disc;
  t_plus->setZero();
  t_minus->setZero();
  if (next) {
    const int e = a;
    const double l = d.element_length(e);
    const Vector6T<T> x = Map::tau_inv(Se3T<T>(g.inverse() * *next));
    const Vector6T<T> lambda =
        d.stiffness().template cast<T>().cwiseProduct(Vector6T<T>(x / T(l) - d.reference_strain(e).template cast<T>()));
    *t_plus = Map::dtau_inv_transpose_times(x, lambda);
  }
  if (prev) {
    const int e = a - 1;
    const double l = d.element_length(e);
    const Se3T<T> h = prev->inverse() * g;
    const Vector6T<T> x = Map::tau_inv(h);
    const Vector6T<T> lambda =
        d.stiffness().template cast<T>().cwiseProduct(Vector6T<T>(x / T(l) - d.reference_strain(e).template cast<T>()));
    *t_minus = coadjoint<T>(h, Map::dtau_inv_transpose_times(x, lambda));
  }
  const Vector6 w = c.load[a];
  *f = twist<T>(Vector3T<T>(g.R.transpose() * angular(w).cast<T>()),
                Vector3T<T>(g.R.transpose() * linear(w).cast<T>()));
  return *t_plus - *t_minus + *f;
}

/// The update g ⊕ ζ = (R τ(ω), r + R v): rotation by the retraction,
/// translation along a straight line. Same first-order variation δg = g ζ^
/// as g τ(ζ) (so the same Newton direction) but not curving the position
/// with the rotation: a slender beam's full Newton steps then do not
/// overstretch it.
template <typename Map, typename T>
Se3T<T> increment(const Se3T<T>& g, const Vector6T<T>& z) {
  Vector6T<T> w = Vector6T<T>::Zero();
  angular(w) = angular(z);
  return Se3T<T>(g.R * Map::tau(w).R, g.r + g.R * linear(z));
}

/// Row scaling D = diag(I/ℓ̄, I); a pinned node's force rows are dropped.
template <typename T>
Vector6T<T> scale_rows(const Vector6T<T>& v, double inv_length, bool pinned) {
  Vector6T<T> out;
  angular(out) = angular(v) * T(inv_length);
  if (pinned)
    linear(out).setZero();
  else
    linear(out) = linear(v);
  return out;
}

/// Ceres residual of node a: D R_a(g τ(ζ)) for the unknown ζ of the free or
/// pinned nodes among a−1, a, a+1 (clamped neighbours stay at their pose).
template <typename Map>
struct NodeFunctor {
  const Context* c = nullptr;
  int a = 0;
  std::array<int, 3> block = {-1, -1, -1};  ///< parameter block index of a−1, a, a+1, or −1

  template <typename T>
  bool operator()(T const* const* p, T* residual) const {
    const int N = c->disc->elements();
    std::array<Se3T<T>, 3> g;
    for (int k = 0; k < 3; ++k) {
      const int b = a - 1 + k;
      if (b < 0 || b > N) continue;
      g[k] = c->base[b].template cast<T>();
      if (block[k] >= 0) {
        Vector6T<T> z;
        for (int i = 0; i < 6; ++i) z[i] = p[block[k]][i];
        g[k] = increment<Map, T>(g[k], z);
      }
    }
    Vector6T<T> tp, tm, f;
    const Vector6T<T> r = node_balance<Map, T>(*c, a, a > 0 ? &g[0] : nullptr, g[1],
                                               a < N ? &g[2] : nullptr, &tp, &tm, &f);
    const Vector6T<T> s =
        scale_rows<T>(r, c->inv_length, c->disc->support(a) == Support::kPinned);
    for (int i = 0; i < 6; ++i) residual[i] = s[i];
    return true;
  }
};

std::string format_vector(const Vector3& v) {
  std::ostringstream os;
  os.precision(6);
  os << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return os.str();
}

/// Non-empty when a beam without supports carries loads that no
/// configuration can balance: a net force, or a net moment of pure moments
/// alone. (A net moment of a force couple depends on the configuration and
/// is left to the solver.)
std::string unbalanced_free_beam(const Discretisation& d, const std::vector<Vector6>& load) {
  for (int a = 0; a < d.nodes(); ++a)
    if (d.support(a) != Support::kFree) return {};
  Vector3 F = Vector3::Zero(), M = Vector3::Zero();
  double F_mag = 0, M_mag = 0;
  for (const Vector6& w : load) {
    F += linear(w);
    M += angular(w);
    F_mag += linear(w).norm();
    M_mag += angular(w).norm();
  }
  const double rel = 1e-12;
  if (F_mag > 0 && F.norm() > rel * F_mag)
    return "free-free beam (no supports) under a net force " + format_vector(F) +
           ": no static equilibrium exists";
  if (F_mag == 0 && M_mag > 0 && M.norm() > rel * M_mag)
    return "free-free beam (no supports) under a net moment " + format_vector(M) +
           ": no static equilibrium exists";
  return {};
}


/// How one load increment ended.
struct StepOutcome {
  bool converged = false;
  int iterations = 0;
  double residual = std::numeric_limits<double>::infinity();
  std::string reason;  ///< why not converged
};

constexpr double kInf = std::numeric_limits<double>::infinity();
/// Backtracking halvings of a Newton step before the increment is declared failed.
constexpr int kLineSearchHalvings = 12;
/// Stability check (dense eigenvalues of 6(N+1)² stiffness) up to this many nodes.
constexpr int kStabilityMaxNodes = 201;
/// A negative eigenvalue below −kUnstableRatio × the largest |eigenvalue| is
/// physical, not round-off (~ε × the largest; rigid modes of a free beam ~0).
constexpr double kUnstableRatio = 1e3 * std::numeric_limits<double>::epsilon();

// ------------------------------------------------------------------ chain (cantilever)

/// The beam in chain order k = 0..N from its root: the start node, or the
/// end node when only the end is supported (node order reversed: node(k) =
/// N − k; reversing maps η_e to −η_e and η0_e to −η0_e, τ(−x) = τ(x)⁻¹ for
/// both maps, the same energy: the discrete problem is unchanged). A beam
/// without supports is held by a pin at its start as a gauge (its net force
/// is zero, checked before; the pin rows then say the net moment is zero).
/// When both ends are supported, the far support's reaction Λ (spatial,
/// moment about r_N and force; the force only for a pin) is an unknown load
/// at node N and its constraint (r_N = r̄, and log(R̄ᵀR_N) = 0 if clamped)
/// adds the rows.
struct Chain {
  int N = 0;
  bool reversed = false;
  bool pinned = false;              ///< root pinned or gauge (else clamped)
  int tip_dof = 0;                  ///< far support: 0 free, 3 pinned, 6 clamped
  Se3 tip_target;                   ///< its held pose
  double length = 1;                ///< L: position rows / L
  std::vector<double> ell;          ///< ℓ_k
  std::vector<Vector6> eta0;        ///< η0_k
  Vector6 C = Vector6::Ones();      ///< diag ℂ
  Vector6 row_scale = Vector6::Ones();  ///< D ℂ⁻¹ per row
  std::vector<Vector6> load;        ///< spatial (M, F) at chain node k, current factor
  Se3 root;                         ///< base pose of the root (rotation re-linearised)
  double ell_mean = 1;

  int node(int k) const { return reversed ? N - k : k; }
  int offset() const { return pinned ? 3 : 0; }
  int tip_offset() const { return offset() + 6 * N; }
  int unknowns() const { return tip_offset() + tip_dof; }
};

/// Poses from x = [θ_root (pinned only), η_0, ..., η_{N−1}]:
/// g_0 = (R τ(θ), r), g_{k+1} = g_k τ(ℓ_k η_k).
template <typename Map, typename T>
void chain_poses(const Chain& c, const T* x, std::vector<Se3T<T>>* g) {
  g->resize(c.N + 1);
  Se3T<T> g0 = c.root.template cast<T>();
  if (c.pinned) {
    Vector6T<T> w = Vector6T<T>::Zero();
    for (int i = 0; i < 3; ++i) w[i] = x[i];
    g0.R = g0.R * Map::tau(w).R;
  }
  (*g)[0] = g0;
  const int off = c.offset();
  for (int k = 0; k < c.N; ++k) {
    Vector6T<T> lx;
    for (int i = 0; i < 6; ++i) lx[i] = T(c.ell[k]) * x[off + 6 * k + i];
    (*g)[k + 1] = (*g)[k] * Map::tau(lx);
  }
}

/// Scaled residual (2), the pin rows and the far support's constraint rows,
/// rows in x's layout: [pin (3)] [E_k (6N)] [constraint (tip_dof)].
template <typename Map, typename T>
void chain_residual(const Chain& c, const T* x, T* res) {
  std::vector<Se3T<T>> g;
  chain_poses<Map, T>(c, x, &g);
  const int off = c.offset(), toff = c.tip_offset();
  // S = Σ_{b>k} W_b, W_b = (M_b + r_b × F_b, F_b), accumulated from the far end.
  Vector6T<T> S = Vector6T<T>::Zero();
  const auto add_load = [&](int b) {
    const Vector3T<T> F = linear(c.load[b]).template cast<T>();
    angular(S) += angular(c.load[b]).template cast<T>() + g[b].r.cross(F);
    linear(S) += F;
    if (b == c.N && c.tip_dof > 0) {  // the far support's reaction Λ
      Vector3T<T> m = Vector3T<T>::Zero(), f;
      for (int i = 0; i < 3; ++i) f[i] = x[toff + c.tip_dof - 3 + i];
      if (c.tip_dof == 6)
        for (int i = 0; i < 3; ++i) m[i] = x[toff + i];
      angular(S) += m + g[b].r.cross(f);
      linear(S) += f;
    }
  };
  for (int k = c.N - 1; k >= 0; --k) {
    add_load(k + 1);
    Vector6T<T> eta;
    for (int i = 0; i < 6; ++i) eta[i] = x[off + 6 * k + i];
    const Vector6T<T> lambda = c.C.template cast<T>().cwiseProduct(
        Vector6T<T>(eta - c.eta0[k].template cast<T>()));
    const Vector6T<T> E = Map::dtau_inv_transpose_times(Vector6T<T>(T(c.ell[k]) * eta), lambda) -
                          coadjoint<T>(g[k], S);
    for (int i = 0; i < 6; ++i) res[off + 6 * k + i] = E[i] * T(c.row_scale[i]);
  }
  if (c.pinned) {
    add_load(0);
    const Vector6T<T> P = coadjoint<T>(g[0], S);  // Rᵀ(Σ M_b + (r_b − r_0) × F_b)
    for (int i = 0; i < 3; ++i) res[i] = P[i] * T(c.row_scale[i]);
  }
  if (c.tip_dof > 0) {
    // Position mismatch / L and rotation mismatch / N: strain-like, like E.
    const Vector3T<T> dr = (g[c.N].r - c.tip_target.r.template cast<T>()) / T(c.length);
    if (c.tip_dof == 6) {
      const Vector3T<T> dth = so3_log<T>(Matrix3T<T>(
          c.tip_target.R.transpose().template cast<T>() * g[c.N].R));
      for (int i = 0; i < 3; ++i) res[toff + i] = dth[i] / T(c.N);
    }
    for (int i = 0; i < 3; ++i) res[toff + c.tip_dof - 3 + i] = dr[i];
  }
}

template <typename Map>
struct ChainFunctor {
  const Chain* c = nullptr;
  template <typename T>
  bool operator()(T const* const* p, T* residual) const {
    chain_residual<Map, T>(*c, p[0], residual);
    return true;
  }
};

/// Newton on (2) for the strains, with a backtracking line search on ‖ρ‖₂.
template <typename Map>
class ChainSolver {
 public:
  ChainSolver(const Discretisation& d, const std::vector<Se3>& initial) : d_(d) {
    const int N = d.elements();
    c_.N = N;
    c_.reversed = d.support(0) == Support::kFree && d.support(N) != Support::kFree;
    const Support root = d.support(c_.reversed ? N : 0);
    c_.pinned = root != Support::kClamped;  // pinned, or the gauge pin of a free beam
    const Support tip = c_.reversed ? Support::kFree : d.support(N);
    c_.tip_dof = tip == Support::kClamped ? 6 : (tip == Support::kPinned ? 3 : 0);
    c_.length = d.model().reference.length();
    c_.C = d.stiffness();
    c_.ell_mean = d.model().reference.length() / N;
    for (int i = 0; i < 6; ++i) c_.row_scale[i] = (i < 3 ? c_.ell_mean : 1.0) / c_.C[i];
    c_.ell.resize(N);
    c_.eta0.resize(N);
    for (int k = 0; k < N; ++k) {
      const int e = c_.reversed ? N - 1 - k : k;
      c_.ell[k] = d.element_length(e);
      c_.eta0[k] = c_.reversed ? Vector6(-d.reference_strain(e)) : d.reference_strain(e);
    }
    c_.load.assign(N + 1, Vector6::Zero());
    x_ = Eigen::VectorXd::Zero(c_.unknowns());
    set_poses(initial);
    functor_ = new ChainFunctor<Map>;
    functor_->c = &c_;
    cost_ = std::make_unique<ceres::DynamicAutoDiffCostFunction<ChainFunctor<Map>, 6>>(functor_);
    cost_->AddParameterBlock(c_.unknowns());
    cost_->SetNumResiduals(c_.unknowns());
    J_.resize(c_.unknowns(), c_.unknowns());
  }

  /// The state from model-ordered poses (the supported nodes' poses are held;
  /// the far support's reaction starts at zero).
  void set_poses(const std::vector<Se3>& g) {
    c_.root = g[c_.node(0)];
    c_.tip_target = g[c_.node(c_.N)];
    x_.setZero();
    for (int k = 0; k < c_.N; ++k)
      x_.segment<6>(c_.offset() + 6 * k) =
          discrete_strain<Map, double>(g[c_.node(k)], g[c_.node(k + 1)], c_.ell[k]);
    save();
  }
  /// Back to the last converged state.
  void restore() {
    x_ = x_saved_;
    c_.root = root_saved_;
  }
  std::vector<Se3> poses() const {
    std::vector<Se3> chain, out(c_.N + 1);
    chain_poses<Map, double>(c_, x_.data(), &chain);
    for (int k = 0; k <= c_.N; ++k) out[c_.node(k)] = chain[k];
    return out;
  }

  /// Solves the increment with model-ordered spatial loads `load`.
  StepOutcome solve(const std::vector<Vector6>& load, int max_iterations, double tolerance) {
    for (int k = 0; k <= c_.N; ++k) c_.load[k] = load[c_.node(k)];
    StepOutcome out;
    const int n = c_.unknowns();
    Eigen::VectorXd r(n), r_trial(n), x_trial(n);
    chain_residual<Map, double>(c_, x_.data(), r.data());
    out.residual = measure(r, x_);
    while (!(out.residual <= tolerance)) {
      if (!std::isfinite(out.residual)) {
        out.reason = "non-finite residual";
        return out;
      }
      if (out.iterations >= max_iterations) {
        out.reason = "no convergence in max_iterations";
        return out;
      }
      ++out.iterations;
      const double* params[] = {x_.data()};
      double* jac[] = {J_.data()};
      if (!cost_->Evaluate(params, r.data(), jac)) {
        out.reason = "residual evaluation failed";
        return out;
      }
      // J_ is row-major (Ceres layout).
      const Eigen::PartialPivLU<Eigen::MatrixXd> lu(J_);
      Eigen::VectorXd delta = -lu.solve(r);
      delta -= lu.solve(Eigen::VectorXd(J_ * delta + r));  // one refinement pass
      if (!delta.allFinite() || (J_ * delta + r).norm() > 1e-6 * r.norm()) {
        // Singular: a free beam's rotations that leave the net moment zero
        // (about the axis of collinear forces, say). Minimum-norm step.
        const Eigen::MatrixXd A = J_;
        delta = -Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd>(A).solve(r);
      }
      if (!delta.allFinite()) {
        out.reason = "singular Jacobian";
        return out;
      }
      const double merit = r.squaredNorm();
      double alpha = 1;
      bool accepted = false;
      for (int h = 0; h <= kLineSearchHalvings; ++h, alpha *= 0.5) {
        x_trial = x_ + alpha * delta;
        chain_residual<Map, double>(c_, x_trial.data(), r_trial.data());
        const double m = r_trial.squaredNorm();
        // Armijo on ½‖r‖², or already below the tolerance (round-off floor).
        if (std::isfinite(m) && (m <= (1 - 1e-4 * alpha) * merit ||
                                 measure(r_trial, x_trial) <= tolerance)) {
          accepted = true;
          break;
        }
      }
      if (!accepted) {
        out.reason = "line search found no decrease";
        return out;
      }
      x_ = x_trial;
      r = r_trial;
      // Re-linearise the root rotation: R ← R τ(θ), θ = 0.
      if (c_.pinned) {
        Vector6 w = Vector6::Zero();
        angular(w) = x_.head<3>();
        c_.root.R = c_.root.R * Map::tau(w).R;
        x_.head<3>().setZero();
        chain_residual<Map, double>(c_, x_.data(), r.data());
      }
      out.residual = measure(r, x_);
    }
    out.converged = true;
    save();
    return out;
  }

 private:
  void save() {
    x_saved_ = x_;
    root_saved_ = c_.root;
  }

  /// ρ = max |scaled row| / max(1, max |D η|).
  double measure(const Eigen::VectorXd& r, const Eigen::VectorXd& x) const {
    if (!r.allFinite()) return kInf;
    double scale = 1;
    for (int k = 0; k < c_.N; ++k)
      for (int i = 0; i < 6; ++i)
        scale = std::max(scale, std::abs(x[c_.offset() + 6 * k + i]) * (i < 3 ? c_.ell_mean : 1.0));
    return r.cwiseAbs().maxCoeff() / scale;
  }

  const Discretisation& d_;
  Chain c_;
  Eigen::VectorXd x_, x_saved_;
  Se3 root_saved_;
  ChainFunctor<Map>* functor_ = nullptr;  // owned by cost_
  std::unique_ptr<ceres::DynamicAutoDiffCostFunction<ChainFunctor<Map>, 6>> cost_;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> J_;
};

// ------------------------------------------------------------------ node increments (stability)

/// The balance (1) in node increments ζ_a: its Jacobian is the tangent
/// stiffness used by the stability check.
template <typename Map>
class NodeSolver {
 public:
  NodeSolver(const Discretisation& d, const std::vector<Se3>& initial) : d_(d) {
    const int N = d.elements();
    c_.disc = &d;
    c_.inv_length = N / d.model().reference.length();
    c_.base = initial;
    c_.load.assign(N + 1, Vector6::Zero());
    block_of_.assign(N + 1, -1);
    for (int a = 0; a <= N; ++a)
      if (d.support(a) != Support::kClamped) {
        block_of_[a] = static_cast<int>(unknown_nodes_.size());
        unknown_nodes_.push_back(a);
      }
    zeta_.resize(unknown_nodes_.size());
    for (auto& z : zeta_) {
      z.fill(0.0);
      problem_.AddParameterBlock(z.data(), 6);
    }
    for (int a : unknown_nodes_) {
      auto* functor = new NodeFunctor<Map>;
      functor->c = &c_;
      functor->a = a;
      auto* cost = new ceres::DynamicAutoDiffCostFunction<NodeFunctor<Map>, 6>(functor);
      std::vector<double*> blocks;
      for (int k = 0; k < 3; ++k) {
        const int b = a - 1 + k;
        if (b < 0 || b > N || block_of_[b] < 0) continue;
        functor->block[k] = static_cast<int>(blocks.size());
        blocks.push_back(zeta_[block_of_[b]].data());
        cost->AddParameterBlock(6);
      }
      cost->SetNumResiduals(6);
      residual_ids_.push_back(problem_.AddResidualBlock(cost, nullptr, blocks));
    }
    for (auto& z : zeta_) eo_.parameter_blocks.push_back(z.data());
    eo_.residual_blocks = residual_ids_;
    eo_.apply_loss_function = false;
    eo_.num_threads = 1;
    // A pinned node's translational unknowns (columns) and force rows are dropped.
    for (std::size_t k = 0; k < unknown_nodes_.size(); ++k) {
      const bool pinned = d.support(unknown_nodes_[k]) == Support::kPinned;
      for (int i = 0; i < (pinned ? 3 : 6); ++i) keep_.push_back(static_cast<int>(6 * k) + i);
    }
    position_.assign(6 * unknown_nodes_.size(), -1);
    for (int i = 0; i < static_cast<int>(keep_.size()); ++i) position_[keep_[i]] = i;
  }

 /// Smallest eigenvalue of the tangent stiffness H = ∂R/∂ζ at the current
  /// poses under `load`, relative to the largest |eigenvalue|. At an
  /// equilibrium of conservative loads H is the Hessian of the potential
  /// (the gradient term vanishes); the rows are −D H, so the eigenvalues of
  /// D^{-1/2} (D H) D^{1/2} = D^{1/2} H D^{1/2} (symmetrised) have the signs of
  /// H's (Sylvester). NaN when the Jacobian cannot be evaluated.
  double stiffness_ratio(const std::vector<Vector6>& load) {
    c_.load = load;
    if (unknown_nodes_.empty()) return 1;
    Eigen::SparseMatrix<double> A;
    Eigen::VectorXd rk;
    if (!assemble(&A, &rk)) return std::numeric_limits<double>::quiet_NaN();
    Eigen::MatrixXd S(A);
    for (int i = 0; i < static_cast<int>(keep_.size()); ++i) {
      const double sqrt_d = keep_[i] % 6 < 3 ? std::sqrt(c_.inv_length) : 1.0;
      S.row(i) /= sqrt_d;
      S.col(i) *= sqrt_d;
    }
    // R = −∇Π (the DEP comes from −V + work): the stiffness is −∂R/∂ζ.
    const Eigen::MatrixXd sym = -0.5 * (S + S.transpose());
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(sym, Eigen::EigenvaluesOnly);
    if (eig.info() != Eigen::Success) return std::numeric_limits<double>::quiet_NaN();
    const double largest = eig.eigenvalues().cwiseAbs().maxCoeff();
    return largest > 0 ? eig.eigenvalues().minCoeff() / largest : 0;
  }

 private:
  /// The kept block of the Jacobian (rows D R, columns ζ) and the residual.
  bool assemble(Eigen::SparseMatrix<double>* A, Eigen::VectorXd* rk) {
    for (auto& z : zeta_) z.fill(0.0);
    double cost = 0;
    std::vector<double> r;
    ceres::CRSMatrix J;
    if (!problem_.Evaluate(eo_, &cost, &r, nullptr, &J)) return false;
    const int n_keep = static_cast<int>(keep_.size());
    rk->resize(n_keep);
    for (int i = 0; i < n_keep; ++i) (*rk)[i] = r[keep_[i]];
    std::vector<Eigen::Triplet<double>> triplets;
    for (int row = 0; row < J.num_rows; ++row) {
      const int pr = position_[row];
      if (pr < 0) continue;
      for (int q = J.rows[row]; q < J.rows[row + 1]; ++q) {
        const int pc = position_[J.cols[q]];
        if (pc >= 0 && J.values[q] != 0) triplets.emplace_back(pr, pc, J.values[q]);
      }
    }
    A->resize(n_keep, n_keep);
    A->setFromTriplets(triplets.begin(), triplets.end());
    return true;
  }

  const Discretisation& d_;
  Context c_;
  std::vector<int> unknown_nodes_, block_of_, keep_, position_;
  std::vector<std::array<double, 6>> zeta_;
  ceres::Problem problem_;
  ceres::Problem::EvaluateOptions eo_;
  std::vector<ceres::ResidualBlockId> residual_ids_;
};

// ------------------------------------------------------------------ driver

std::string format_number(double x) {
  std::ostringstream os;
  os.precision(4);
  os << x;
  return os.str();
}

/// Stresses and support reactions at the final poses, full loads.
template <typename Map>
void finish(const Discretisation& d, const std::vector<Vector6>& full, bool converged,
            StaticResult* out) {
  const int N = d.elements();
  const std::vector<Se3>& g = out->poses;
  out->stresses.resize(N);
  for (int e = 0; e < N; ++e)
    out->stresses[e] = d.stress(e, discrete_strain<Map, double>(g[e], g[e + 1], d.element_length(e)));
  Context c;
  c.disc = &d;
  c.base = g;
  c.load = full;
  for (int a : {0, N}) {
    if (d.support(a) == Support::kFree) continue;
    Vector6 tp, tm, f;
    const Vector6 R = node_balance<Map, double>(c, a, a > 0 ? &g[a - 1] : nullptr, g[a],
                                                a < N ? &g[a + 1] : nullptr, &tp, &tm, &f);
    // The support adds −R_a (body frame); spatial, moment about the node's centre.
    const Vector6 reaction = twist<double>(-(g[a].R * angular(R)), -(g[a].R * linear(R)));
    (a == 0 ? out->reaction_start : out->reaction_end) = reaction;
  }
  // Stability: only for conservative loads (dead forces, gravity); a dead
  // moment is not conservative in 3-D and its load stiffness is not symmetric.
  bool conservative = true;
  for (const Load& l : d.model().loads)
    if ((l.kind == Load::Kind::kMoment || l.kind == Load::Kind::kDistributedMoment) &&
        !l.vector.isZero())
      conservative = false;
  if (!converged) {
    out->stability = "not checked: not converged";
  } else if (!conservative) {
    out->stability = "not checked: dead moments are not conservative";
  } else if (d.nodes() > kStabilityMaxNodes) {
    out->stability = "not checked: more than " + std::to_string(kStabilityMaxNodes) + " nodes";
  } else {
    NodeSolver<Map> tangent(d, g);
    out->stiffness_ratio = tangent.stiffness_ratio(full);
    if (!std::isfinite(out->stiffness_ratio))
      out->stability = "not checked: tangent stiffness not evaluable";
    else
      out->stability = out->stiffness_ratio < -kUnstableRatio ? "unstable" : "stable";
  }
}

template <typename Map, typename Solver>
StaticResult drive(const Discretisation& d, const StaticOptions& o, std::vector<Se3> poses) {
  StaticResult out;
  const int N = d.elements();
  std::vector<Vector6> full(N + 1), load(N + 1);
  d.spatial_loads(kInf, full);  // profiles at t = +∞
  out.poses = poses;
  if (const std::string why = unbalanced_free_beam(d, full); !why.empty()) {
    out.message = why;
    return out;
  }
  Solver solver(d, poses);
  // Load factors in integer units of the smallest increment, 1/(load_steps ·
  // 2^max_bisections) (< 2^51: exact), so that they are k/load_steps rounded once.
  const long long nominal = 1LL << o.max_bisections;
  const long long total = nominal * o.load_steps;
  const auto fraction = [total](long long units) {
    return static_cast<double>(units) / static_cast<double>(total);
  };
  long long done = 0, increment = nominal;
  while (done < total) {
    const long long next = std::min(total, done + increment);
    const double target = fraction(next);
    for (int a = 0; a <= N; ++a) load[a] = target * full[a];
    const StepOutcome step = solver.solve(load, o.max_iterations, o.tolerance);
    if (step.converged) {
      done = next;
      out.poses = solver.poses();
      out.load_factors.push_back(target);
      out.iterations_per_step.push_back(step.iterations);
      out.residual_per_step.push_back(step.residual);
      out.max_residual = std::max(out.max_residual, step.residual);
      increment = std::min(nominal, 2 * increment);  // back towards the nominal increment
      continue;
    }
    solver.restore();  // back to the last converged state
    if (increment > 1) {
      ++out.rejected_steps;
      increment /= 2;
      continue;
    }
    out.failed_load_factor = target;
    out.failed_iterations = step.iterations;
    out.failed_residual = step.residual;
    std::ostringstream os;
    os << "load step " << out.load_factors.size() + 1 << " (load factor "
       << format_number(fraction(done)) << " -> " << format_number(target)
       << ") did not converge: " << step.reason << " (relative residual "
       << format_number(step.residual) << ", tolerance " << format_number(o.tolerance) << ", "
       << step.iterations << " iterations, max_iterations = " << o.max_iterations
       << ") with the increment at its smallest (1/" << o.load_steps << " halved "
       << o.max_bisections << " times, max_bisections); the poses are those of load factor "
       << format_number(fraction(done));
    out.message = os.str();
    finish<Map>(d, full, false, &out);
    return out;
  }
  out.converged = true;
  finish<Map>(d, full, true, &out);
  std::ostringstream os;
  os << "converged in " << out.load_factors.size() << " load steps (" << o.load_steps
     << " nominal, " << out.rejected_steps << " halved), max relative residual "
     << format_number(out.max_residual) << "; " << out.stability;
  if (out.stability == "unstable")
    os << " equilibrium (tangent stiffness eigenvalue ratio " << format_number(out.stiffness_ratio)
       << "): a small perturbation leaves it; start from other initial poses";
  out.message = os.str();
  return out;
}

}  // namespace

void check_dense_size(int elements, const char* what) {
  if (elements <= kDenseMaxElements) return;
  const double n = 6.0 * (elements + 1);
  char buf[300];
  std::snprintf(buf, sizeof buf,
                "N = %d elements exceed the %d of %s (beam.elements or string.elements: its "
                "matrices are dense, 6(N+1)² doubles = %.3g GB each)",
                elements, kDenseMaxElements, what, 8 * n * n / 1e9);
  throw std::invalid_argument(buf);
}

StaticResult solve_static(const BeamModel& model, const StaticOptions& options,
                          std::vector<Se3> initial) {
  options.validate();
  model.validate();
  check_dense_size(model.elements(), "a static equilibrium");
  if (model.start_motion || model.end_motion)
    throw std::invalid_argument(
        "static equilibrium: a prescribed end motion (boundary.*_motion) is not supported; "
        "give the held end's pose in the initial poses instead");
  const Discretisation d(model, options.map);
  initial = initial_poses(model, initial);
  return with_retraction(options.map, [&](auto map) {
    using Map = decltype(map);
    return drive<Map, ChainSolver<Map>>(d, options, std::move(initial));
  });
}

std::vector<Vector6> static_residuals(const BeamModel& model, RetractionKind map,
                                      const std::vector<Se3>& g, double load_factor) {
  const Discretisation d(model, map);
  const int N = d.elements();
  if (static_cast<int>(g.size()) != d.nodes())
    throw std::invalid_argument("static_residuals: " + std::to_string(g.size()) +
                                " poses for " + std::to_string(d.nodes()) + " nodes");
  Context c;
  c.disc = &d;
  c.base = g;
  c.load.resize(N + 1);
  d.spatial_loads(kInf, c.load);
  for (Vector6& w : c.load) w *= load_factor;
  std::vector<Vector6> out(N + 1);
  with_retraction(map, [&](auto m) {
    using Map = decltype(m);
    for (int a = 0; a <= N; ++a) {
      Vector6 tp, tm, f;
      out[a] = node_balance<Map, double>(c, a, a > 0 ? &g[a - 1] : nullptr, g[a],
                                         a < N ? &g[a + 1] : nullptr, &tp, &tm, &f);
    }
  });
  return out;
}

}  // namespace liebeam
