// Order-2 Volterra synthesis (synthesis.hpp) against the full geometrically
// exact string (energy–momentum scheme), docs/validation.md "Second-order
// synthesis": errors of orders 1 and 2 against the amplitude, phantom
// partials of the axial bridge force, the order-2 energy.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>
#include <vector>

#include "liebeam/config.hpp"
#include "liebeam/excitation.hpp"
#include "liebeam/second_order.hpp"
#include "liebeam/synthesis.hpp"
#include "testing/nonlinear_string.hpp"
#include "testing/signal.hpp"

namespace liebeam {
namespace {

using testing::TestString;

/// The C4 string's section and material at a higher tension (a larger
/// stretch T/EA, i.e. a smaller EA/T): the A² axial motion is then larger
/// against the A³ pitch glide that accumulates over the periods compared.
TestString stretched_string(int elements, double tension) {
  TestString s;
  s.config = parse_config(testing::piano_c4_toml(elements, tension), "<stretched>", {}, ConfigUse::kStatic);
  s.modes = compute_modes(s.config.model, s.map, s.config.initial.poses, 0);
  for (const Mode& m : s.modes.modes)
    if (m.kind == ModeKind::kTransverse && m.plane == 2) s.transverse.push_back(m);
  std::sort(s.transverse.begin(), s.transverse.end(),
            [](const Mode& a, const Mode& b) { return a.n < b.n; });
  return s;
}

/// Node displacements r_a − r⁰_a, one Vector3 per node, sampled in time.
using Field = std::vector<std::vector<Vector3>>;

struct Runs {
  Field full, model1, model2;
  std::vector<double> axial_full, axial1, axial2;  // axial bridge force [N]
  std::vector<double> energy2;                     // E₃ of the order-2 state
  double dt = 0;
};

/// Both models from the equilibrium with body twists Σ A_n c_n φ_n (modes
/// 1 and 2), `samples` samples at steps of dt (the order-2 energy E₃ when
/// `energy`; no full run when !full).
Runs run_both(const TestString& s, const std::vector<double>& amplitudes, double dt, int os,
              long samples, bool energy = false, bool full = true) {
  Runs out;
  out.dt = dt;
  const std::vector<Vector6> xi = s.twists(amplitudes);
  const int nodes = s.config.model.nodes();
  // Full string.
  if (full) {
    InitialConditions init;
    init.poses = s.config.initial.poses;
    init.body_twists = xi;
    IntegratorOptions io;
    io.scheme = Scheme::kEnergyMomentum;
    io.map = s.map;
    io.dt = dt;
    io.tolerance = 1e-13;
    auto integ = make_integrator(s.config.model, init, io);
    const Discretisation& d = integ->discretisation();
    const int e = d.elements() - 1;
    const Se3 ga = init.poses[e], gb = init.poses[e + 1];
    for (long j = 0; j < samples; ++j) {
      if (j > 0) integ->step();
      const auto& g = integ->poses();
      std::vector<Vector3> u(nodes);
      for (int a = 0; a < nodes; ++a) u[a] = g[a].r - init.poses[a].r;
      out.full.push_back(u);
      out.axial_full.push_back(with_retraction(s.map, [&](auto m) {
        using Map = decltype(m);
        return -(d.stress_force<Map, double>(e, g[e], g[e + 1]) - d.stress_force<Map, double>(e, ga, gb)).x();
      }));
    }
  }
  // Order 1 and 2: the same modes, the modal velocities M-projected.
  Excitation ex;
  ex.type = Excitation::Type::kPluck;
  ex.pluck = Excitation::PluckShape::kRelease;
  ex.position = 0.5;
  ex.amplitude = 1e-6;
  AudioOptions audio;
  audio.oversampling = os;
  audio.sample_rate = 44100;
  audio.duration = 0.1;
  audio.pickups = {0.5};
  audio.quantity = AudioOptions::Quantity::kAxialBridgeForce;
  audio.normalize = false;
  if (std::abs(audio.time_step() - dt) > 1e-15 * dt) throw std::runtime_error("dt");
  const ModesResult& modes = s.modes;
  const SecondOrderModel model2(s.config.model, s.map, s.config.initial.poses);
  const Linearisation& lin = model2.linear();
  auto dof = [&](const Mode& m) { return dof_vector(m.shape, lin); };
  const Eigen::VectorXd xi_dofs = dof_vector(xi, lin);
  for (int order : {1, 2}) {
    SynthOptions so;
    so.order = order;
    ModalBasis b = modal_basis(s.config.model, *s.config.string, ex, Losses{}, audio, s.map, so);
    b.initial.assign(b.size(), 0.0);
    b.initial_velocity.resize(b.size());
    for (int i = 0; i < b.size(); ++i)
      b.initial_velocity[i] = dof(modes.modes[b.mode[i]]).dot(lin.mass.cwiseProduct(xi_dofs));
    b.second.initial.assign(b.second.size(), 0.0);
    std::vector<Eigen::VectorXd> phi1, phi2;
    for (int i = 0; i < b.size(); ++i) phi1.push_back(dof(modes.modes[b.mode[i]]));
    for (int k = 0; k < b.second.size(); ++k) phi2.push_back(dof(modes.modes[b.second.mode[k]]));
    ModalSynthesizer syn(b, ex, audio);
    Field& f = order == 1 ? out.model1 : out.model2;
    std::vector<double>& axial = order == 1 ? out.axial1 : out.axial2;
    for (long j = 0; j < samples; ++j) {
      if (j > 0) syn.step();
      Eigen::VectorXd q = Eigen::VectorXd::Zero(model2.dofs()), qd = q;
      for (int i = 0; i < b.size(); ++i) {
        q += syn.q()[i] * phi1[i];
        qd += syn.qdot()[i] * phi1[i];
      }
      for (int k = 0; k < b.second.size(); ++k) {
        q += syn.q2()[k] * phi2[k];
        qd += syn.q2dot()[k] * phi2[k];
      }
      std::vector<Vector3> u(nodes, Vector3::Zero());
      for (int i = 0; i < model2.dofs(); ++i)
        if (lin.dof_component[i] >= 3) u[lin.dof_node[i]][lin.dof_component[i] - 3] = q[i];
      f.push_back(u);
      axial.push_back(syn.output(0));
      if (order == 2 && energy) out.energy2.push_back(model2.energy(q, qd));
    }
  }
  return out;
}

/// max over samples and nodes of |a − b − scale (la − lb)·E₂ E₂|: with the
/// linear runs la, lb, the transverse difference of the two models' linear
/// responses (the energy–momentum scheme's dispersion, ∝ A) is taken out.
double max_difference(const Field& a, const Field& b, const Field* la = nullptr,
                      const Field* lb = nullptr, double scale = 0) {
  double m = 0;
  for (size_t j = 0; j < a.size(); ++j)
    for (size_t n = 0; n < a[j].size(); ++n) {
      Vector3 d = a[j][n] - b[j][n];
      if (la) d.y() -= scale * (((*la)[j][n] - (*lb)[j][n]).y());
      m = std::max(m, d.norm());
    }
  return m;
}

/// The validation string: the C4 string's steel wire at 4800 N (stretch
/// 3 %, EA/T = 33.6, f1 = 712 Hz), 20 elements, started with modes 1 and 2
/// (peak velocities of amplitudes A and A/2).
TestString validation_string() { return stretched_string(20, 4800.0); }

// The error of order n against the full string over 20 periods of f1,
// max over nodes and samples of the displacement difference. The scheme's
// own linear error (its midpoint dispersion: 7.7e-3 of A here at
// Δt = 1/(44100·8) s) is ∝ A and far above the nonlinear errors at these
// amplitudes, so it is measured at A/50 and removed from the transverse
// components (the axial motion has no linear part): what is compared is the
// models' nonlinear response.
TEST(VolterraLong, ErrorOfOrderOneScalesAsA2AndOfOrderTwoAsA3) {
  const TestString s = validation_string();
  const double f1 = s.transverse[0].frequency_hz;
  const int os = 8;
  const double dt = 1.0 / (44100.0 * os);
  const long samples = static_cast<long>(20 / f1 / dt) + 1;
  const double A0 = 1e-5, eps = A0 / 50;
  const Runs lin = run_both(s, {eps, 0.5 * eps}, dt, os, samples);
  std::vector<double> e1, e2;
  std::printf("f1 = %.3f Hz, EA/T = %.1f, %ld samples (20 periods)\n", f1, s.EA() / s.tension(),
              samples);
  std::printf("%10s %12s %12s %12s %12s\n", "A [m]", "raw error", "linear part", "order 1", "order 2");
  for (double A : {A0, 2 * A0, 4 * A0}) {
    const Runs r = run_both(s, {A, 0.5 * A}, dt, os, samples);
    e1.push_back(max_difference(r.full, r.model1, &lin.full, &lin.model1, A / eps));
    e2.push_back(max_difference(r.full, r.model2, &lin.full, &lin.model1, A / eps));
    std::printf("%10.3g %12.4e %12.4e %12.4e %12.4e\n", A, max_difference(r.full, r.model2),
                max_difference(lin.full, lin.model1) * A / eps, e1.back(), e2.back());
    EXPECT_LT(e2.back(), 0.5 * e1.back()) << "A = " << A;
  }
  for (int i = 0; i + 1 < 3; ++i) {
    const double p1 = std::log2(e1[i + 1] / e1[i]), p2 = std::log2(e2[i + 1] / e2[i]);
    std::printf("orders between A·2^%d and A·2^%d: %.3f (order 1), %.3f (order 2)\n", i, i + 1, p1, p2);
    EXPECT_NEAR(p1, 2.0, 0.3);
    EXPECT_NEAR(p2, 3.0, 0.3);
  }
}

// Phantom partials: the axial bridge force's components at 2f1 and f1 + f2.
// The scheme's dispersion shifts f1 by −(ω1Δt)²/12: at Δt = 1/(44100·64) s
// 8e-7 (f2: 3e-6), below the 1e-6 asked of f1 + f2 only at this step.
TEST(VolterraLong, PhantomPartialsOfTheAxialBridgeForceMatchTheFullString) {
  const TestString s = validation_string();
  const double f1 = s.transverse[0].frequency_hz, f2 = s.transverse[1].frequency_hz;
  const int os = 64;
  const double dt = 1.0 / (44100.0 * os);
  const long samples = static_cast<long>(20 / f1 / dt) + 1;
  const double A = 1e-5;
  const Runs r = run_both(s, {A, 0.5 * A}, dt, os, samples);
  double peak1 = 0, peak = 0, diff = 0;
  for (double x : r.axial1) peak1 = std::max(peak1, std::abs(x));
  EXPECT_EQ(peak1, 0.0) << "order 1 has no axial force";
  for (size_t j = 0; j < r.axial_full.size(); ++j) {
    peak = std::max(peak, std::abs(r.axial_full[j]));
    diff = std::max(diff, std::abs(r.axial_full[j] - r.axial2[j]));
  }
  std::printf("axial bridge force: peak %.4e N, largest sample difference %.3e of it\n", peak, diff / peak);
  // 16 samples per period of 2f2 (the axial modes above alias, as separate poles).
  const int k = std::max(1, static_cast<int>(1 / (32 * f2 * dt)));
  const auto fit_full = testing::matrix_pencil(testing::decimate(r.axial_full, k), k * dt, 60);
  const auto fit2 = testing::matrix_pencil(testing::decimate(r.axial2, k), k * dt, 60);
  std::printf("%8s %14s %14s %12s %12s %12s\n", "partial", "f full [Hz]", "f order 2", "rel. error",
              "amp full [N]", "rel. error");
  for (const auto& [name, f] : {std::pair{"2f1", 2 * f1}, {"f1+f2", f1 + f2}, {"2f2", 2 * f2},
                                 {"f2-f1", f2 - f1}}) {
    const testing::Sinusoid a = testing::nearest(fit_full, f), b = testing::nearest(fit2, f);
    const double ef = b.frequency_hz / a.frequency_hz - 1, ea = b.amplitude / a.amplitude - 1;
    std::printf("%8s %14.6f %14.6f %12.3e %12.4e %12.3e\n", name, a.frequency_hz, b.frequency_hz, ef,
                a.amplitude, ea);
    if (std::string(name) == "2f1" || std::string(name) == "f1+f2") {
      EXPECT_LT(std::abs(ef), 1e-6) << name;
      EXPECT_LT(std::abs(ea), 0.02) << name;
    }
  }
}

// The order-2 state's energy E₃ = ½q̇ᵀMq̇ + T₃ + ½qᵀKq + V₃ (second_order.hpp)
// at q = q⁽¹⁾ + q⁽²⁾: the cascade is not an exact solution of the
// second-order model, so E₃ is not exactly conserved; it stays bounded.
TEST(VolterraLong, OrderTwoEnergyStaysBoundedOverOneSecond) {
  const TestString s = validation_string();
  const double dt = 1.0 / 44100;
  const long samples = 44100;
  const double A = 4e-5;
  const Runs r = run_both(s, {A, 0.5 * A}, dt, 1, samples, true, false);
  const double E0 = r.energy2.front();
  double lo = E0, hi = E0;
  for (double E : r.energy2) {
    lo = std::min(lo, E);
    hi = std::max(hi, E);
  }
  // The order-2 part of E₃ (axial) is O(A²) relative to the transverse energy.
  std::printf("E3 over 1 s at A = %.3g m: %.6e J, variation (max − min)/E = %.3e\n", A, E0,
              (hi - lo) / E0);
  EXPECT_LT((hi - lo) / E0, 1e-4);
  EXPECT_GT(lo, 0.0);
}

}  // namespace
}  // namespace liebeam
