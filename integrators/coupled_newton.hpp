#pragma once
/// @file coupled_newton.hpp
/// The nonlinear solver shared by the coupled schemes (implicit_scheme.hpp,
/// energy_momentum_scheme.hpp; internal, not installed), in the manner of
/// Drake's ImplicitIntegrator: a scheme supplies its rows, its block
/// Jacobians and its round-off tests (a CoupledSystem); this layer owns the
/// linear algebra, the iteration, the reuse of the Jacobian, the globalisation
/// and the stopping rule.
///
/// The system: per node a, six rows r_a(x) and six tangent coordinates u_a
/// of the unknown x_a = x0_a ⊞ u_a (the scheme defines ⊞ and which
/// components it holds: a pinned node's translation, a clamped node's all,
/// a driven pin's v, which follows its ω). The Jacobian is block-tridiagonal,
/// J_ab = ∂r_a/∂u_b for |a − b| ≤ 1, with held rows and columns zero; the
/// solvers complete held components with identity rows.
///
/// Two solvers behind one interface (IntegratorOptions::solver):
///   - kNewton (default): Newton's method on the square system, each step a
///     block LU (block Thomas) of J with fixed-size 6×6 blocks and partial
///     pivoting inside each pivot block; no allocation inside a solve.
///     Simplified Newton: the factorisation is kept across iterations and
///     steps while each iteration contracts the residual by at least
///     `max_contraction` (else it is refreshed; not above the tolerance at a
///     point within the system's round-off test, where the contraction
///     measures rounding). Globalised by a backtracking line search on the
///     merit ½ Σ_a ‖w_a ⊙ r_a‖² (w the scheme's row weights): a kept
///     Jacobian's full step that does not decrease the merit is a stall, and
///     ends the solve at a point within the tolerance or within the round-off
///     test; otherwise it is retried with a fresh Jacobian, then shortened
///     (Armijo, quadratic interpolation). At the rounding floor no step
///     decreases the merit; a fresh Newton step that does not is then
///     checked by the system's round-off test and, within 1000× the
///     tolerance, by an empirical one (the residual moves by a quarter of
///     itself under a step 1024 times shorter than Newton's: the correction
///     is below what the evaluation resolves), and the point is accepted if
///     either holds. Farther out a nearly singular Jacobian makes δ/1024
///     large enough to move any residual, so there the line search goes on
///     (and the step fails, to be subdivided, if it cannot decrease the
///     merit).
///   - kCeres (reference): one ceres::Problem over the u_a, built once
///     (a cost per node with blocks u_{a−1}, u_a, u_{a+1}; held components
///     by SubsetManifold; the system evaluated once per point in an
///     EvaluationCallback), Levenberg–Marquardt with a 1e16 trust region
///     (Newton steps), SPARSE_NORMAL_CHOLESKY, rows w_a/(tolerance ·
///     residual_scale) so that Ceres's Jacobi scaling 1/(1 + ‖column‖)
///     normalises every column, stopping by the same rule in an
///     IterationCallback.
///
/// Stopping rule (both solvers), with ρ = the system's relative residual
/// (its (3.10)-type test) and the tolerance τ:
///   stop when ρ ≤ resolution (CoupledSolveOptions: a scheme's choice), when
///   ρ ≤ τ · stop_fraction, or when ρ ≤ τ and the last iteration gained less
///   than 10× (stalled); when stalled above τ after at least one iteration,
///   accept if the system's round-off test (its (3.14)-type test) holds;
///   otherwise go on, and fail after max_iterations. After an iteration with
///   a kept (older) Jacobian the second test asks for a stall as well: such
///   an iteration converges linearly, its error has a
///   direction that repeats from step to step, and stopping it on a good
///   gain leaves a bias that the conserved quantities integrate (2e-12
///   against 8e-15 over 2000 implicit steps); stopped at its floor, what is
///   left is rounding noise, as after a Newton step.
/// Both solvers solve the same equations to the same test: conservation does
/// not depend on the choice, only the cost does.

#include <Eigen/LU>

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "liebeam/integrator.hpp"
#include "liebeam/se3.hpp"

