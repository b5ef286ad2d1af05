// Order-2 Volterra synthesis (synthesis.hpp, "Order 2"): which modes the
// quadratic source reaches and the selection rule of its terms, that the
// cascade is the order-2 term of the second-order model (error ∝ A³ against
// its own solution), the axial bridge force against the full string on a
// short record, the axial force of `simulate` for a uniform stretch, and
// the errors. The 20-period validation against the full string is
// volterra_long_test.cpp.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>
#include <set>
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

/// A [string] config for synth: the C4 string's wire at `tension` (670 N:
/// the C4 string; 4800 N: stretch 3 %, EA/T = 33.6), plucked at 0.25 L.
SimulationConfig string_config(int elements, double tension, const std::string& extra = "") {
  std::string text = testing::piano_c4_toml(elements, tension);
  text += "[excitation]\ntype = \"pluck\"\npluck = \"release\"\nposition = 0.25\namplitude = 1e-4\n"
          "[audio]\nsample_rate = 44100\noversampling = 8\nduration = 0.01\npickups = [0.5]\n"
          "quantity = \"axial-bridge-force\"\nnormalize = false\n" +
          extra;
  return parse_config(text, "<volterra_test>", {}, ConfigUse::kSynth);
}

ModalBasis basis_of(const SimulationConfig& cfg, int order) {
  SynthOptions o;
  o.order = order;
  return modal_basis(cfg.model, *cfg.string, *cfg.excitation, cfg.losses, *cfg.audio,
                     cfg.integrator.map, o);
}

TEST(Volterra, TransversePairsReachTheAxialModesOfTheirSumAndDifferenceWavenumbers) {
  const int N = 16;
  const SimulationConfig cfg = string_config(N, 670.0);
  const ModalBasis b = basis_of(cfg, 2);
  const SecondOrderModes& s = b.second;
  ASSERT_EQ(b.size(), N - 1);  // the transverse modes of plane E₂ (the shear branch is at MHz)
  ASSERT_GT(s.size(), 0);
  for (ModeKind k : s.kind) EXPECT_EQ(k, ModeKind::kAxial);
  EXPECT_TRUE(s.gyroscopic.empty() && s.inertial.empty()) << "G₂ vanishes for planar motion";
  // The rule of the lumped uniform string, sines at the nodes: k = |m − n|,
  // m + n, or its alias 2N − (m + n); every such k of 1 … N − 1 has its term.
  std::set<std::tuple<int, int, int>> expected, found;
  for (int i = 0; i < b.size(); ++i)
    for (int j = i; j < b.size(); ++j)
      for (int k : {std::abs(b.n[i] - b.n[j]), b.n[i] + b.n[j], 2 * N - b.n[i] - b.n[j]})
        if (k >= 1 && k <= N - 1) expected.insert({k, b.n[i], b.n[j]});
  for (const QuadraticTerm& t : s.stiffness) found.insert({s.n[t.k], b.n[t.m], b.n[t.n]});
  EXPECT_EQ(found, expected);
  EXPECT_EQ(s.stiffness.size(), expected.size());
  EXPECT_EQ(s.size(), N - 1) << "every axial mode is reached";
  EXPECT_EQ(s.pairs, (N - 1) * N / 2);
  std::printf("N = %d: %d order-1 modes, %d pairs, %zu terms on %d axial modes (of %d candidates)\n",
              N, b.size(), s.pairs, s.stiffness.size(), s.size(), s.candidates);

  // A diagonal excitation excites both planes: cross-plane pairs reach the
  // torsional modes, same-plane pairs the axial ones.
  SimulationConfig diagonal = cfg;
  diagonal.excitation->direction = Vector3(0, 1, 1).normalized();
  const ModalBasis d = basis_of(diagonal, 2);
  ASSERT_EQ(d.size(), 2 * (N - 1));
  int torsional = 0;
  for (const QuadraticTerm& t : d.second.stiffness) {
    const bool across = d.plane[t.m] != d.plane[t.n];
    EXPECT_EQ(d.second.kind[t.k], across ? ModeKind::kTorsional : ModeKind::kAxial)
        << "pair " << t.m << ", " << t.n;
    torsional += across;
  }
  EXPECT_GT(torsional, 0);
}

