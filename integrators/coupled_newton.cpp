// The coupled schemes' nonlinear solvers (coupled_newton.hpp): the native
// block-tridiagonal Newton method and the Ceres reference.

#include "integrators/coupled_newton.hpp"

#include <ceres/ceres.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <sstream>

namespace liebeam::detail {

void BlockTridiagonal::resize(int n) {
  lower.assign(n, Matrix6::Zero());
  diag.assign(n, Matrix6::Zero());
  upper.assign(n, Matrix6::Zero());
}

void BlockTridiagonal::set_zero() {
  for (int a = 0; a < size(); ++a) {
    lower[a].setZero();
    diag[a].setZero();
    upper[a].setZero();
  }
}

void BlockThomas::resize(int n) {
  lower_.assign(n, Matrix6::Zero());
  coupling_.assign(n, Matrix6::Zero());
  pivot_inverse_.assign(n, Matrix6::Zero());
}

bool BlockThomas::factor(const BlockTridiagonal& J, std::string* why) {
  const int n = J.size();
  Matrix6 S;
  Eigen::PartialPivLU<Matrix6> lu;
  for (int a = 0; a < n; ++a) {
    S = J.diag[a];
    if (a > 0) {
      lower_[a] = J.lower[a];
      S.noalias() -= lower_[a] * coupling_[a - 1];
    }
    lu.compute(S);
    const auto u = lu.matrixLU().diagonal();
    const double largest = lu.matrixLU().cwiseAbs().maxCoeff();
    if (!(std::isfinite(largest) && u.cwiseAbs().minCoeff() > 1e-300 * largest)) {
      if (why) {
        std::ostringstream os;
        os.precision(3);
        os << "singular or non-finite Jacobian pivot block at node " << a;
        *why = os.str();
      }
      return false;
    }
    pivot_inverse_[a] = lu.inverse();
    if (a + 1 < n) coupling_[a].noalias() = pivot_inverse_[a] * J.upper[a];
  }
  return true;
}

void BlockThomas::solve(std::span<Vector6> x) const {
  const int n = static_cast<int>(x.size());
  for (int a = 0; a < n; ++a) {
    if (a > 0) x[a] -= lower_[a] * x[a - 1];
    x[a] = pivot_inverse_[a] * x[a];
  }
  for (int a = n - 2; a >= 0; --a) x[a] -= coupling_[a] * x[a + 1];
}

namespace {

constexpr double kStallGain = 0.1;  ///< an iteration that gains less than 10× has stalled
/// The empirical round-off test applies up to this multiple of the tolerance
/// (floors seen: ≤ 10× the tolerance at 1e-13 on the piano string).
constexpr double kFloorReach = 1e3;

/// ½ Σ ‖w_a ⊙ r_a‖², in the rows' own weights (as Ceres's cost): dividing
/// each node by its own scale would let nodes with tiny terms (a beam at rest
/// away from its loads) veto the steps that fix the others.
double merit(const CoupledSystem& s, std::span<const Vector6> r) {
  double m = 0;
  for (int a = 0; a < s.nodes(); ++a) m += s.row_weight(a).cwiseProduct(r[a]).squaredNorm();
  return 0.5 * m;
}

/// The symmetric scaling D of the Newton system (D J D)(D⁻¹δ) = −D r: the
/// row weights on free components, 1 on held ones. With the kinetic-energy
/// weights (M^{−½} per node) D J D ≈ I/Δt + M^{−½} K M^{−½}: rows and columns
/// of rotations (ρJ ~ 1e-10 on a piano wire) and translations (ρA) at one
/// scale, so that partial pivoting inside the blocks and the back-substitution
/// keep their accuracy.
Vector6 system_scale(const CoupledSystem& s, int a) {
  const Vector6& f = s.free_components(a);
  const Vector6& w = s.row_weight(a);
  Vector6 d;
  for (int i = 0; i < 6; ++i) d[i] = f[i] != 0 && w[i] > 0 ? w[i] : 1.0;
  return d;
}

/// Scales J to D J D and gives held components identity rows (their update
/// is then zero).
void scale_and_complete(const CoupledSystem& s, std::span<const Vector6> D, BlockTridiagonal* J) {
  const int n = s.nodes();
  for (int a = 0; a < n; ++a) {
    J->diag[a] = D[a].asDiagonal() * J->diag[a] * D[a].asDiagonal();
    if (a > 0) J->lower[a] = D[a].asDiagonal() * J->lower[a] * D[a - 1].asDiagonal();
    if (a + 1 < n) J->upper[a] = D[a].asDiagonal() * J->upper[a] * D[a + 1].asDiagonal();
    J->diag[a].diagonal() += (Vector6::Ones() - s.free_components(a));
  }
}

std::string describe(const char* what, int iterations, double rel, int worst, double tol) {
  std::ostringstream os;
  os.precision(3);
  os << what << ": node " << worst << " relative residual " << rel << " > tolerance " << tol
     << " after " << iterations << " iterations";
  return os.str();
}

// ---------------------------------------------------------------------------
// Native Newton.

class NewtonSolver final : public CoupledSolver {
 public:
  explicit NewtonSolver(int n) {
    J_.resize(n);
    lu_.resize(n);
    u_.assign(n, Vector6::Zero());
    trial_.assign(n, Vector6::Zero());
    delta_.assign(n, Vector6::Zero());
    r_.assign(n, Vector6::Zero());
    r_trial_.assign(n, Vector6::Zero());
    scale_.assign(n, Vector6::Ones());
  }