namespace liebeam::detail {

/// Block-tridiagonal matrix with 6×6 blocks; row a holds lower[a] = J_{a,a−1}
/// (unused for a = 0), diag[a] = J_aa and upper[a] = J_{a,a+1} (unused for
/// the last row).
struct BlockTridiagonal {
  std::vector<Matrix6> lower, diag, upper;
  void resize(int n);
  int size() const { return static_cast<int>(diag.size()); }
  void set_zero();
};

/// Block LU of a block-tridiagonal matrix (block Thomas algorithm):
/// <pre>
///   S_0 = D_0,  S_a = D_a − L_a C_{a−1},  C_a = S_a⁻¹ U_a
///   forward  y_a = S_a⁻¹ (b_a − L_a y_{a−1}),   backward  x_a = y_a − C_a x_{a+1}
/// </pre>
/// Each pivot block S_a by partial-pivot LU, which forms S_a⁻¹ once per
/// factorisation (the solves then apply it: one 6×6 product a block); no
/// pivoting between blocks (the coupled schemes' Jacobians are dominated by
/// M/Δt plus a stiffness-like coupling, for which block elimination is
/// stable).
class BlockThomas {
 public:
  void resize(int n);
  /// Factors J. Returns false (and says why in *why, if given) when a pivot
  /// block is singular to working precision or not finite.
  bool factor(const BlockTridiagonal& J, std::string* why = nullptr);
  /// x ← J⁻¹ x for the last factored J.
  void solve(std::span<Vector6> x) const;