// The synthesis examines only axial and torsional modes: the reflection
// symmetries of the straight string leave every other mode unreached. Here
// the projection onto every mode of the C4 string at N = 10, for pairs of
// transverse modes of both planes.
TEST(Volterra, NoOtherModeIsReachedByTransversePairs) {
  const SimulationConfig cfg = string_config(10, 670.0);
  const SecondOrderModel model2(cfg.model, RetractionKind::kCayley, cfg.initial.poses);
  const ModesResult modes = compute_modes(cfg.model, RetractionKind::kCayley, cfg.initial.poses, 0);
  const Linearisation& lin = model2.linear();
  std::vector<int> transverse;
  for (int i = 0; i < static_cast<int>(modes.modes.size()); ++i)
    if (modes.modes[i].kind == ModeKind::kTransverse) transverse.push_back(i);
  double reached = 0, other = 0;
  for (size_t i = 0; i < transverse.size(); ++i)
    for (size_t j = i; j < transverse.size(); ++j) {
      const Mode &m = modes.modes[transverse[i]], &n = modes.modes[transverse[j]];
      const Eigen::VectorXd f = model2.potential_force(dof_vector(m.shape, lin), dof_vector(n.shape, lin));
      for (const Mode& k : modes.modes) {
        const double c = std::abs(dof_vector(k.shape, lin).dot(f));
        const bool allowed = m.plane == n.plane ? k.kind == ModeKind::kAxial : k.kind == ModeKind::kTorsional;
        (allowed ? reached : other) = std::max(allowed ? reached : other, c);
      }
    }
  std::printf("largest coupling: %.3e to axial/torsional modes, %.3e to any other\n", reached, other);
  EXPECT_GT(reached, 0.0);
  EXPECT_LT(other, 1e-10 * reached);
}

/// The Galerkin projection of the second-order model (second_order.hpp) onto
/// the synthesis' modes, x = (a, b): ẍ + Ω²x = −Φᵀ N₂(Φx, Φx) (planar motion:
/// G₂ = 0), by RK4 — the solution the cascade expands to second order.
struct Galerkin {
  const SecondOrderModel& model;
  std::vector<Eigen::VectorXd> phi;
  Eigen::VectorXd omega;
  Eigen::VectorXd acceleration(const Eigen::VectorXd& x) const {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(model.dofs());
    for (size_t i = 0; i < phi.size(); ++i) q += x[static_cast<Eigen::Index>(i)] * phi[i];
    const Eigen::VectorXd f = model.potential_force(q, q);
    Eigen::VectorXd a(x.size());
    for (Eigen::Index i = 0; i < x.size(); ++i) a[i] = -omega[i] * omega[i] * x[i] - phi[i].dot(f);
    return a;
  }
  void step(Eigen::VectorXd& x, Eigen::VectorXd& v, double h) const {
    const Eigen::VectorXd a1 = acceleration(x);
    const Eigen::VectorXd x2 = x + 0.5 * h * v, v2 = v + 0.5 * h * a1;
    const Eigen::VectorXd a2 = acceleration(x2);
    const Eigen::VectorXd x3 = x + 0.5 * h * v2, v3 = v + 0.5 * h * a2;
    const Eigen::VectorXd a3 = acceleration(x3);
    const Eigen::VectorXd x4 = x + h * v3, v4 = v + h * a3;
    const Eigen::VectorXd a4 = acceleration(x4);
    x += h / 6 * (v + 2 * v2 + 2 * v3 + v4);
    v += h / 6 * (a1 + 2 * a2 + 2 * a3 + a4);
  }
};