  void invalidate() override { factored_ = false; }

  CoupledSolveReport solve(CoupledSystem& s, const CoupledSolveOptions& o) override;

 private:
  /// Jacobian at u_ (the system is at u_), factored; false if singular.
  bool refresh(CoupledSystem& s, CoupledSolveReport* rep) {
    s.set_point(u_);
    if (!s.evaluate(r_, &J_)) return false;
    s.keep_point();
    ++rep->jacobian_evaluations;
    return factor(s, rep);
  }
  /// Factors J_, evaluated at u_.
  bool factor(CoupledSystem& s, CoupledSolveReport* rep) {
    for (int a = 0; a < s.nodes(); ++a) scale_[a] = system_scale(s, a);
    scale_and_complete(s, scale_, &J_);
    ++rep->factorisations;
    factored_ = at_point_ = lu_.factor(J_, &why_);
    return factored_;
  }

  BlockTridiagonal J_;
  BlockThomas lu_;
  bool factored_ = false;  ///< lu_ holds a usable factorisation
  bool at_point_ = false;  ///< … evaluated at the current u_
  std::vector<Vector6> u_, trial_, delta_, r_, r_trial_;
  std::vector<Vector6> scale_;  ///< D of the factored system
  std::string why_;
};

CoupledSolveReport NewtonSolver::solve(CoupledSystem& s, const CoupledSolveOptions& o) {
  const int n = s.nodes();
  CoupledSolveReport rep;
  for (auto& x : u_) x.setZero();
  s.set_point(u_);
  if (!o.reuse_jacobian) factored_ = false;
  at_point_ = false;
  // Without a kept factorisation the first iteration needs the Jacobian at
  // the initial guess: evaluate it with the residual (one pass, not two).
  const bool want_jacobian = !factored_;
  const bool finite = s.evaluate(r_, want_jacobian ? &J_ : nullptr);
  if (want_jacobian) ++rep.jacobian_evaluations;
  std::tie(rep.relative_residual, rep.worst_node) = s.relative_residual();
  if (finite && rep.relative_residual <= o.tolerance * o.stop_fraction) {
    rep.converged = true;
    return rep;
  }
  if (!finite) {
    rep.message = "non-finite residual at the initial guess";
    return rep;
  }
  if (want_jacobian && !factor(s, &rep)) {
    rep.message = "Newton: " + why_;
    return rep;
  }
  double m = merit(s, r_);
  double rel = rep.relative_residual;
  // δ = −J⁻¹ r through the scaled factorisation.
  auto direction = [&] {
    for (int a = 0; a < n; ++a) delta_[a] = -scale_[a].cwiseProduct(r_[a]);
    lu_.solve(delta_);
    for (int a = 0; a < n; ++a) delta_[a] = delta_[a].cwiseProduct(scale_[a]);
  };
  // Back at u_ (the last accepted point), evaluated there.
  auto back_to_point = [&] {
    if (!s.restore_point()) {
      s.set_point(u_);
      s.evaluate(r_, nullptr);
    }
    std::tie(rep.relative_residual, rep.worst_node) = s.relative_residual();
  };
  s.keep_point();
  for (int it = 1; it <= o.max_iterations; ++it) {
    if (!factored_ && !refresh(s, &rep)) {
      rep.message = "Newton: " + (why_.empty() ? std::string("non-finite Jacobian") : why_);
      back_to_point();
      return rep;
    }
    bool fresh = at_point_;
    direction();
    double alpha = 1, m_trial = 0;
    int backtracks = 0;
    bool accepted = false;
    while (!accepted) {
      for (int a = 0; a < n; ++a) trial_[a] = u_[a] + alpha * delta_[a];
      s.set_point(trial_);
      const bool ok = s.evaluate(r_trial_, nullptr);
      m_trial = ok ? merit(s, r_trial_) : std::numeric_limits<double>::infinity();
      // Armijo with f'(0) = −2m (exact Newton direction); a full step that
      // does not increase the merit is taken as it is (at round-off the
      // merit fluctuates).
      if (ok && (m_trial <= (1 - 2e-4 * alpha) * m || (alpha == 1 && m_trial <= m))) {
        accepted = true;
        break;
      }
      if (!fresh && it > 1) {
        // A kept Jacobian's full step that does not decrease the merit: a
        // stall. At a point within the tolerance, or above it but within the
        // system's round-off test, the point is at its floor (the stopping
        // rule's stall), and a fresh Jacobian would only confirm it.
        back_to_point();
        if (rel <= o.tolerance || s.within_noise()) {
          rep.converged = true;
          rep.at_round_off = rel > o.tolerance;
          rep.iterations = it - 1;
          return rep;
        }
      }
      if (!fresh) {  // a kept Jacobian: refresh it before shortening the step
        if (!refresh(s, &rep)) break;
        fresh = true;
        direction();
        alpha = 1;
        continue;
      }
      if (alpha == 1 && it > 1) {
        // A fresh Newton step that does not decrease the merit: the point
        // may be at the resolution of its own evaluation. Accept it if the
        // system's round-off test holds, or if the residual moves by a
        // quarter of itself under a step 1024 times shorter than Newton's
        // (a smooth residual would move by 1/1024 of itself: the Newton
        // correction is below what the evaluation resolves). The second
        // test only near the tolerance (rel ≤ kFloorReach·tolerance): far
        // from a solution a nearly singular Jacobian gives a huge δ, and
        // δ/1024 then moves any residual.
        back_to_point();
        bool floor = s.within_noise();
        if (!floor && rel <= kFloorReach * o.tolerance) {
          for (int a = 0; a < n; ++a) trial_[a] = u_[a] + delta_[a] / 1024;
          s.set_point(trial_);
          if (s.evaluate(r_trial_, nullptr)) {
            for (int a = 0; a < n; ++a) r_trial_[a] -= r_[a];
            floor = merit(s, r_trial_) >= m / 16;  // ‖Δr‖ ≥ ¼‖r‖
          }
          back_to_point();
        }
        if (floor) {
          rep.converged = rep.at_round_off = true;
          rep.iterations = it - 1;
          return rep;
        }
      }
      if (++backtracks > 12) break;
      // Minimiser of the quadratic through m, f'(0) = −2m and m_trial,
      // kept in [0.1α, 0.5α].
      const double a2 = std::isfinite(m_trial)
                            ? alpha * alpha * m / (m_trial - m + 2 * alpha * m)
                            : 0.1 * alpha;
      alpha = std::clamp(a2, 0.1 * alpha, 0.5 * alpha);
      ++rep.backtracks;
    }
    if (!accepted) {
      back_to_point();
      rep.iterations = it;
      rep.message = describe("Newton line search failed", it, rep.relative_residual,
                             rep.worst_node, o.tolerance);
      return rep;
    }
    std::swap(u_, trial_);
    std::swap(r_, r_trial_);
    s.keep_point();
    at_point_ = false;
    const double contraction = m > 0 ? std::sqrt(m_trial / m) : 0;
    m = m_trial;
    const auto [rel_new, worst] = s.relative_residual();
    rep.iterations = it;
    rep.relative_residual = rel_new;
    rep.worst_node = worst;
    const bool poor = !(rel_new < kStallGain * rel);  // gained less than 10×
    rel = rel_new;
    // The stopping rule of the header (a kept Jacobian stops only at its floor).
    if (rel_new <= o.resolution ||
        (fresh ? rel_new <= o.tolerance * o.stop_fraction
               : (poor && rel_new <= o.tolerance * o.stop_fraction))) {
      rep.converged = true;
      break;
    }
    if (fresh && poor && rel_new <= o.tolerance) {
      rep.converged = true;
      break;
    }
    // Stalled above the tolerance: the round-off test (cheap: no new
    // Jacobian). Only on a stall: a residual that still falls tenfold per
    // iteration is not at its floor, and stopping it early leaves a bias
    // that the conserved quantities integrate.
    if (poor && rel_new > o.tolerance && s.within_noise()) {
      rep.converged = rep.at_round_off = true;
      break;
    }
    // A kept Jacobian that contracted poorly is refreshed, unless the point
    // is above the tolerance and within the round-off test: there the merit
    // ratio measures the evaluation's rounding, not the Jacobian, and the
    // next iteration either still gains or shows the stall that ends the solve.
    if (poor || !o.reuse_jacobian ||
        (contraction > o.max_contraction && !(rel_new > o.tolerance && s.within_noise())))
      factored_ = false;
  }
  if (!rep.converged && rep.message.empty())
    rep.message = describe("Newton", rep.iterations, rep.relative_residual, rep.worst_node,
                           o.tolerance);
  // The system is at u_ and was last evaluated there.
  return rep;
}

// ---------------------------------------------------------------------------
// Ceres reference.

class CeresSolver final : public CoupledSolver {
 public:
  explicit CeresSolver(CoupledSystem& s);
  CoupledSolveReport solve(CoupledSystem& s, const CoupledSolveOptions& o) override;

