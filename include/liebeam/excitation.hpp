#pragma once
/// @file excitation.hpp
/// The nonlinear string as an instrument: a [string] model run by any
/// Integrator, set in motion by an Excitation, damped by Losses and heard at
/// the pickups of AudioOptions (audio.hpp; docs/sound.md). Data flows
/// config → NonlinearString (model + initial conditions) → integrator →
/// observers (StringDriver, AudioRecorder); the schemes never know about sound.
///
/// Strike (hammer of mass M, felt law F = K δ₊^p, δ = y − w, y the hammer's
/// position and w the string's displacement at the struck node a₀, both along
/// `direction`). The force reaches the scheme as a point load at a₀ whose
/// vector the driver sets between steps (Integrator::set_load_vector), constant
/// over a step. For the step j → j+1, from the known state j:
/// <pre>
///   F^j       = K (y^j − w^j)₊^p
///   y^{j+1}   = y^j + Δt v^j − (Δt²/2M) F^j                     (Störmer–Verlet drift)
///   ŵ^{j+1}   = 2 w^j − w^{j−1}                                   (prediction, O(Δt²))
///   F_s^j     = ½ (F^j + K (y^{j+1} − ŵ^{j+1})₊^p)                (trapezoidal force of the step)
///   v^{j+1}   = v^j − (Δt/M) F_s^j                                (kick)
/// </pre>
/// and the string receives F_s^j along `direction` at a₀ over the step. The
/// hammer and the string exchange exactly the same impulse Δt F_s^j (linear
/// momentum of string + hammer is kept exactly); with the true F^{j+1} in the
/// kick this is velocity Verlet, the prediction ŵ makes it explicit. Energy
/// of string + hammer (½Mv² + K/(p+1) δ₊^{p+1}) is kept to O(Δt²) over a
/// contact (tests/string_audio_test.cpp measures the order).
///
/// Pluck release: the initial poses are the static deflection (solve_static)
/// under a transverse point force at a₀, the force rescaled (secant on the
/// displacement at a₀) until w(a₀) = amplitude to 1e-9 relative; at rest.
/// Pluck pulse and force-file: a point force at a₀ along `direction`, its
/// value over the step j → j+1 the mean ½(F(t_j) + F(t_{j+1})) of the profile.
///
/// Losses σ(k) = b1 + b2 k² (decay_coefficients(); kDecay or kT60) for the
/// transverse waves μ ẅ = T w'' − 2μ b1 ẇ + 2μ b2 ẇ'' (Bensa et al. 2003):
/// - b1 → Damping::mass_proportional c = 2 b1 (a mode decays at c/2);
/// - b2 → not Kelvin–Voigt. In the prestressed Reissner string the transverse
///   restoring force is the rotated tension (spatial transverse force
///   n = κGA η₅ + θ T with θ ≈ w'): the section rotates with the tangent and
///   the shear strain is only η₅ ≈ αT w'/K_s (K_s = A[(1+α)κG − αE]), the
///   axial strain changes at second order, and the curvature θ' ≈ w'' gives
///   τ EI k⁴. No strain rate carries T w'' at first order, so no Kelvin–Voigt
///   time gives b2 k² (a viscous shear would need ωτ ≫ 1, where it stops
///   dissipating). Instead the driver applies the viscous string force
///   2 b2 M_a (v_{a+1} − 2v_a + v_{a−1})_⊥/Δx² at each interior node (M_a
///   its mass, Δx = L/N, v the spatial node velocities of the last step,
///   transverse components only) as driven point loads; its (negative) work
///   is part of Diagnostics::external_work, so K + V + D − W stays the
///   conserved quantity. Explicit in time (velocities of the last step):
///   stable for 8 b2 Δt/Δx² < 2; make_nonlinear_string refuses > 1
///   (the piano-c4 example: 7e-4).
/// - kPhysical is refused (std::invalid_argument): its per-partial 1/Q has no
///   sound time-domain form in this model.

