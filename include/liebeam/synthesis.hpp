#pragma once
/// @file synthesis.hpp
/// Modal synthesis of the prestressed string [docs/design.md §4; docs/sound.md]: the
/// exact-in-time solution of the linearised discrete string (modes.hpp),
/// mode by mode, driven by an Excitation and recorded at pickups.
///
/// Model. With M-normalised modes φ_n (φ_nᵀ M φ_m = δ_nm) the displacement
/// is u(t) = Σ_n q_n(t) φ_n and each modal coordinate obeys
/// <pre>
///   q̈_n + 2σ_n q̇_n + ω_n² q_n = e_n F(t),   e_n = d · φ_n(x0)        (1)
/// </pre>
/// F(t) the force [N] along the excitation direction d at x0 = position · L,
/// φ_n(x0) the nodal translations of the mode linearly interpolated at x0
/// (the point force is shared by the two neighbouring nodes with the same
/// weights: virtual work is consistent). σ_n = decay_rate(losses, …, ω_n,
/// k_n) with k_n = nπ/L, L the physical (stretched) length: the losses are
/// functions of the wave in the stretched string, where T and μ are given.
///
/// Modes used. The transverse (and, if below the cut, shear) modes of the
/// plane(s) in which d has a component — plane E₂ for d = E₂, both for a
/// general d ⟂ E₁. Axial and torsional modes are not excited: at the
/// straight prestressed equilibrium (R = I) they are exactly uncoupled from
/// a transverse force. Only modes with f_n < sample_rate / 2 are kept, and
/// at most `audio.modes` of them (lowest first) when > 0: the output is then
/// a sum of partials below the output Nyquist frequency, and the internal
/// signal is decimated by taking every `oversampling`-th sample (no filter
/// is needed: after the excitation has ended each q_n is a damped sinusoid
/// below Nyquist; the internal steps serve the excitation — the contact and
/// the sampling of F(t) — not the bandwidth).
///
/// Exact update over one internal step h = 1/(rate · oversampling), with F
/// linear over the step (first-order hold: F_j at t_j, F_{j+1} at t_{j+1}):
/// <pre>
///   x_{j+1} = Φ(h) x_j + Γ₀ F_j e_n + Γ₁ F_{j+1} e_n,    x = (q, q̇)      (2)
///   Φ(h) = e^{−σh} [ c + σ s/ω_d     s/ω_d        ]   c = cos ω_d h, s = sin ω_d h,
///                  [ −ω² s/ω_d       c − σ s/ω_d  ]   ω_d = √(ω² − σ²)
///   A₀ = ∫₀ʰ Φ(τ) b dτ = ( (1 − Φ₁₁)/ω², Φ₁₂ ),  b = (0, 1)
///   A₁ = (1/h) ∫₀ʰ τ Φ(τ) b dτ,   Γ₀ = A₁,  Γ₁ = A₀ − A₁
/// </pre>
/// exact for any piecewise-linear F (σ < ω required: strings are far
/// underdamped). (A₁)₁ = Φ₁₂ − (A₀)₀/h; (A₁)₀ = (1/h)∫ τ g(τ) dτ, g = Φ₁₂(τ),
/// by Gauss–Legendre (10 points on panels with ω·width ≤ 1: round-off
/// accurate; its closed form cancels catastrophically for ωh ≪ 1).
///
/// Excitations:
/// - pluck "release": u(0) = the static deflection under a point force at
///   x0, scaled so that d·u(x0) = amplitude: q_n(0) = P e_n/ω_n² with
///   P = amplitude / Σ e_m²/ω_m² summed over all transverse modes of the
///   plane(s), also those above Nyquist (K⁻¹ = Σ φφᵀ/ω²: the static
///   solution before the truncation; the shear branch, at MHz and never
///   synthesised, is left out); q̇_n(0) = 0. The discrete deflection falls
///   short of the triangle by a local dip at the loaded node (≈ 1.3/N of
///   the amplitude, tested), so the partials are ≈ 0.65 % above the
///   triangle's at N = 200.
/// - pluck "pulse": F(t) = pulse_force · ½(1 − cos 2πt/T_p), t < T_p,
///   sampled at the internal steps (linear in between: O(h²)).
/// - force-file: F(t) of read_force_file() at the internal steps.
/// - strike: a hammer of mass M_H at y_H (along d) starts in contact
///   (δ = 0) at t = 0 with velocity v0 toward the string; felt force
///   F = K δ₊^p, δ = y_H − d·u(x0). Per internal step, with F linear over
///   the step, the hammer is integrated exactly too,
///   <pre>
///     y_{j+1} = y_j + h v_j − h²(F_j/3 + F_{j+1}/6)/M_H,   v_{j+1} = v_j − h(F_j + F_{j+1})/(2M_H)
///   </pre>
///   so the only unknown is F_{j+1}: δ_{j+1} = δ* − D F_{j+1} (δ* the
///   compression with F_{j+1} = 0, D = Σ e_n² (Γ₁)₀ + h²/(6M_H) > 0), and
///   F_{j+1} = K [δ* − D F_{j+1}]₊^p is solved for u = δ_{j+1} by Newton on
///   K D u^p + u − δ* = 0 from u = δ* (increasing and convex: monotone
///   convergence). This is the trapezoidal-in-force (first-order-hold)
///   coupled scheme: the hammer and every mode are exact for the
///   interpolated force, which is O(h²) from the true one; hammer + string
///   energy is conserved to O(h²) (tested) for a lossless string.
///
/// Outputs (every oversampling-th internal step, channel p at x_p = pickup·L;
/// the bridge force is one channel whatever the pickups):
/// <pre>
///   displacement  Σ q_n d_o·φ_n(x_p)     velocity  Σ q̇_n d_o·φ_n(x_p)
///   bridge force  Σ q_n b_n,   b_n = −d_oᵀ ∂²V/∂r_N ∂ε · φ_n            (3)
/// </pre>
/// d_o = audio.direction; (3) is the linearised transverse force the string
/// exerts on the end pin (s = L), −∂V/∂r_N, from the last element's discrete
/// stress: the mixed second derivative of the element energy in the pin's
/// spatial translation r_N and the perturbations ε of its two nodes (nested
/// automatic differentiation, as in modes.cpp). Its continuum limit is
/// −T w′(L) (+ EI w‴(L)). The axial bridge force is the expansion of the
/// same quantity as `simulate` records, F_ax(q) = −E₁·R_{N−1} n_{N−1} − (−T)
/// (excitation.hpp), in the coordinates of second_order.hpp:
/// <pre>
///   F_ax = Σ_n β_n q_n  [+ Σ_k β_k q⁽²⁾_k + Σ_{m≤n} P_mn q_m q_n at order 2]   (3a)
/// </pre>
/// β = ∇F_ax · φ, P = ½ φᵀ ∇²F_ax φ (×2 for m ≠ n), by nested Jets on the last
/// element; the quadratic part is evaluated as ½ yᵀ∇²F_ax y with y the
/// order-1 motion of that element's dofs (rank ≤ 12: O(M) per sample). For
/// the straight string β_n = 0 for every transverse mode (reflection
/// symmetry): at order 1 the axial force is zero; its first term is of
/// order 2.
///
/// Order 2 (`SynthOptions::order = 2`; Volterra series, Hélie & Hasler 2004,
/// realised as a cascade). The second-order model M q̈ + K q + N₂(q, q) +
/// G₂(q, q̇, q̈) = f (second_order.hpp) with q = q⁽¹⁾ + q⁽²⁾, q⁽¹⁾ = Σ_n a_n φ_n
/// the order-1 solution above (a_n = its q_n) and q⁽²⁾ = Σ_k b_k φ_k the
/// response to the quadratic terms of q⁽¹⁾, in the modes k they reach:
/// <pre>
///   b̈_k + 2σ_k ḃ_k + ω_k² b_k = s_k(t),                                      (4)
///   s_k = −Σ C_kmn a_m a_n − Σ D_kmn ȧ_m ȧ_n − Σ E_kmn a_m ä_n,
///   C_kmn = φ_kᵀ N₂(φ_m, φ_n),   D_kmn = φ_kᵀ B(φ_m, φ_n),   E_kmn = φ_kᵀ G₂(φ_m, 0, φ_n),
///   B the symmetric bilinear form of G₂(0, q̇, 0),   ä_n = e_n F − ω_n² a_n − 2σ_n ȧ_n
/// </pre>
/// (sums over order-1 modes; C, D symmetric in m, n and stored once per pair).
/// s_k is sampled at the internal steps from the order-1 state and (4) is
/// advanced by the exact update (2) with s in place of e_n F: exact for a
/// source linear over the step, O(h²) for the true one. Which k: the axial
/// and torsional modes. By the two reflection symmetries of the straight
/// string a product of two transverse modes of one plane is even in both and
/// reaches only axial modes; a product across the planes (a general
/// excitation direction) reaches only torsional ones; no other mode is
/// reached (tests/volterra_test.cpp checks all of them). Selection: for the
/// uniform string C_kmn ≠ 0 only for k = |m − n| and k = m + n (a transverse
/// pair drives the axial modes of its sum and difference wavenumbers), so
/// there are about M² terms for M order-1 modes. All reached modes are kept,
/// also those above the output Nyquist frequency: their quasi-static response
/// is what cancels the local stretching ½w′(L)² in (3a) (dropping them would
/// create spurious phantom partials); terms with |coefficient| below 1e-9 of
/// the largest (D and E scaled by ω_m ω_n, ω_n²) are zero by symmetry and
/// dropped. Initial state: a release starts from the static solution of the
/// order-2 problem, ω_k² b_k(0) = −Σ C_kmn a_m(0) a_n(0) (the full string's
/// release is its static deflection); otherwise b = ḃ = 0. Losses: σ_k = b1
/// (decay, t60; the b2 term acts on transverse motion only, as in
/// `simulate`); 0 for none; `physical` losses are refused at order 2 (their
/// laws are for transverse waves). The hammer (strike) sees the order-1
/// displacement (e_k = 0 for the reached modes). Outputs add the order-2
/// modes' weights: displacement and velocity (exactly linear in q, eq. 20)
/// and the transverse bridge force (no quadratic part: it is odd in the
/// transverse motion) have no further term; the axial force has P in (3a).
/// What order 2 gives and misses: the axial motion and the longitudinal
/// force driven by transverse pairs — phantom partials at f_m ± f_n and the
/// tension's DC and 2f_n parts; not the pitch glide or any change of the
/// transverse motion, which are of order 3.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "liebeam/audio.hpp"
#include "liebeam/beam_model.hpp"
#include "liebeam/modes.hpp"  // StringSetup
#include "liebeam/retraction.hpp"