 private:
  class Prepare;
  class NodeCost;
  class Stop;

  CoupledSystem* system_;
  std::vector<Vector6> u_, r_, weight_;
  BlockTridiagonal J_;
  std::unique_ptr<Prepare> prepare_;
  std::unique_ptr<ceres::Problem> problem_;
  std::unique_ptr<Stop> stop_;
  ceres::Solver::Options options_;
};

/// Evaluates the system once per Ceres evaluation point.
class CeresSolver::Prepare final : public ceres::EvaluationCallback {
 public:
  explicit Prepare(CeresSolver* s) : s_(s) {}
  void PrepareForEvaluation(bool jacobians, bool) override {
    s_->system_->set_point(s_->u_);
    finite_ = s_->system_->evaluate(s_->r_, jacobians ? &s_->J_ : nullptr);
    if (jacobians) ++evaluations_;
  }
  bool finite_ = true;
  int evaluations_ = 0;

 private:
  CeresSolver* s_;
};

/// Node a's weighted rows, blocks u_{a−1}, u_a, u_{a+1} (those that exist).
class CeresSolver::NodeCost final : public ceres::CostFunction {
 public:
  NodeCost(CeresSolver* s, int a, int n) : s_(s), a_(a) {
    lo_ = a > 0 ? a - 1 : a;
    hi_ = a < n - 1 ? a + 1 : a;
    set_num_residuals(6);
    for (int b = lo_; b <= hi_; ++b) mutable_parameter_block_sizes()->push_back(6);
  }
  int lo() const { return lo_; }
  int hi() const { return hi_; }