#include <span>
#include <memory>
#include <string>
#include <vector>

#include "liebeam/audio.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/modes.hpp"  // StringSetup
#include "liebeam/observer.hpp"

namespace liebeam {

/// A [string] config made ready to run with its excitation and losses.
struct NonlinearString {
  BeamModel model;            ///< the string + driven loads + Damping (b1)
  InitialConditions initial;  ///< prestressed equilibrium, or the pluck's static shape at rest
  /// Node positions of the prestressed equilibrium r_a = (1+α) X_a E₁:
  /// displacements are measured from them.
  std::vector<Vector3> equilibrium;
  double length = 0;          ///< L between the pins [m]
  double tension = 0;         ///< T [N]
  double linear_density = 0;  ///< μ = ρA of the stretched string [kg/m]
  Excitation excitation;
  int excitation_node = 0;    ///< a₀: the node nearest excitation.position · L
  int force_load = -1;        ///< index in model.loads of the driven point force (−1: release)
  int viscosity_load = -1;    ///< first of the N−1 driven loads of the b2 term (−1: none)
  double b1 = 0, b2 = 0;      ///< σ(k) = b1 + b2 k² [1/s], [m²/s]
  double pluck_force = 0;     ///< release: the static force that gives the amplitude [N]
  double pluck_amplitude = 0;  ///< release: w(a₀) of the initial shape [m]

  int elements() const { return model.elements(); }
  /// Transverse displacement along `direction` of node a at poses g.
  double displacement(const std::vector<Se3>& g, int a, const Vector3& direction) const {
    return (g[a].r - equilibrium[a]).dot(direction);
  }
};

/// Builds it from a prestressed string — `model` (pinned ends, reference
/// along E₁), `initial` (its equilibrium, eq. 19) and `string` — with
/// `excitation` and `losses`, to be run with time step `dt` (the b2 term's
/// bound). config.hpp has the same from a SimulationConfig. Throws
/// std::invalid_argument naming the culprit (physical losses, damping
/// together with losses, a pluck whose static solve fails, b2 too large for
/// dt).
NonlinearString make_nonlinear_string(const BeamModel& model, const InitialConditions& initial,
                                      const StringSetup& string, const Excitation& excitation,
                                      const Losses& losses, double dt);

/// Drives the excitation and the b2 losses: an Observer that, before every
/// step, sets the driven loads of the integrator it was made for (see the
/// file comment). Put it in run()'s observers; it refuses another integrator.
class StringDriver final : public Observer {
 public:
  StringDriver(Integrator& integrator, const NonlinearString& string);

  void begin(const Integrator& integrator, long planned_steps) override;
  void observe(const Integrator& integrator) override;
  void end(const Integrator&, const RunResult&) override {}
  /// The hammer's state and accumulators (the loads it set are the
  /// integrator's checkpoint).
  void save_state(detail::ByteWriter& out) const override;
  void load_state(detail::ByteReader& in) override;

  // Hammer (strike), at the integrator's time():
  double hammer_position() const { return y_; }  ///< y along direction [m]
  double hammer_velocity() const { return v_; }  ///< toward the string [m/s]
  double string_displacement() const { return w_; }  ///< w at a₀ [m]
  double felt_force() const { return force_; }  ///< F = K δ₊^p at the current state [N]
  /// ½Mv² + K/(p+1) δ₊^{p+1} [J].
  double hammer_energy() const;
  /// Σ Δt F_s over the steps taken: the impulse given to the string [N s].
  double impulse() const { return impulse_; }
  /// Trapezoidal ∫F dt of the felt law along the computed states [N s].
  double felt_impulse() const { return felt_impulse_; }
  double max_force() const { return max_force_; }  ///< [N]
  /// Time from the first to the last step with F > 0 [s] (0 if none).
  double contact_duration() const;
  /// Energy the driven point force gave the string, Σ F_s^j (w^{j+1} − w^j) [J].
  double work_on_string() const { return work_; }