TEST(Volterra, CascadeIsTheOrderTwoTermOfTheSecondOrderModel) {
  // The stretched wire at N = 8, released from its pluck: order 1 misses the
  // A² axial response (error ∝ A²), order 2 only the A³ terms.
  const SimulationConfig cfg = string_config(8, 4800.0);
  const SecondOrderModel model2(cfg.model, RetractionKind::kCayley, cfg.initial.poses);
  const ModesResult modes = compute_modes(cfg.model, RetractionKind::kCayley, cfg.initial.poses, 0);
  std::vector<double> e1, e2;
  for (double A : {5e-5, 1e-4, 2e-4}) {
    SimulationConfig c = cfg;
    c.excitation->amplitude = A;
    const ModalBasis b1 = basis_of(c, 1), b2 = basis_of(c, 2);
    ASSERT_TRUE(b2.second.gyroscopic.empty() && b2.second.inertial.empty());
    Galerkin g{model2, {}, Eigen::VectorXd(b2.size() + b2.second.size())};
    for (int i = 0; i < b2.size(); ++i) {
      g.phi.push_back(dof_vector(modes.modes[b2.mode[i]].shape, model2.linear()));
      g.omega[i] = b2.omega[i];
    }
    for (int k = 0; k < b2.second.size(); ++k) {
      g.phi.push_back(dof_vector(modes.modes[b2.second.mode[k]].shape, model2.linear()));
      g.omega[b2.size() + k] = b2.second.omega[k];
    }
    // The same initial state: the order-2 release (static to second order), at rest.
    Eigen::VectorXd x(g.omega.size()), v = Eigen::VectorXd::Zero(g.omega.size());
    for (int i = 0; i < b2.size(); ++i) x[i] = b2.initial[i];
    for (int k = 0; k < b2.second.size(); ++k) x[b2.size() + k] = b2.second.initial[k];
    ModalSynthesizer s1(b1, *c.excitation, *c.audio), s2(b2, *c.excitation, *c.audio);
    const int sub = 4;  // RK4 steps per synthesis step
    const double h = s2.time_step();
    const long steps = static_cast<long>(5 / (b2.omega[0] / (2 * std::numbers::pi)) / h);  // 5 periods
    double err1 = 0, err2 = 0;
    for (long j = 0; j < steps; ++j) {
      for (int r = 0; r < sub; ++r) g.step(x, v, h / sub);
      s1.step();
      s2.step();
      double d1 = 0, d2 = 0;
      for (int i = 0; i < b2.size(); ++i) {
        d1 += std::pow(x[i] - s1.q()[i], 2);
        d2 += std::pow(x[i] - s2.q()[i], 2);
      }
      for (int k = 0; k < b2.second.size(); ++k) {
        d1 += std::pow(x[b2.size() + k], 2);
        d2 += std::pow(x[b2.size() + k] - s2.q2()[k], 2);
      }
      err1 = std::max(err1, std::sqrt(d1));
      err2 = std::max(err2, std::sqrt(d2));
    }
    e1.push_back(err1);
    e2.push_back(err2);
    std::printf("A = %.3g m: |x − order 1| = %.4e, |x − order 2| = %.4e (M-norm, max over 5 periods)\n",
                A, err1, err2);
  }
  for (int i = 0; i + 1 < 3; ++i) {
    EXPECT_NEAR(std::log2(e1[i + 1] / e1[i]), 2.0, 0.2);
    EXPECT_NEAR(std::log2(e2[i + 1] / e2[i]), 3.0, 0.2);
  }
}