  bool Evaluate(double const* const*, double* residuals, double** jacobians) const override {
    if (!s_->prepare_->finite_) return false;
    const Vector6& w = s_->weight_[a_];
    Eigen::Map<Vector6> res(residuals);
    res = w.cwiseProduct(s_->r_[a_]);
    if (!jacobians) return true;
    using RowMajor6 = Eigen::Matrix<double, 6, 6, Eigen::RowMajor>;
    const BlockTridiagonal& J = s_->J_;
    for (int b = lo_; b <= hi_; ++b) {
      double* jb = jacobians[b - lo_];
      if (!jb) continue;
      const Matrix6& block = b == a_ ? J.diag[a_] : (b < a_ ? J.lower[a_] : J.upper[a_]);
      Eigen::Map<RowMajor6> jm(jb);
      jm = w.asDiagonal() * block;
    }
    return true;
  }

 private:
  CeresSolver* s_;
  int a_, lo_ = 0, hi_ = 0;
};

/// The stopping rule of coupled_newton.hpp at the iterate Ceres writes back.
class CeresSolver::Stop final : public ceres::IterationCallback {
 public:
  explicit Stop(CeresSolver* s) : s_(s) {}
  ceres::CallbackReturnType operator()(const ceres::IterationSummary& it) override {
    CoupledSystem& sys = *s_->system_;
    sys.set_point(s_->u_);
    sys.evaluate(s_->r_, nullptr);
    last_ = sys.relative_residual();
    at_round_off_ = false;
    if (it.iteration == 0) {
      previous_ = std::numeric_limits<double>::infinity();
      if (last_.first <= options_->tolerance * options_->stop_fraction)
        return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
      previous_ = last_.first;
      return ceres::SOLVER_CONTINUE;
    }
    const bool stalled = !(last_.first < kStallGain * previous_);
    previous_ = last_.first;
    if (last_.first <= options_->resolution ||
        last_.first <= options_->tolerance * options_->stop_fraction ||
        (stalled && last_.first <= options_->tolerance))
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    if (stalled && sys.within_noise()) {
      at_round_off_ = true;
      return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
    }
    return ceres::SOLVER_CONTINUE;
  }
  const CoupledSolveOptions* options_ = nullptr;
  std::pair<double, int> last_{0, -1};
  bool at_round_off_ = false;