 private:
  void prepare_step(const Integrator& integrator);  // loads for the step from time() on
  double felt(double delta) const;

  Integrator& integrator_;
  const NonlinearString& s_;
  double dt_ = 0;
  double y_ = 0, v_ = 0, w_ = 0, w_prev_ = 0, force_ = 0, step_force_ = 0;
  double y_next_ = 0, v_next_ = 0;
  double impulse_ = 0, felt_impulse_ = 0, max_force_ = 0, work_ = 0;
  double first_contact_ = -1, last_contact_ = -1;
  ForceSeries series_;
  std::vector<Vector3> velocities_, viscous_;
};

/// Samples the pickups every step and averages each `oversampling` steps into
/// one output sample (a boxcar low-pass, first zero at the output rate):
/// sample n is the mean over the steps n·os + 1 … (n+1)·os, i.e. centred at
/// t = (n + ½)·os·Δt + Δt/2. Quantities (AudioOptions::Quantity):
/// - displacement: (r − r_eq)·direction linearly interpolated between the two
///   nodes around the pickup (equilibrium positions a L/N);
/// - velocity: the same of the nodes' spatial velocities R_a v_a from the
///   integrator's twists (energy–momentum: μ^{j+1}/M at t_{j+1}; implicit:
///   the step's ξ^j, the second-order difference (g^j → g^{j+1})/Δt, i.e.
///   half a step late);
/// - bridge force: the force the string exerts on the end pin at s = L,
///   −direction·R_{N−1} n_{N−1}, n the force part of the stress λ of the last
///   element (Discretisation::stress_force, body frame of node N−1); one channel;
/// - axial bridge force: −E₁·R_{N−1} n_{N−1} minus its value at the
///   prestressed equilibrium (R = I, r = `equilibrium`), i.e. minus −T:
///   the change of the longitudinal force on the end pin; one channel.
class AudioRecorder final : public Observer {
 public:
  AudioRecorder(const NonlinearString& string, const AudioOptions& audio);

  void begin(const Integrator& integrator, long planned_steps) override;
  void observe(const Integrator& integrator) override;
  /// With stream_to(): the frames not yet in the file (never throws).
  void end(const Integrator&, const RunResult&) override;
  /// With stream_to(): appends the frames recorded since the last flush;
  /// throws RunStop (kOutput) when the write fails.
  void flush() override;

  /// Writes the sound to `path` while it is produced (WavStream: 32-bit
  /// float, at the scale fixed by the first flush() with a signal: wav_scale
  /// of the samples so far — with normalize their peak at −1 dBFS, later
  /// samples may exceed it — or audio.gain), so that an interrupted or killed
  /// run leaves a playable file. The caller rewrites it at the end with the
  /// final scale and format (write_wav_atomically). Throws std::runtime_error
  /// naming the path.
  void stream_to(const std::string& path);
  /// The samples so far and the running oversampling sums (a resumed
  /// stream_to() file is written again from its first frame).
  void save_state(detail::ByteWriter& out) const override;
  void load_state(detail::ByteReader& in) override;

  /// The recorded quantity of channel c at the integrator's current state
  /// (what observe() accumulates).
  double value(const Integrator& integrator, int channel) const;
  int channel_count() const { return static_cast<int>(channels_.size()); }
  const std::vector<std::vector<double>>& channels() const { return channels_; }
  /// Writes the WAV file (wav_scale, write_wav); returns the scale used.
  double write(const std::string& path) const;

 private:
  const NonlinearString& s_;
  AudioOptions audio_;
  std::vector<int> node_;    ///< left node of each pickup
  std::vector<double> frac_; ///< interpolation weight of the right node
  std::vector<std::vector<double>> channels_;
  std::vector<double> sum_;
  int count_ = 0;
  std::unique_ptr<WavStream> stream_;
  double stream_scale_ = 0;  ///< 0 until the first flush with a signal
};

}  // namespace liebeam