namespace liebeam {

/// [synth]: how `liebeam synth` solves the string.
struct SynthOptions {
  /// Volterra order: 1 = the linear modal synthesis (1)–(3); 2 adds the
  /// order-2 response (4) and the quadratic output terms (3a).
  int order = 1;
  void validate() const;  ///< throws std::invalid_argument unless order ∈ {1, 2}
};

/// One term c x_m y_n of a quadratic form in the order-1 modal state.
struct QuadraticTerm {
  int k = 0;  ///< the order-2 mode it drives
  int m = 0, n = 0;  ///< order-1 modes
  double c = 0;
};

/// The order-2 part of a basis: the modes q⁽²⁾ lives in and the terms of (4)
/// and (3a) (file comment). Empty at order 1.
struct SecondOrderModes {
  std::vector<double> omega;      ///< ω_k [rad/s], ascending
  std::vector<double> sigma;      ///< σ_k [1/s]
  std::vector<int> n;             ///< Mode::n
  std::vector<ModeKind> kind;     ///< axial or torsional
  std::vector<int> mode;          ///< index in compute_modes()'s list
  std::vector<std::vector<double>> pickup;  ///< as ModalBasis::pickup
  std::vector<double> bridge;               ///< as ModalBasis::bridge
  std::vector<double> axial_bridge;         ///< β_k of (3a)
  std::vector<double> initial;              ///< b_k(0)
  std::vector<QuadraticTerm> stiffness;     ///< s_k −= c a_m a_n (C; m ≤ n, c doubled for m < n)
  std::vector<QuadraticTerm> gyroscopic;    ///< s_k −= c ȧ_m ȧ_n (D; likewise)
  std::vector<QuadraticTerm> inertial;      ///< s_k −= c a_m ä_n (E; all ordered pairs)
  /// The quadratic part of (3a) as a form of rank ≤ 12: Σ P_mn a_m a_n = yᵀ W y,
  /// y = S a the order-1 motion of the last element's dofs, W = ½∇²F_ax,
  /// both restricted to the r dofs where some order-1 mode is not zero.
  Eigen::MatrixXd axial_bridge_hessian;  ///< W, r × r
  Eigen::MatrixXd axial_bridge_shapes;   ///< S, r × (order-1 modes)
  int candidates = 0;             ///< modes examined (axial and torsional)
  int pairs = 0;                  ///< order-1 mode pairs m ≤ n
  double setup_seconds = 0;       ///< SecondOrderModel + coefficients

