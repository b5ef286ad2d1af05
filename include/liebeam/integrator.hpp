#pragma once
/// @file integrator.hpp
/// The one interface behind which every time-integration scheme sits
/// (the schemes themselves live in integrators/, one file pair each).
///
/// Drake's pattern: a public, non-virtual step() calls the private
/// do_step() and refuses to go on past a step that did not converge.
/// Integrators never write files; observers read them through this interface
/// and never know which scheme ran.

#include <memory>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "liebeam/beam_model.hpp"
#include "liebeam/detail/bytes.hpp"
#include "liebeam/discretisation.hpp"
#include "liebeam/retraction.hpp"

namespace liebeam {

/// Time-integration schemes.
enum class Scheme {
  kExplicit,        ///< explicit-in-strain variational scheme, docs/design.md §2
  kImplicit,        ///< implicit (midpoint-type) variational scheme, docs/design.md §3
  kEnergyMomentum,  ///< energy–momentum scheme (not symplectic), docs/design.md §3
};
const char* to_string(Scheme s);
bool parse_scheme(const std::string& s, Scheme* out);

/// Which nonlinear solver a scheme's step uses (integrators/coupled_newton.hpp).
enum class NonlinearSolver {
  /// liebeam's own: for the coupled schemes Newton's method on the square
  /// block-tridiagonal system (block LU with fixed-size 6×6 blocks,
  /// simplified Newton, line search, no allocation); for the explicit scheme
  /// a direct Newton per node on its three rotational rows, the three
  /// linear ones solved in closed form (explicit_scheme.hpp (2.5)–(2.9)).
  kNewton,
  /// Ceres: ceres::Solve (Levenberg–Marquardt as Newton, sparse normal
  /// Cholesky) for the coupled schemes, ceres::TinySolver for the explicit
  /// one. The reference the native path is tested against; slower.
  kCeres,
};
const char* to_string(NonlinearSolver s);
bool parse_solver(const std::string& s, NonlinearSolver* out);

/// Options of a time integrator. Every field is checked by validate().
struct IntegratorOptions {
  /// Which scheme.
  Scheme scheme = Scheme::kExplicit;
  /// Which retraction τ: se(3) → SE(3). Cayley is cheaper; exp makes
  /// piecewise-constant strains exact.
  RetractionKind map = RetractionKind::kCayley;
  /// Time step Δt [s]. Must be > 0 and, for the explicit scheme, at most the
  /// stable estimate (stable_time_step()) unless allow_unstable_time_step.
  double dt = 1e-4;
  /// Relative residual at which a step's nonlinear solve stops, in the
  /// kinetic-energy norm. Explicit scheme, per node: ‖r‖_{𝕁⁻¹} ≤ tolerance ·
  /// ‖p‖_{𝕁⁻¹}. Coupled schemes, per node, relative to the magnitudes of the
  /// terms that cancel in its equation (each scheme's header). Round-off is
  /// near 1e-15; 1e-13 keeps energy drift invisible over 1e6 steps. On stiff
  /// steps a coupled solve can stall at its rounding floor above 1e-13; such
  /// a step is accepted by the scheme's round-off test (energy_momentum_scheme.hpp
  /// (3.14)) or fails. Raise it to trade accuracy of the conserved
  /// quantities for speed (each decade saves about one iteration per step).
  double tolerance = 1e-13;
  /// Iteration cap of a step's solve (per node for the explicit scheme;
  /// Newton iterations of the coupled solve, or Levenberg–Marquardt ones
  /// with the Ceres solver); hitting it fails the attempt (and the coupled
  /// schemes then subdivide the step, max_subdivisions).
  int max_iterations = 20;
  /// Run even when dt exceeds the stable estimate (for stability studies).
  bool allow_unstable_time_step = false;
  /// Nonlinear solver of each step, every scheme. Newton is the fast
  /// default; Ceres is the reference (same equations, same stopping test;
  /// tests/coupled_newton_test.cpp, explicit_scheme_test.cpp).
  NonlinearSolver solver = NonlinearSolver::kNewton;
  /// Newton solver of the coupled schemes: keep the factorised Jacobian
  /// across iterations and steps while each iteration leaves at most 3 % of
  /// the residual (simplified Newton: an iteration then costs a residual and
  /// a back-substitution); false refactors it at every iteration (plain
  /// Newton, quadratic convergence). Same equations, same stopping test.
  bool reuse_jacobian = true;
  /// Coupled schemes: a step whose solve fails is retried as two steps of
  /// Δt/2 of the same scheme, recursively down to Δt/2^max_subdivisions
  /// (0 = never); every accepted sub-step is an exact step of the scheme, so
  /// conservation is untouched and the output grid stays at Δt. Only when
  /// that fails too does the step fail. 0 … 30.
  int max_subdivisions = 6;
  /// Threads for the element evaluations of the coupled schemes (OpenMP;
  /// used when the mesh has at least 64 elements per thread). Results do not
  /// depend on it (bitwise). ≥ 1.
  int threads = 1;