TEST(Volterra, AxialBridgeForceOfOrderOneIsZeroAndOfOrderTwoIsNot) {
  const SimulationConfig cfg = string_config(16, 670.0);
  const ModalBasis b1 = basis_of(cfg, 1), b2 = basis_of(cfg, 2);
  for (double beta : b1.axial_bridge) EXPECT_EQ(beta, 0.0);
  ModalSynthesizer s1(b1, *cfg.excitation, *cfg.audio), s2(b2, *cfg.excitation, *cfg.audio);
  const SynthesisResult r1 = s1.run(), r2 = s2.run();
  EXPECT_EQ(peak_of(r1.channels), 0.0);
  // Released from a deflection: the tension rises, the pin is pulled inward (F < 0).
  EXPECT_LT(r2.channels[0][0], 0.0);
  EXPECT_GT(peak_of(r2.channels), 0.0);
  // The transverse outputs: order 2 adds nothing (the axial modes do not
  // move transversally).
  for (auto q : {AudioOptions::Quantity::kDisplacement, AudioOptions::Quantity::kBridgeForce}) {
    AudioOptions a = *cfg.audio;
    a.quantity = q;
    ModalSynthesizer t1(b1, *cfg.excitation, a), t2(b2, *cfg.excitation, a);
    const SynthesisResult x1 = t1.run(), x2 = t2.run();
    for (size_t i = 0; i < x1.channels[0].size(); ++i)
      ASSERT_NEAR(x2.channels[0][i], x1.channels[0][i], 1e-12 * peak_of(x1.channels)) << to_string(q);
  }
}

// `simulate`'s axial bridge force for a uniform extra stretch δ of the
// equilibrium, r = (1 + α)(1 + δ) X E₁: the pin is pulled inward by
// EA (1 + α) δ more (the Cayley and exp strains of a pure translation are exact).
TEST(Volterra, SimulateAxialBridgeForceOfAUniformStretch) {
  SimulationConfig cfg = string_config(12, 670.0);
  const double alpha = cfg.string->stretch, delta = 1e-4, EA = cfg.model.properties.stiffness[3];
  InitialConditions init = cfg.initial;
  for (Se3& g : init.poses) g.r *= 1 + delta;
  Excitation ex = *cfg.excitation;
  ex.type = Excitation::Type::kPluck;
  ex.pluck = Excitation::PluckShape::kPulse;
  ex.pulse_force = 0.5;
  ex.pulse_duration = 1e-3;
  const NonlinearString ns = make_nonlinear_string(cfg.model, cfg.initial, *cfg.string, ex, cfg.losses,
                                                   cfg.audio->time_step());
  for (RetractionKind map : {RetractionKind::kCayley, RetractionKind::kExp}) {
    IntegratorOptions io;
    io.scheme = Scheme::kEnergyMomentum;
    io.map = map;
    io.dt = cfg.audio->time_step();
    auto integ = make_integrator(ns.model, init, io);
    AudioRecorder rec(ns, *cfg.audio);
    EXPECT_NEAR(rec.value(*integ, 0), -EA * (1 + alpha) * delta, 1e-9 * EA * delta) << to_string(map);
    auto at_rest = make_integrator(ns.model, cfg.initial, io);
    EXPECT_EQ(rec.value(*at_rest, 0), 0.0);
  }
}