  int size() const { return static_cast<int>(omega.size()); }
  /// Terms evaluated per internal step: C, D and E.
  long source_terms() const {
    return static_cast<long>(stiffness.size() + gyroscopic.size() + inertial.size());
  }
};

/// The exact update (2) of one damped oscillator q̈ + 2σq̇ + ω²q = f(t) over a
/// step h for f linear over the step: x(h) = phi x(0) + gamma0 f(0) + gamma1 f(h).
struct OscillatorStep {
  double phi[2][2] = {{1, 0}, {0, 1}};
  double gamma0[2] = {0, 0};  ///< Γ₀ = A₁: weight of f at the start of the step
  double gamma1[2] = {0, 0};  ///< Γ₁ = A₀ − A₁: weight of f at its end

  /// Throws std::invalid_argument unless ω > 0, 0 ≤ σ < ω, h > 0 (all finite).
  static OscillatorStep make(double omega, double sigma, double h);
};

/// The modes as the synthesis sees them (one entry per mode used).
struct ModalBasis {
  std::vector<double> omega;        ///< ω_n [rad/s], ascending
  std::vector<double> sigma;        ///< σ_n [1/s]
  std::vector<int> n;               ///< wavenumber index (Mode::n)
  std::vector<int> plane;           ///< 2 or 3 (Mode::plane)
  std::vector<double> excitation;   ///< e_n = d·φ_n(x0) [1/√kg]
  /// pickup[p][n] = d_o·φ_n(x_p), the displacement weight of mode n at pickup p.
  std::vector<std::vector<double>> pickup;
  std::vector<double> bridge;       ///< b_n of (3) [N/(m √kg)… per unit q_n]
  std::vector<double> axial_bridge; ///< β_n of (3a) (0 for a straight string)
  std::vector<int> mode;            ///< index of each mode in compute_modes()'s list
  std::vector<double> initial;      ///< q_n(0) (pluck release; else 0)
  /// q̇_n(0) (empty: 0; modal_basis leaves it empty — for initial states
  /// given as modal velocities, e.g. a comparison with `simulate` started from
  /// body twists).
  std::vector<double> initial_velocity;
  /// The continuum ω of the same n and plane (StringClosedForms, eq. 21;
  /// empty for an explicit basis): the discretisation error of each partial
  /// is omega/continuum_omega − 1, ≈ (nπ/N)²/12 for the lumped string.
  std::vector<double> continuum_omega;
  double length = 0;                ///< L [m], physical
  int available = 0;                ///< modes of the plane(s) below the output Nyquist frequency
  int plane_modes = 0;              ///< all modes of the plane(s) (the release's static sum)
  double setup_seconds = 0;         ///< compute_modes + projections (+ second.setup_seconds)
  int order = 1;                    ///< SynthOptions::order
  SecondOrderModes second;          ///< order 2 only