  /// Throws std::invalid_argument "dt = -1 violates dt > 0".
  void validate() const;
};

/// How a step ended (Ceres-like Summary of one time step).
struct StepStatus {
  bool converged = true;
  /// Largest number of solver iterations over the nodes (coupled schemes:
  /// of one solve; over the sub-steps of a subdivided step).
  int max_iterations = 0;
  /// Solver iterations in all (coupled schemes: summed over the sub-steps;
  /// explicit scheme: max_iterations).
  int iterations = 0;
  /// How many times the step was halved (0: solved at Δt).
  int subdivisions = 0;
  /// Coupled schemes: Jacobian evaluations (and factorisations) in all; with
  /// reuse_jacobian most steps need none. 0 for the explicit scheme.
  int jacobian_evaluations = 0;
  /// Largest final relative residual over the nodes.
  double max_residual = 0;
  /// Node with the largest residual (or the failing node); −1 for schemes
  /// that solve all nodes together.
  int worst_node = -1;
  /// Wall time spent in the nonlinear solver(s) of this step [s].
  double solve_seconds = 0;
  /// The step converged but its state is not finite (Integrator::step()).
  bool non_finite = false;
  /// Empty when converged; otherwise says why, with the numbers.
  std::string message;
};

/// The scheme's discrete energy and momentum after the last step, in the
/// scheme's own definitions (docs/design.md §2 for the explicit one).
struct Diagnostics {
  double time = 0;
  double kinetic = 0;
  double potential = 0;      ///< stored (strain) energy
  double external_work = 0;  ///< work done by the loads and driven ends since t = 0
  double dissipated = 0;     ///< energy removed by damping since t = 0 (≥ 0)
  Vector6 momentum = Vector6::Zero();  ///< spatial (angular about origin, linear)
  /// Conserved quantity: kinetic + potential + dissipated − external_work.
  double total() const { return kinetic + potential + dissipated - external_work; }
};

/// Raised by Integrator::step() when a step does not converge.
class StepFailure : public std::runtime_error {
 public:
  StepFailure(long step, StepStatus status);
  long step() const { return step_; }
  const StepStatus& status() const { return status_; }

 private:
  long step_;
  StepStatus status_;
};

/// A time integrator of the discrete beam.
class Integrator {
 public:
  virtual ~Integrator() = default;
  Integrator(const Integrator&) = delete;
  Integrator& operator=(const Integrator&) = delete;

  /// Advances one step of options().dt. A coupled scheme whose solve fails
  /// subdivides the step (IntegratorOptions::max_subdivisions). Throws
  /// StepFailure (state unchanged) if it still does not converge, and
  /// StepFailure naming the node if the new state is not finite (state then
  /// as the step left it, steps() not advanced); never continues silently.
  const StepStatus& step();

  /// Number of steps taken; time() = steps() · dt (plus the part of a
  /// subdivided step already taken, while it is being taken).
  long steps() const { return steps_; }
  double time() const { return static_cast<double>(steps_) * options_.dt + sub_time_; }
  const IntegratorOptions& options() const { return options_; }
  const Discretisation& discretisation() const { return disc_; }
  const StepStatus& last_status() const { return last_status_; }

  /// Node poses g_a at time().
  virtual const std::vector<Se3>& poses() const = 0;
  /// Body twists ξ_a of the last step (the initial velocity before any step).
  virtual const std::vector<Vector6>& twists() const = 0;
  /// Energy and momentum at time().
  virtual Diagnostics diagnostics() const = 0;