 private:
  /// L_a, C_a = S_a⁻¹ U_a and S_a⁻¹ (formed once per factorisation: a 6×6
  /// product per block and solve instead of two triangular solves; the solve
  /// is the chord iteration's direction, its accuracy that of the
  /// preconditioner, not of the equations).
  std::vector<Matrix6> lower_, coupling_, pivot_inverse_;
};

/// What a coupled scheme gives the solver (file comment).
class CoupledSystem {
 public:
  virtual ~CoupledSystem() = default;
  virtual int nodes() const = 0;
  /// 1 for the tangent components of node a that are unknowns, 0 for held ones.
  virtual const Vector6& free_components(int a) const = 0;
  /// Moves the iterate to x0 ⊞ u (held components of u are zero).
  virtual void set_point(std::span<const Vector6> u) = 0;
  /// Evaluates the rows at the current iterate into r (held rows zero) and,
  /// if J is non-null, the blocks ∂r_a/∂u_b (held rows and columns zero).
  /// Returns false if anything is not finite.
  virtual bool evaluate(std::span<Vector6> r, BlockTridiagonal* J) = 0;
  /// Row weights of node a (the merit function; Ceres's rows).
  virtual const Vector6& row_weight(int a) const = 0;
  /// A global size of the weighted rows' terms, fixed for this solve (Ceres's
  /// row scaling; any positive number for the native solver). Valid after
  /// the solve's first evaluate(), which both solvers make at u = 0.
  virtual double residual_scale() const = 0;
  /// The scheme's relative residual at the last evaluate() and its worst node
  /// (∞ for non-finite).
  virtual std::pair<double, int> relative_residual() const = 0;
  /// The scheme's round-off acceptance at the current iterate (it must have
  /// been evaluated there). The magnitudes |∂r/∂u| it needs may come from
  /// the last Jacobian evaluated at a nearby point.
  virtual bool within_noise() = 0;
  /// The current iterate is the solver's last accepted point: a system that
  /// can keeps its evaluation so that restore_point() needs none.
  virtual void keep_point() {}
  /// Returns to the kept point, evaluated there; false if nothing is kept
  /// (the solver then sets the point and evaluates it).
  virtual bool restore_point() { return false; }
};

/// Options of one solve (the scheme fills them from IntegratorOptions).
struct CoupledSolveOptions {
  /// τ of the stopping rule (IntegratorOptions::tolerance).
  double tolerance = 1e-13;
  /// Iteration cap (IntegratorOptions::max_iterations); reaching it fails.
  int max_iterations = 20;
  /// Stop at once below tolerance · stop_fraction; between that and the
  /// tolerance only once stalled. 1: stop as soon as ρ ≤ τ (energy–momentum);
  /// 0.01: go on to round-off if Newton still gains (implicit).
  double stop_fraction = 1;
  /// Stop at once, a kept Jacobian's iteration without a stall, at a
  /// relative residual ≤ resolution. 0 (implicit): iterate to the floor,
  /// whose residual the momentum balance integrates. 8ε (energy–momentum):
  /// its momentum map is (3.2) of the computed ζ, exact whatever the residual,
  /// and its energy balance moves by r·ζ per step, at ε of the terms'
  /// magnitudes (piano C4, 1 s: 1.1e-13 of K + V with 3.7 iterations and
  /// 0.07 Jacobians a step). Not larger: a kept Jacobian's residual repeats
  /// its direction from step to step, so r·ζ adds up (32ε: 4e-13 with 8 %
  /// fewer iterations; 1e-13: 2e-12).
  double resolution = 0;
  /// Newton only: keep the factorised Jacobian across iterations and steps
  /// while every iteration leaves at most max_contraction of the weighted
  /// residual (√ of the merit ratio); false refreshes it every iteration
  /// (plain Newton).
  bool reuse_jacobian = true;
  /// Largest residual ratio of an iteration with a kept Jacobian before it is
  /// refreshed (not at a point above the tolerance that passes the system's
  /// round-off test). 3e-2: a kept Jacobian then still gains 1.5 digits per
  /// iteration, which keeps the iteration count near that of plain Newton
  /// plus one while saving the factorisation.
  double max_contraction = 3e-2;
};

/// How a solve ended (a Ceres-like summary).
struct CoupledSolveReport {
  bool converged = false;
  /// Iterations (Newton steps or Levenberg–Marquardt iterations).
  int iterations = 0;
  /// Jacobian evaluations and factorisations (Newton; Ceres: its evaluations).
  int jacobian_evaluations = 0;
  int factorisations = 0;
  /// Shortened line-search steps (Newton).
  int backtracks = 0;
  /// Final relative residual and its node.
  double relative_residual = 0;
  int worst_node = -1;
  /// True when accepted by the round-off test above the tolerance.
  bool at_round_off = false;
  /// Why it stopped, with the numbers (empty on plain convergence).
  std::string message;
};

/// A solver for CoupledSystem.
class CoupledSolver {
 public:
  virtual ~CoupledSolver() = default;
  /// Solves from u = 0 (the system's initial guess); on return the system's
  /// iterate is the last accepted point, evaluated there.
  virtual CoupledSolveReport solve(CoupledSystem& system, const CoupledSolveOptions& options) = 0;
  /// Forgets any kept factorisation (the equations changed: another Δt, a
  /// restored state).
  virtual void invalidate() {}
};

/// The solver `kind` names, sized for `system` (Ceres builds its problem here).
std::unique_ptr<CoupledSolver> make_coupled_solver(NonlinearSolver kind, CoupledSystem& system);

/// One time step's solve as both coupled schemes run it: `solver` on
/// `system` with the tolerance, iteration cap and Jacobian reuse of
/// `options` and the given stop_fraction and resolution, timed; returns the
/// StepStatus
/// (iterations, Jacobian evaluations, residual, worst node, solve time; on
/// failure converged = false and the message "<scheme> solve: <why> (t = …,
/// dt = …)").
StepStatus solve_time_step(CoupledSolver& solver, CoupledSystem& system,
                           const IntegratorOptions& options, double stop_fraction,
                           double resolution, const char* scheme, double t, double dt);

/// The tangent coordinates of a driven pin's unknown x = (ω, v(ω)) (see
/// driven_pin.hpp): column transform of a Jacobian block in x to one in u,
/// J [I 0; ∂v/∂ω 0].
inline Matrix6 driven_pin_columns(const Matrix6& J, const Matrix3& dv_dw) {
  Matrix6 out = Matrix6::Zero();
  out.leftCols<3>() = J.leftCols<3>() + J.rightCols<3>() * dv_dw;
  return out;
}

}  // namespace liebeam::detail