 private:
  CeresSolver* s_;
  double previous_ = std::numeric_limits<double>::infinity();
};

CeresSolver::CeresSolver(CoupledSystem& s) : system_(&s) {
  const int n = s.nodes();
  u_.assign(n, Vector6::Zero());
  r_.assign(n, Vector6::Zero());
  weight_.assign(n, Vector6::Zero());
  J_.resize(n);
  prepare_ = std::make_unique<Prepare>(this);
  ceres::Problem::Options po;
  po.evaluation_callback = prepare_.get();
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  po.manifold_ownership = ceres::TAKE_OWNERSHIP;
  problem_ = std::make_unique<ceres::Problem>(po);
  auto has_rows = [&](int a) { return !s.free_components(a).isZero(); };
  for (int a = 0; a < n; ++a) {
    if (!has_rows(a)) continue;
    auto* cost = new NodeCost(this, a, n);
    std::vector<double*> blocks;
    for (int b = cost->lo(); b <= cost->hi(); ++b) blocks.push_back(u_[b].data());
    problem_->AddResidualBlock(cost, nullptr, blocks);
  }
  for (int a = 0; a < n; ++a) {
    double* x = u_[a].data();
    if (!problem_->HasParameterBlock(x)) continue;
    const Vector6& f = s.free_components(a);
    if (f.isZero()) {
      problem_->SetParameterBlockConstant(x);
    } else if (!(f.array() == 1).all()) {
      std::vector<int> held;
      for (int i = 0; i < 6; ++i)
        if (f[i] == 0) held.push_back(i);
      problem_->SetManifold(x, new ceres::SubsetManifold(6, held));
    }
  }
  stop_ = std::make_unique<Stop>(this);
  ceres::Solver::Options& so = options_;
  so.minimizer_type = ceres::TRUST_REGION;
  so.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  so.initial_trust_region_radius = 1e16;  // μ ≈ 0: Newton steps
  so.max_trust_region_radius = 1e16;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  // The stopping rule decides; Ceres's own tests are set near zero so they
  // never stop it first.
  so.function_tolerance = 1e-30;
  so.gradient_tolerance = 1e-40;
  so.parameter_tolerance = 1e-30;
  so.logging_type = ceres::SILENT;
  so.minimizer_progress_to_stdout = false;
  so.num_threads = 1;
  so.update_state_every_iteration = true;  // Stop reads u_
  so.callbacks.push_back(stop_.get());
}

CoupledSolveReport CeresSolver::solve(CoupledSystem& s, const CoupledSolveOptions& o) {
  CoupledSolveReport rep;
  for (auto& x : u_) x.setZero();
  s.set_point(u_);
  s.evaluate(r_, nullptr);  // at the initial guess: the system's residual_scale()
  // Rows w_a/(τ · scale): O(1) at convergence, every Jacobian column's norm
  // ≫ 1, so that Jacobi scaling normalises all of them (a column of norm
  // ≲ 1 stays unscaled and the normal equations lose accuracy).
  const double scale = o.tolerance * (s.residual_scale() > 0 ? s.residual_scale() : 1.0);
  for (int a = 0; a < s.nodes(); ++a) weight_[a] = s.row_weight(a) / scale;
  options_.max_num_iterations = o.max_iterations;
  stop_->options_ = &o;
  prepare_->evaluations_ = 0;
  ceres::Solver::Summary summary;
  ceres::Solve(options_, problem_.get(), &summary);
  rep.iterations = std::max(0, static_cast<int>(summary.iterations.size()) - 1);
  rep.jacobian_evaluations = prepare_->evaluations_;
  // The final state Ceres wrote back, evaluated.
  s.set_point(u_);
  s.evaluate(r_, nullptr);
  std::tie(rep.relative_residual, rep.worst_node) = s.relative_residual();
  if (rep.relative_residual <= o.tolerance) {
    rep.converged = true;
  } else if (summary.termination_type == ceres::USER_SUCCESS && stop_->at_round_off_) {
    rep.converged = rep.at_round_off = true;
  } else if (rep.iterations > 0 && s.within_noise()) {
    rep.converged = rep.at_round_off = true;  // stopped by Ceres at the floor
  }
  if (!rep.converged) {
    rep.message = describe("Ceres", rep.iterations, rep.relative_residual, rep.worst_node,
                           o.tolerance) +
                  " (ceres: " + ceres::TerminationTypeToString(summary.termination_type) + ": " +
                  summary.message + ")";
    s.set_point(u_);
    s.evaluate(r_, nullptr);
  }
  return rep;
}

}  // namespace

StepStatus solve_time_step(CoupledSolver& solver, CoupledSystem& system,
                           const IntegratorOptions& options, double stop_fraction,
                           double resolution, const char* scheme, double t, double dt) {
  CoupledSolveOptions so;
  so.resolution = resolution;
  so.tolerance = options.tolerance;
  so.max_iterations = options.max_iterations;
  so.reuse_jacobian = options.reuse_jacobian;
  so.stop_fraction = stop_fraction;
  const auto start = std::chrono::steady_clock::now();
  const CoupledSolveReport rep = solver.solve(system, so);
  StepStatus status;
  status.solve_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  status.max_iterations = status.iterations = rep.iterations;
  status.jacobian_evaluations = rep.jacobian_evaluations;
  status.max_residual = rep.relative_residual;
  status.worst_node = rep.worst_node;
  if (!rep.converged) {
    std::ostringstream os;
    os.precision(3);
    os << scheme << " solve: " << rep.message << " (t = " << t << " s, dt = " << dt << " s)";
    status.converged = false;
    status.message = os.str();
  }
  return status;
}

std::unique_ptr<CoupledSolver> make_coupled_solver(NonlinearSolver kind, CoupledSystem& system) {
  if (kind == NonlinearSolver::kCeres) return std::make_unique<CeresSolver>(system);
  return std::make_unique<NewtonSolver>(system.nodes());
}

}  // namespace liebeam::detail