  /// The state after steps() steps, as bytes: what resume() needs to go on
  /// from here (poses, twists, momenta, the predictor's history, the
  /// accumulated work and dissipation, the load vectors). A coupled scheme
  /// then drops its kept Jacobian, as a resumed one starts without it, so
  /// that a run resumed from these bytes continues bit for bit as this one.
  /// Call it between steps (liebeam simulate: [output] checkpoint_every).
  std::string checkpoint();
  /// Continues from a checkpoint() of an integrator built from the same
  /// model, initial conditions and options. Throws std::runtime_error when
  /// the bytes are cut or are another scheme's or another mesh's.
  void resume(std::string_view bytes);

  /// Replaces the vector of model load `index` (BeamModel::loads order;
  /// Load::vector, its profile unchanged) from time() on: the next step
  /// j → j+1 takes both L(t_j) and L(t_{j+1}) with the new vector, in every
  /// scheme, and external_work integrates it along that step as any load.
  /// This is how a force that depends on the state reaches the schemes (a
  /// hammer, excitation.hpp: the force for step j → j+1 computed from g^j
  /// between the steps). No allocation. Throws std::out_of_range for a bad index.
  void set_load_vector(int index, const Vector3& vector);
  /// The same for loads first, first+1, … (one refresh of the scheme's loads).
  void set_load_vectors(int first, std::span<const Vector3> vectors);

 protected:
  Integrator(Discretisation disc, IntegratorOptions options);

 private:
  /// One step of size h from time() (h = options().dt, or a fraction of it
  /// when the step is subdivided; only schemes that supports_subdivision()
  /// see h ≠ dt). Leaves the state unchanged when it does not converge.
  virtual StepStatus do_step(double h) = 0;
  /// Re-reads the loads at time() into what the scheme keeps of L(t_j).
  virtual void refresh_loads() = 0;
  /// Whether do_step takes any h (then save_state / restore_state are real).
  virtual bool supports_subdivision() const { return false; }
  /// Keeps / restores the whole state (a subdivided step that fails half way
  /// is rolled back to where it began).
  virtual void save_state() {}
  virtual void restore_state() {}
  /// The scheme's state for checkpoint() / resume(): every member that the
  /// next step reads and that is not fixed by construction; read_state()
  /// also drops what the solver kept (it is then as after construction).
  virtual void write_state(detail::ByteWriter& out) const = 0;
  virtual void read_state(detail::ByteReader& in) = 0;
  /// Drops what the solver keeps between steps (a factorised Jacobian).
  virtual void forget_solver_state() {}
  /// Two steps of h/2, each subdivided again if it fails, down to `depth`
  /// levels below options().dt.
  StepStatus subdivide(double h, int depth);
  /// Throws StepFailure naming the node and the quantity if a pose or a
  /// twist is not finite after a converged step (no output records one).
  void check_state(StepStatus* s) const;

  Discretisation disc_;
  IntegratorOptions options_;
  long steps_ = 0;
  double sub_time_ = 0;  ///< time taken so far inside a subdivided step
  StepStatus last_status_;
};

/// Builds the integrator that options.scheme names. Validates the model,
/// the initial conditions and the options; throws std::invalid_argument with
/// a message naming the culprit (for an explicit scheme above its stable
/// time step, the message gives the estimate).
std::unique_ptr<Integrator> make_integrator(const BeamModel& model,
                                            const InitialConditions& initial,
                                            const IntegratorOptions& options);

/// Stability estimate of the explicit scheme (linear, about the reference
/// state): Δt ≤ 2/ω_max with ω_max² the largest of
/// <pre>
///   axial     4 EA/(ρA ℓ²)          torsion  4 GI_t/(ρJ₁ ℓ²)
///   shear–rotation (each plane)  4 κGA/(ρA ℓ²) + 4 EI/(ρJ ℓ²) + κGA/ρJ
/// </pre>
/// over elements (ℓ the shortest element length). The last is an upper bound
/// of the coupled Timoshenko branch (trace of its 2×2 dispersion matrix).
/// With Kelvin–Voigt damping (retardation time τ, the largest of the branch's
/// components) the explicit viscous stress lowers each branch's limit to
/// Δt ≤ √(τ² + 4/ω²) − τ; mass-proportional damping leaves it unchanged.
double stable_time_step(const BeamModel& model);

}  // namespace liebeam