// The axial bridge force of order 2 against the full string on a short
// record (8 periods, N = 10): its phantom partials at 2f1 and f1 + f2.
TEST(Volterra, AxialBridgeForceMatchesTheFullStringOnAShortRecord) {
  const SimulationConfig cfg = string_config(10, 4800.0);
  testing::TestString s;
  s.config = cfg;
  s.modes = compute_modes(cfg.model, s.map, cfg.initial.poses, 0);
  for (const Mode& m : s.modes.modes)
    if (m.kind == ModeKind::kTransverse && m.plane == 2) s.transverse.push_back(m);
  std::sort(s.transverse.begin(), s.transverse.end(),
            [](const Mode& a, const Mode& b) { return a.n < b.n; });
  const double A = 1e-5;
  const std::vector<Vector6> xi = s.twists({A, 0.5 * A});
  const double f1 = s.transverse[0].frequency_hz, f2 = s.transverse[1].frequency_hz;
  const double dt = cfg.audio->time_step();
  const long samples = static_cast<long>(8 / f1 / dt);
  // Full string.
  InitialConditions init = cfg.initial;
  init.body_twists = xi;
  IntegratorOptions io;
  io.scheme = Scheme::kEnergyMomentum;
  io.dt = dt;
  auto integ = make_integrator(cfg.model, init, io);
  const Discretisation& d = integ->discretisation();
  const int e = d.elements() - 1;
  std::vector<double> full, order2;
  for (long j = 0; j < samples; ++j) {
    if (j > 0) integ->step();
    const auto& g = integ->poses();
    full.push_back(-(d.stress_force<CayleyMap, double>(e, g[e], g[e + 1]) -
                     d.stress_force<CayleyMap, double>(e, cfg.initial.poses[e], cfg.initial.poses[e + 1]))
                        .x());
  }
  // Order 2 from the same modal velocities.
  ModalBasis b = basis_of(cfg, 2);
  const Linearisation& lin = linearise(cfg.model, s.map, cfg.initial.poses);
  const Eigen::VectorXd xi_dofs = dof_vector(xi, lin);
  b.initial.assign(b.size(), 0.0);
  b.second.initial.assign(b.second.size(), 0.0);
  b.initial_velocity.resize(b.size());
  for (int i = 0; i < b.size(); ++i)
    b.initial_velocity[i] = dof_vector(s.modes.modes[b.mode[i]].shape, lin).dot(lin.mass.cwiseProduct(xi_dofs));
  ModalSynthesizer syn(b, *cfg.excitation, *cfg.audio);
  for (long j = 0; j < samples; ++j) {
    if (j > 0) syn.step();
    order2.push_back(syn.output(0));
  }
  const int k = std::max(1, static_cast<int>(1 / (32 * f2 * dt)));
  const auto fit_full = testing::matrix_pencil(testing::decimate(full, k), k * dt, 40);
  const auto fit2 = testing::matrix_pencil(testing::decimate(order2, k), k * dt, 40);
  for (double f : {2 * f1, f1 + f2}) {
    const testing::Sinusoid a = testing::nearest(fit_full, f), c = testing::nearest(fit2, f);
    std::printf("%.3f Hz: full %.5e N, order 2 %.5e N (%.2e), frequency %.2e\n", f, a.amplitude,
                c.amplitude, c.amplitude / a.amplitude - 1, c.frequency_hz / a.frequency_hz - 1);
    EXPECT_NEAR(c.amplitude / a.amplitude, 1.0, 0.01) << f;
    EXPECT_NEAR(c.frequency_hz / a.frequency_hz, 1.0, 1e-4) << f;
  }
}

TEST(Volterra, BadInputNamesTheKey) {
  auto message = [](const std::function<void()>& f) -> std::string {
    try {
      f();
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(message([] { string_config(8, 670.0, "[synth]\norder = 3\n"); }).find("synth.order"),
            std::string::npos);
  EXPECT_NE(message([] { string_config(8, 670.0, "[synth]\nordre = 2\n"); }).find("synth.ordre"),
            std::string::npos);
  const std::string physical = message([] {
    const SimulationConfig c = string_config(8, 670.0, "[losses]\nmodel = \"physical\"\n[synth]\norder = 2\n");
    modal_basis(c);
  });
  EXPECT_NE(physical.find("losses.model"), std::string::npos) << physical;
  EXPECT_NE(physical.find("synth.order"), std::string::npos) << physical;
  // The parsed order reaches the basis.
  EXPECT_EQ(modal_basis(string_config(8, 670.0, "[synth]\norder = 2\n")).order, 2);
  EXPECT_EQ(modal_basis(string_config(8, 670.0)).order, 1);
}

}  // namespace
}  // namespace liebeam