  int size() const { return static_cast<int>(omega.size()); }
  /// max |ω/ω_continuum − 1| over the modes used (0 without continuum_omega).
  double max_frequency_error() const;
  /// Checks sizes and values; throws std::invalid_argument naming the field.
  void validate() const;
};

/// The basis of a [string] model: compute_modes() about the equilibrium of
/// eq. 19 (string.poses), then selection, losses and projections as in the
/// file comment. Throws std::invalid_argument for an invalid model,
/// excitation, losses or audio options (naming the field), or no mode below
/// Nyquist; std::runtime_error if the equilibrium is unstable. At order 2
/// also the order-2 modes and terms (file comment).
ModalBasis modal_basis(const BeamModel& model, const StringSetup& string,
                       const Excitation& excitation, const Losses& losses,
                       const AudioOptions& audio, RetractionKind map = RetractionKind::kCayley,
                       const SynthOptions& synth = {});


/// What happened at the hammer (strike only).
struct ContactReport {
  bool ended = false;           ///< the hammer left the string within the run
  double duration = 0;          ///< first contact interval [s] (zero crossing of δ interpolated)
  double max_force = 0;         ///< [N]
  double max_compression = 0;   ///< max δ [m]
  double impulse = 0;           ///< ∫F dt over the run [N s] (exact for the piecewise-linear F)
  double release_velocity = 0;  ///< hammer velocity at the end of contact (or of the run) [m/s]
  int contacts = 0;             ///< number of contact intervals (re-strikes counted)
  int max_newton_iterations = 0;
};

struct SynthesisResult {
  /// One channel per pickup (one for the bridge force), audio.samples()
  /// samples at the output rate, in physical units (m, m/s or N).
  std::vector<std::vector<double>> channels;
  long internal_steps = 0;
  double wall_seconds = 0;       ///< the per-sample loop only
  double real_time_factor = 0;   ///< duration / wall_seconds (seconds of sound per second)
  ContactReport contact;
};

/// Runs (1)–(3) for a basis, an excitation and the audio options.
/// Construction precomputes the per-mode updates and loads a force file
/// (std::runtime_error naming file and line); run() allocates its output,
/// nothing inside the per-sample loop.
class ModalSynthesizer {
 public:
  /// Throws std::invalid_argument naming the field (basis, excitation,
  /// audio), e.g. a pickup count that does not match the basis.
  ModalSynthesizer(ModalBasis basis, Excitation excitation, AudioOptions audio);

