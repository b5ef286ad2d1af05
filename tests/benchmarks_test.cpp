// The classical dynamic benchmarks shipped as `liebeam example` configs,
// run as printed (explicit scheme): Simo & Vu-Quoc's flying spaghetti (planar
// and a 3-D variant) and right-angle cantilever, and the steel-wire config
// (energy-momentum scheme, parsed only until that scheme is built).

#include <Eigen/Dense>
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <numbers>
#include <string>
#include <vector>

#include "liebeam/config.hpp"
#include "liebeam/integrator.hpp"
#include "testing/right_angle.hpp"

namespace liebeam {
namespace {

using testing::discrete_period;
using testing::LFrame;
using testing::right_angle_mesh;

SimulationConfig example(const std::string& name) {
  return parse_config(example_config(name), "<" + name + ">");
}

// After the loads stop (t > 2.502 s) the discrete momentum map is constant
// to round-off and the energy K + V is bounded without drift (the scheme is
// variational; its energy oscillates at O(Δt²)).
class FlyingSpaghetti : public ::testing::TestWithParam<const char*> {};

TEST_P(FlyingSpaghetti, MomentaConstantAndEnergyBoundedInFreeFlight) {
  const SimulationConfig c = example(GetParam());
  auto integrator = make_integrator(c.model, c.initial, c.integrator);
  while (integrator->time() < 2.6) integrator->step();
  const Diagnostics d0 = integrator->diagnostics();
  // Forced phase: the loads did work and set the beam tumbling.
  EXPECT_GT(d0.external_work, 100);
  EXPECT_GT(d0.momentum.head<3>().norm(), 10);
  const double e0 = d0.kinetic + d0.potential;
  double max_dj = 0, max_de = 0, sum_first = 0, sum_last = 0;
  long n_first = 0, n_last = 0;
  const double t0 = integrator->time(), t1 = c.duration;
  while (integrator->time() < t1) {
    integrator->step();
    const Diagnostics d = integrator->diagnostics();
    max_dj = std::max(max_dj, (d.momentum - d0.momentum).norm());
    const double de = std::abs(d.kinetic + d.potential - e0);
    max_de = std::max(max_de, de);
    const double s = (d.time - t0) / (t1 - t0);
    if (s < 0.2) sum_first += de, ++n_first;
    if (s > 0.8) sum_last += de, ++n_last;
  }
  EXPECT_LT(max_dj, 1e-12 * d0.momentum.norm()) << max_dj;
  EXPECT_LT(max_de, 1e-3 * e0) << max_de / e0;
  // No drift: the late errors are not larger than the early ones.
  EXPECT_LT(sum_last / n_last, 2 * sum_first / n_first + 1e-6 * e0);
  // The beam did fly: its centre moved by more than its length.
  const Vector3 start = 0.5 * (c.model.reference.poses.front().r + c.model.reference.poses.back().r);
  const Vector3 now = 0.5 * (integrator->poses().front().r + integrator->poses().back().r);
  EXPECT_GT((now - start).norm(), 10);
}

INSTANTIATE_TEST_SUITE_P(Examples, FlyingSpaghetti,
                         ::testing::Values("flying-spaghetti", "flying-spaghetti-3d"),
                         [](const auto& info) {
                           std::string n = info.param;
                           for (char& ch : n)
                             if (ch == '-') ch = '_';
                           return n;
                         });

// The same benchmarks with the energy–momentum scheme at a step far above
// the explicit scheme's limit: after the loads stop, K + V and the momentum
// map are constant to solver tolerance and round-off (not merely bounded).
// Default solver tolerance 1e-13: at this Δt the scaled residual (3.10) of
// the first steps from rest stalls near 6e-13, and those steps are accepted
// by the round-off test (3.14) of energy_momentum_scheme.hpp.
TEST_P(FlyingSpaghetti, EnergyMomentumSchemeConservesEnergyToTolerance) {
  const SimulationConfig c = parse_config(
      example_config(GetParam()), "<em>",
      {"integrator.scheme=\"energy-momentum\"", "integrator.dt=0.05", "integrator.tolerance=1e-13"});
  ASSERT_GT(c.integrator.dt, 5 * stable_time_step(c.model));
  auto integrator = make_integrator(c.model, c.initial, c.integrator);
  while (integrator->time() < 2.6 - 1e-9) integrator->step();
  const Diagnostics d0 = integrator->diagnostics();
  EXPECT_GT(d0.external_work, 100);
  const double e0 = d0.kinetic + d0.potential;
  // Through the forced phase K + V − W is conserved as well (dead loads,
  // work f̄·ζ = F·Δr exact).
  EXPECT_LT(std::abs(d0.total()), 1e-13 * e0);
  double max_dj = 0, max_de = 0;
  while (integrator->time() < 8) {
    integrator->step();
    const Diagnostics d = integrator->diagnostics();
    max_dj = std::max(max_dj, (d.momentum - d0.momentum).norm());
    max_de = std::max(max_de, std::abs(d.kinetic + d.potential - e0));
  }
  std::cout << "[ em       ] " << GetParam() << ": forced |K+V−W|/(K+V) " << std::abs(d0.total()) / e0
            << ", free |Δ(K+V)|/(K+V) " << max_de / e0 << ", |ΔJ|/|J| " << max_dj / d0.momentum.norm()
            << "\n";
  EXPECT_LT(max_dj, 1e-12 * d0.momentum.norm()) << max_dj;
  EXPECT_LT(max_de, 1e-13 * e0) << max_de / e0;
}

// The planar case stays in its plane: z = 0 and rotations about z only.
TEST(FlyingSpaghettiPlanar, MotionStaysInThePlane) {
  const SimulationConfig c = example("flying-spaghetti");
  auto integrator = make_integrator(c.model, c.initial, c.integrator);
  while (integrator->time() < 5) integrator->step();
  for (const Se3& g : integrator->poses()) {
    EXPECT_EQ(g.r.z(), 0.0);
    EXPECT_LT((g.R.col(2) - Vector3::UnitZ()).norm(), 1e-14);
  }
  EXPECT_GT(std::abs(integrator->poses().back().r.y()), 1);
}

// Largest (sign = +1) or smallest (sign = −1) value of z on [t0, t1] of a
// sampled history, refined by the parabola through the sample and its two
// neighbours: {time, value}.
struct Extremum {
  double time, value;
};
Extremum extremum(const std::vector<double>& t, const std::vector<double>& z, double t0, double t1,
                  double sign) {
  std::size_t k = 0;
  bool found = false;
  for (std::size_t i = 1; i + 1 < t.size(); ++i)
    if (t[i] >= t0 && t[i] <= t1 && (!found || sign * z[i] > sign * z[k])) k = i, found = true;
  EXPECT_TRUE(found);
  const double h = t[k + 1] - t[k], a = z[k - 1], b = z[k], c = z[k + 1];
  const double s = 0.5 * (a - c) / (a - 2 * b + c);  // vertex offset in steps
  return {t[k] + s * h, b - 0.25 * (a - c) * s};
}

// Out-of-plane displacement of the right-angle cantilever (Simo & Vu-Quoc
// 1988, the elbow and tip curves of their figure), digitised points published
// with AeroBeams.jl (test/referenceData/elbowFrame/u3_elbow.txt), the elbow's
// first swing t ≤ 8 s (before its first zero crossing).
constexpr double kSvqElbow[][2] = {
    {0.9599, 1.0267}, {1.3220, 2.0130}, {1.5256, 2.8603}, {1.7359, 3.6047}, {1.9227, 4.1674},
    {2.2075, 4.7058}, {2.5052, 5.1291}, {2.7182, 5.3467}, {3.0479, 5.5035}, {3.3050, 5.4849},
    {3.6000, 5.2421}, {3.8227, 4.7816}, {4.0211, 4.2726}, {4.3358, 3.7755}, {4.6317, 3.3572},
    {4.9271, 3.0237}, {5.2406, 2.7627}, {5.7128, 2.5742}, {6.1294, 2.4765}, {6.4840, 2.5304},
    {6.9054, 2.6870}, {7.2484, 2.6259}, {7.6169, 2.3830}, {7.9006, 1.9587}};

// Right-angle cantilever, the full 30 s as printed: the work of the elbow
// force closes the balance, K + V − W stays at 0 within 1e-5 of the largest
// mechanical energy, and the structure does swing out of its plane.
TEST(RightAngle, EnergyBalanceAndOutOfPlaneSwing) {
  const SimulationConfig c = example("right-angle");
  auto integrator = make_integrator(c.model, c.initial, c.integrator);
  const int elbow = 5, tip = c.model.nodes() - 1;
  double max_err = 0, scale = 0, elbow_max = 0, tip_max = 0, w_at_2 = 0;
  while (integrator->time() < c.duration - 1e-9) {
    integrator->step();
    const Diagnostics d = integrator->diagnostics();
    max_err = std::max(max_err, std::abs(d.total()));
    scale = std::max(scale, d.kinetic + d.potential);
    elbow_max = std::max(elbow_max, std::abs(integrator->poses()[elbow].r.z()));
    tip_max = std::max(tip_max, std::abs(integrator->poses()[tip].r.z()));
    if (std::abs(d.time - 2.5) < 0.5 * c.integrator.dt) w_at_2 = d.external_work;
  }
  const Diagnostics d = integrator->diagnostics();
  EXPECT_LT(max_err, 1e-5 * scale) << max_err / scale;
  // No work after the load ends at t = 2.
  EXPECT_NEAR(d.external_work, w_at_2, 1e-9 * w_at_2);
  EXPECT_GT(elbow_max, 3);
  EXPECT_GT(tip_max, 7);
}

// Right-angle cantilever with 10 elements a leg (the example's 5 lag by
// 0.7 s at t = 16): the elbow and tip histories are the published ones.
// Extremes of the SVQ curves (parabola through the three digitised points
// around each): elbow +5.51 at 3.14 s, −3.89 at 10.72 s; tip +8.30 at 7.61 s,
// −9.67 at 15.95 s. Tolerances: 0.3 in z = the ±0.2 of the digitisation +
// this mesh's error (10 elements a leg; 40 a leg move the extremes by ≤ 0.1);
// 0.4 s in time: the digitised points near these flat extremes are 0.3–0.75 s
// apart (the vertex is uncertain by ~±0.3 s) and 40 elements a leg put the
// tip's minimum 0.2 s later than 10 do. Measured (10 a leg): 5.45 at 3.10,
// −3.93 at 10.71, 8.22 at 7.42, −9.89 at 15.61; first swing worst 0.44.
// The elbow's first swing is compared point by point within 0.5 (0.3 + an
// assumed ±0.05 s of the digitiser's times on slopes up to 3.5/s).
TEST(RightAngle, PublishedElbowAndTipHistory) {
  const SimulationConfig c = right_angle_mesh(10, true);
  auto integrator = make_integrator(c.model, c.initial, c.integrator);
  const int elbow = 10, tip = c.model.nodes() - 1;
  ASSERT_NEAR(c.model.reference.poses[elbow].r.x(), 10, 1e-12);
  ASSERT_NEAR(c.model.reference.poses[elbow].r.y(), 10, 1e-12);
  std::vector<double> t, z_elbow, z_tip;
  while (integrator->time() < 18) {
    integrator->step();
    if (integrator->steps() % 25 == 0) {  // every 0.02 s
      t.push_back(integrator->time());
      z_elbow.push_back(integrator->poses()[elbow].r.z());
      z_tip.push_back(integrator->poses()[tip].r.z());
    }
  }
  struct Published {
    const char* what;
    const std::vector<double>& z;
    double t0, t1, sign, time, value;
  };
  const Published svq[] = {{"elbow max", z_elbow, 1, 6, +1, 3.14, 5.51},
                           {"elbow min", z_elbow, 8, 13, -1, 10.72, -3.89},
                           {"tip max", z_tip, 4, 10, +1, 7.61, 8.30},
                           {"tip min", z_tip, 12, 18, -1, 15.95, -9.67}};
  for (const Published& p : svq) {
    const Extremum e = extremum(t, p.z, p.t0, p.t1, p.sign);
    EXPECT_NEAR(e.value, p.value, 0.3) << p.what << " at t = " << e.time;
    EXPECT_NEAR(e.time, p.time, 0.4) << p.what << " = " << e.value;
  }
  double worst = 0;
  for (const auto& [ts, zs] : kSvqElbow) {
    const auto k = static_cast<std::size_t>(std::lround(ts / 0.02)) - 1;  // nearest sample
    ASSERT_NEAR(t[k], ts, 0.011);
    const double z = z_elbow[k] + (z_elbow[k + 1] - z_elbow[k]) * (ts - t[k]) / (t[k + 1] - t[k]);
    worst = std::max(worst, std::abs(z - zs));
  }
  EXPECT_LT(worst, 0.5);
}

// First out-of-plane mode of the L-frame: closed form ω₁ = 0.3284 (period
// 19.13 s; with ρI → 0 it would be 16.96 s, so the rotary inertia ρJ =
// diag(20, 10, 10) is what sets it). The discrete model's period converges to
// it at first order in h (the elbow's 90° turn is spread over the one element
// after the elbow, an O(h) change of the corner): measured errors −1.22 %,
// −0.74 %, −0.41 %, −0.21 % with 5, 10, 20, 40 elements a leg, i.e. ratios
// 1.64, 1.83, 1.92 → 2 and a Richardson limit −0.02 % (the 20/40 pair is in
// right_angle_long_test). Here: 10 a leg within 1 %, and halving h
// from the example's 5 to 10 shrinks the error by the pre-asymptotic 1.4–2.2×.
// (The nonlinear example swings with a shorter apparent period, tip extremes
// 8.3 s apart: at amplitude 9 on legs of 10 the response is far from linear.)
TEST(RightAngle, FirstOutOfPlaneModeMatchesClosedForm) {
  const LFrame f;
  const double omega = f.first_frequency();
  const double period = 2 * std::numbers::pi / omega;
  // The mode satisfies the 12 conditions: a null vector of A(ω₁).
  const Eigen::JacobiSVD<Eigen::Matrix<double, 12, 12>> svd(f.matrix(omega));
  EXPECT_LT(svd.singularValues()(11), 1e-9 * svd.singularValues()(0));
  const double e5 = discrete_period(example("right-angle"), f, omega) / period - 1;
  const double e10 = discrete_period(right_angle_mesh(10), f, omega) / period - 1;
  EXPECT_LT(std::abs(e10), 1e-2) << e10;
  const double ratio = e5 / e10;
  EXPECT_GT(ratio, 1.4) << e5 << " " << e10;
  EXPECT_LT(ratio, 2.2) << e5 << " " << e10;
}

// steel-wire: the prestressed string as configured (it runs once the
// energy-momentum scheme is merged): stretched positions held by the pins,
// tension α E A, the first-mode velocity profile.
TEST(SteelWire, ConfigIsThePrestressedString) {
  const SimulationConfig c = example("steel-wire");
  EXPECT_EQ(c.integrator.scheme, Scheme::kEnergyMomentum);
  EXPECT_NEAR(1 / c.integrator.dt, 44100, 1e-9);
  EXPECT_EQ(c.model.start, Support::kPinned);
  EXPECT_EQ(c.model.end, Support::kPinned);
  EXPECT_EQ(c.model.elements(), 8);
  const double alpha = 4e-3, L = 0.6, r = 5e-4;
  const double A = std::numbers::pi * r * r, EA = 2e11 * A;
  EXPECT_NEAR(c.model.properties.stiffness[3], EA, 1e-6 * EA);
  ASSERT_EQ(c.initial.poses.size(), 9u);
  EXPECT_NEAR(c.initial.poses.back().r.x(), (1 + alpha) * L, 1e-15);
  // The stored energy of the stretch is that of the tension T = αEA ≈ 628 N.
  const Discretisation disc(c.model, c.integrator.map);
  EXPECT_NEAR(disc.stored_energy(c.initial.poses), 0.5 * EA * alpha * alpha * L, 1e-9);
  EXPECT_NEAR(alpha * EA, 628.3, 0.1);
  for (int a = 0; a <= 8; ++a)
    EXPECT_NEAR(c.initial.body_twists[a][4], 0.1 * std::sin(std::numbers::pi * a / 8), 1e-15);
}

}  // namespace
}  // namespace liebeam