  const ModalBasis& basis() const { return basis_; }
  double time_step() const { return h_; }

  /// The whole run (audio.samples() output samples).
  SynthesisResult run();

  /// Step-level access (tests, tools): back to t = 0, one internal step, and
  /// the state after it.
  void reset();
  void step();
  double time() const { return static_cast<double>(step_) * h_; }
  const std::vector<double>& q() const { return q_; }
  const std::vector<double>& qdot() const { return v_; }
  double force() const { return force_; }            ///< F at time() [N]
  double hammer_position() const { return y_; }      ///< y_H along d [m] (0 at t = 0)
  double hammer_velocity() const { return vh_; }     ///< [m/s]
  double compression() const;                        ///< δ = y_H − d·u(x0) (strike)
  /// Order 2: the order-2 modal state b, ḃ (empty at order 1).
  const std::vector<double>& q2() const { return b_; }
  const std::vector<double>& q2dot() const { return bv_; }
  /// Σ ½(q̇² + ω²q²): the string's energy in the order-1 modes used (lossless: exact).
  double string_energy() const;
  /// ½ M_H v² + K δ₊^{p+1}/(p+1) (strike; 0 otherwise).
  double hammer_energy() const;
  const ContactReport& contact() const { return contact_; }
  /// Output p (the audio quantity) at time().
  double output(int p) const;

 private:
  double external_force(double t) const;  // pluck pulse / force file
  void step_first_order();
  void step_second_order();
  void second_order_source(double* s) const;  // s_k of (4) at the current order-1 state
  ModalBasis basis_;
  Excitation excitation_;
  AudioOptions audio_;
  double h_ = 0;
  ForceSeries series_;
  // Per-mode update coefficients (structure of arrays).
  std::vector<double> a11_, a12_, a21_, a22_, g0q_, g0v_, g1q_, g1v_;
  double compliance_ = 0;  // Σ e_n² (Γ₁)₀
  std::vector<double> q_, v_;
  // Order 2: per-mode updates, the terms (structure of arrays), the state and
  // the source at the start of the step.
  std::vector<double> b11_, b12_, b21_, b22_, h0q_, h0v_, h1q_, h1v_;
  // C in runs of consecutive terms (k, m + i, n ± i), i < length: the
  // selection k = n − m, k = m + n of the uniform string makes a few long
  // runs per k, evaluated as contiguous dot products Σ_i c_i z_{x+i} z_{y+i}
  // over z = (q, q reversed) (a run n − i reads the reversed copy).
  std::vector<int> run_k_, run_x_, run_y_, run_length_;
  std::vector<long> run_offset_;  // into rc_
  std::vector<double> rc_;
  std::vector<int> dk_, dm_, dn_, ek_, em_, en_;
  std::vector<double> dc_, ec_;
  mutable std::vector<double> z_;             // scratch: (q, q reversed)
  std::vector<double> axial_shapes_;          // S of (3a), row-major
  mutable std::vector<double> axial_motion_;  // scratch: y = S a
  std::vector<double> b_, bv_, s_, s_next_;
  mutable std::vector<double> acc_;  // ä of the order-1 modes (scratch of second_order_source)
  long step_ = 0;
  double force_ = 0, y_ = 0, vh_ = 0;
  bool in_contact_ = false;
  double contact_start_ = 0, last_delta_ = 0;
  ContactReport contact_;
};

}  // namespace liebeam
