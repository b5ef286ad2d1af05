// The hand-derived Jacobian of f(ξ) = dexp⁻¹_{Δtξ}ᵀ 𝕁ξ (exp_momentum, behind
// ExplicitNodeEquation<ExpMap>::momentum) against the ceres::Jet reference
// testing::autodiff_momentum<ExpMap>, at random ξ, inertias and Δt, for
// rotation increments θ = |Δtω| from 1e-9 to 3 and on both sides of the
// series thresholds θ² = 0.25 and θ² = 1. Also the θ²-derivative series and
// closed forms of se3_impl.hpp against 50-digit reference values, and the
// native node solver's reduced equation (2.5)–(2.8) of explicit_scheme.hpp
// (both maps, with and without damping, pinned): v(ω) solves the linear rows,
// R(ω) is the rotational residual and R'(ω) the Schur complement of the Jet
// Jacobian of the six rows.

#include <gtest/gtest.h>

#include <ceres/jet.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <type_traits>
#include <vector>

#include "integrators/explicit_scheme.hpp"
#include "liebeam/retraction.hpp"
#include "testing/autodiff_momentum.hpp"

namespace liebeam {
namespace {

constexpr double kTolerance = 1e-12;

double relative_difference(const Matrix6& a, const Matrix6& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(b.cwiseAbs().maxCoeff(), 1e-300);
}

/// Rotation increments θ = |Δtω| to test: tiny, moderate, large, and both sides
/// of (and exactly on) θ² = 0.25 and θ² = 1.
std::vector<double> rotation_increments() {
  std::vector<double> th = {0.0, 1e-9, 1e-7, 1e-5, 1e-3, 1e-2, 0.1, 0.3, 0.7, 1.3, 1.7, 2.0,
                            2.5, 2.9, 3.0};
  for (double s : {0.25, 1.0})
    for (double rel : {-1e-3, -1e-8, -1e-14, 0.0, 1e-14, 1e-8, 1e-3})
      th.push_back(std::sqrt(s * (1 + rel)));
  th.push_back(std::nextafter(0.5, 0.0));
  th.push_back(std::nextafter(1.0, 0.0));
  th.push_back(std::nextafter(1.0, 2.0));
  return th;
}

TEST(ExpJacobian, MatchesJetAtRandomPoints) {
  std::mt19937_64 rng(20261213);
  std::uniform_real_distribution<double> unit(-1, 1), logu(-4, 2), logdt(-6, 0), lin(0, 2);
  double worst = 0, worst_part = 0;
  std::ostringstream worst_case;
  int cases = 0;
  for (double theta : rotation_increments()) {
    for (int rep = 0; rep < 200; ++rep) {
      const double dt = std::pow(10.0, logdt(rng));
      Vector3 dir(unit(rng), unit(rng), unit(rng));
      dir.normalize();
      Vector3 vdir(unit(rng), unit(rng), unit(rng));
      // Δt|v| from 0 to 2, or tiny.
      const double vmag = rep % 5 == 0 ? 1e-9 : lin(rng);
      Vector6 xi;
      xi.head<3>() = (theta / dt) * dir;
      xi.tail<3>() = (vmag / dt) * vdir.normalized();
      Vector6 inertia;
      for (int i = 0; i < 6; ++i) inertia[i] = std::pow(10.0, logu(rng));
      Matrix6 Ja, Jj;
      const Vector6 fa = ExplicitNodeEquation<ExpMap>::momentum(xi, inertia, dt, &Ja);
      const Vector6 fj = testing::autodiff_momentum<ExpMap>(xi, inertia, dt, &Jj);
      const Vector6 f0 = ExplicitNodeEquation<ExpMap>::momentum(xi, inertia, dt, nullptr);
      ASSERT_TRUE(Ja.allFinite()) << "theta " << theta;
      // The value is the same function with and without the Jacobian, and
      // the Jet's value part to round-off.
      ASSERT_EQ(fa, f0);
      ASSERT_LE((fa - fj).cwiseAbs().maxCoeff(), 1e-14 * fj.cwiseAbs().maxCoeff());
      const double e = relative_difference(Ja, Jj);
      ++cases;
      if (e > worst) {
        worst = e;
        worst_case.str("");
        worst_case.precision(17);
        worst_case << "theta " << theta << " dt " << dt << " xi " << xi.transpose()
                   << " inertia " << inertia.transpose() << "\nanalytic\n"
                   << Ja << "\njet\n"
                   << Jj;
      }
      EXPECT_LE(e, kTolerance) << "theta " << theta << " dt " << dt << " vmag " << vmag;
      // The Δt ∂_x part alone (J − dexp⁻¹ᵀ𝕁), where it is not swamped by the
      // first: checks the coefficient-derivative terms with their own scale.
      const Matrix6 S = ExpMap::dtau_inv<double>(Vector6(dt * xi)).transpose() *
                        inertia.asDiagonal();
      const Matrix6 Da = Ja - S, Dj = Jj - S;
      if (Dj.cwiseAbs().maxCoeff() > 1e-2 * Jj.cwiseAbs().maxCoeff()) {
        const double ed = relative_difference(Da, Dj);
        worst_part = std::max(worst_part, ed);
        EXPECT_LE(ed, 1e-10) << "theta " << theta << " dt " << dt << " vmag " << vmag;
      }
    }
  }
  std::cout << cases << " cases, worst relative difference " << worst
            << " (Δt ∂_x part alone: " << worst_part << ")\n";
  EXPECT_LE(worst, kTolerance) << worst_case.str();
}

TEST(ExpJacobian, PureRotationAndPureTranslation) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> unit(-1, 1);
  for (double theta : rotation_increments()) {
    for (int mode = 0; mode < 2; ++mode) {
      const double dt = 1e-3;
      Vector6 xi = Vector6::Zero();
      Vector3 dir(unit(rng), unit(rng), unit(rng));
      dir.normalize();
      if (mode == 0) xi.head<3>() = (theta / dt) * dir;  // v = 0 (pinned nodes)
      else xi.tail<3>() = (theta / dt) * dir;            // ω = 0
      const Vector6 inertia(0.3, 0.2, 0.5, 7, 11, 13);
      Matrix6 Ja, Jj;
      ExplicitNodeEquation<ExpMap>::momentum(xi, inertia, dt, &Ja);
      testing::autodiff_momentum<ExpMap>(xi, inertia, dt, &Jj);
      EXPECT_LE(relative_difference(Ja, Jj), kTolerance) << "theta " << theta << " mode " << mode;
    }
  }
}

/// The θ²-derivatives of c, q₂, q₃, d against 50-digit values (mpmath,
/// numerical differentiation of the closed forms at the exact double θ²), on
/// both sides of θ² = 0.25 and θ² = 1 and up to θ = 3. Also prints the Jet
/// derivatives of the coefficient functions' own errors, for comparison.
TEST(ExpJacobian, CoefficientDerivativesMatchReference) {
  struct Row {
    double s, c, q2, q3, d;
  };
  const Row rows[] = {
      {0x1.2725dd1d243acp-60, -0.0083333333333333333333, -0.0013888888888888888889,
       -0.0003968253968253968254, 0.0013888888888888888889},
      {0x1.0c6f7a0b5ed8dp-20, -0.0083333329365079447751, -0.0013888888392857151124,
       -0.00039682538029100559163, 0.0013888889550264575066},
      {0x1.47ae147ae147bp-7, -0.0083293659059844556801, -0.0013883929398064646855,
       -0.00039666008296937139322, 0.0013895505126496710231},
      {0x1.70a3d70a3d70ap-4, -0.0082976859389054684645, -0.001384431293519273551,
       -0.00039533973431233255511, 0.0013948614201774307604},
      {0x1.fffffffffffffp-3, -0.0082346421212377158233, -0.001376539634955667258,
       -0.00039271053792807603209, 0.001405579605540907762},
      {0x1.0000000000000p-2, -0.0082346421212377158124, -0.0013765396349556672566,
       -0.00039271053792807603163, 0.0014055796055409077638},
      {0x1.0000000000001p-2, -0.0082346421212377157906, -0.0013765396349556672539,
       -0.00039271053792807603072, 0.0014055796055409077676},
      {0x1.f5c28f5c28f5cp-2, -0.0081408620993298547106, -0.0013647808495501134492,
       -0.00038879534856133761117, 0.0014219017615387177854},
      {0x1.fffffffffffffp-1, -0.007944675722225098764, -0.0013401041402276881335,
       -0.00038058844160673216965, 0.0014575928456183325033},
      {0x1.0000000000000p+0, -0.0079446757222250987217, -0.0013401041402276881281,
       -0.00038058844160673216788, 0.0014575928456183325112},
      {0x1.0000000000001p+0, -0.0079446757222250986372, -0.0013401041402276881175,
       -0.00038058844160673216434, 0.001457592845618332527},
      {0x1.b0a3d70a3d70ap+0, -0.0076858331506902547502, -0.0013073808742691581672,
       -0.00036972557378953846541, 0.0015081707469260173448},
      {0x1.0000000000000p+2, -0.0068720944754479709346, -0.0012031836520530768969,
       -0.00033529803370607018101, 0.0016992357303663318005},
      {0x1.9000000000000p+2, -0.0061528295875624767015, -0.0011092088792517762576,
       -0.00030447839929099905739, 0.0019244871523524979421},
      {0x1.2000000000000p+3, -0.0053635030576523908681, -0.0010036968709038544837,
       -0.00027016889838036603392, 0.002269674848916882159},
  };
  using Jet = ceres::Jet<double, 1>;
  auto rel = [](double a, double ref) { return std::abs(a - ref) / std::abs(ref); };
  double worst = 0, worst_jet = 0;
  for (const Row& r : rows) {
    const auto k = detail::so3_coefficients(r.s);
    const auto dk = detail::so3_coefficient_derivatives(r.s, k);
    const double e = std::max({rel(dk.c, r.c), rel(dk.q2, r.q2), rel(dk.q3, r.q3), rel(dk.d, r.d)});
    worst = std::max(worst, e);
    EXPECT_LE(e, 2e-12) << "theta2 " << r.s << ": c' " << rel(dk.c, r.c) << " q2' "
                        << rel(dk.q2, r.q2) << " q3' " << rel(dk.q3, r.q3) << " d' "
                        << rel(dk.d, r.d);
    const Jet sj(r.s, 0);
    const auto kj = detail::so3_coefficients(sj);
    const Jet dj = detail::so3_dinv_coefficient(sj);
    worst_jet = std::max({worst_jet, rel(kj.c.v[0], r.c), rel(kj.q2.v[0], r.q2),
                          rel(kj.q3.v[0], r.q3), rel(dj.v[0], r.d)});
  }
  std::cout << "worst relative error of the θ²-derivatives " << worst << " (Jets: " << worst_jet
            << ")\n";
}

TEST(ExpJacobian, CayleyStillMatchesJet) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> unit(-1, 1);
  for (int rep = 0; rep < 200; ++rep) {
    Vector6 xi, inertia;
    for (int i = 0; i < 6; ++i) {
      xi[i] = 300 * unit(rng);
      inertia[i] = 1 + unit(rng);
    }
    Matrix6 Ja, Jj;
    ExplicitNodeEquation<CayleyMap>::momentum(xi, inertia, 1e-3, &Ja);
    testing::autodiff_momentum<CayleyMap>(xi, inertia, 1e-3, &Jj);
    EXPECT_LE(relative_difference(Ja, Jj), kTolerance);
  }
}

// The native solver's reduced node equation: at random ξ = (ω, v) (the same
// regimes as above) take p_v from the linear rows of F(ξ) = f(ξ) + ĉ𝕁ξ and a
// random p_ω; then (2.5) must give back v, R(ω) must be F_ω − p_ω, and R'(ω)
// the Schur complement J_ωω − J_ωv J_vv⁻¹ J_vω of the Jet Jacobian of F (the
// derivative of the rotational rows along the solution of the linear ones).
// A pinned node is the case p_v = 0 (then v = 0 and R' = J_ωω).
template <typename Map>
void check_reduced_node(double max_theta, double* worst_out, double* worst_part_out) {
  std::mt19937_64 rng(std::is_same_v<Map, ExpMap> ? 31 : 37);
  std::uniform_real_distribution<double> unit(-1, 1), logu(-4, 2), logdt(-6, 0), lin(0, 2);
  double worst = 0, worst_part = 0;
  int cases = 0;
  for (double theta : rotation_increments()) {
    if (theta > max_theta) continue;
    for (int rep = 0; rep < 120; ++rep) {
      const double dt = std::pow(10.0, logdt(rng));
      const double damping = rep % 3 == 0 ? 0.0 : std::pow(10.0, -6 + 5 * lin(rng) / 2);
      const bool pinned = rep % 7 == 0;
      Vector3 dir(unit(rng), unit(rng), unit(rng));
      Vector3 vdir(unit(rng), unit(rng), unit(rng));
      const double vmag = pinned ? 0.0 : (rep % 5 == 0 ? 1e-9 : lin(rng));
      Vector6 xi;
      xi.head<3>() = (theta / dt) * dir.normalized();
      xi.tail<3>() = (vmag / dt) * vdir.normalized();
      Vector6 inertia;
      for (int i = 0; i < 6; ++i) inertia[i] = std::pow(10.0, logu(rng));
      Matrix6 J;
      Vector6 F = testing::autodiff_momentum<Map>(xi, inertia, dt, &J);
      F += damping * inertia.cwiseProduct(xi);
      J.diagonal() += damping * inertia;
      Vector6 p;
      p.tail<3>() = F.tail<3>();
      for (int i = 0; i < 3; ++i) p[i] = F[i] * (1 + 0.1 * unit(rng)) + 0.1 * inertia[i] * unit(rng) / dt;
      if (pinned) p.tail<3>().setZero();
      Vector3 v;
      Matrix3 Ra;
      const Vector3 R = detail::reduced_node_residual<Map>(xi.head<3>(), p, inertia, dt, damping, &v, &Ra);
      const std::string where = "theta " + std::to_string(theta) + " dt " + std::to_string(dt) +
                                " vmag " + std::to_string(vmag) + " damping " + std::to_string(damping) +
                                (pinned ? " pinned" : "");
      ASSERT_TRUE(Ra.allFinite()) << where;
      // (2.5) gives back the linear momentum 𝕁_v v to round-off of p_v (v itself
      // only to that over the smallest inertia: the inertias span 10⁶ here), and
      // R the rotational rows to round-off of their terms, with v's error
      // δv ~ ε|p_v|/min 𝕁_v carried by u × q, of size ½Δt|δv||p_v|.
      const Vector3 Iv = inertia.tail<3>();
      EXPECT_LE(Iv.cwiseProduct(v - xi.tail<3>()).norm(), 1e-14 * p.tail<3>().norm() + 1e-300)
          << where;
      const double row_scale = F.head<3>().norm() + p.head<3>().norm() +
                               0.5 * dt * p.tail<3>().squaredNorm() / Iv.minCoeff();
      EXPECT_LE((R - (F.head<3>() - p.head<3>())).norm(), 1e-13 * row_scale) << where;
      const Matrix3 Jww = J.topLeftCorner<3, 3>(), Jwv = J.topRightCorner<3, 3>();
      const Matrix3 Jvw = J.bottomLeftCorner<3, 3>(), Jvv = J.bottomRightCorner<3, 3>();
      Matrix6 S6 = Matrix6::Zero();
      const Matrix3 S = pinned ? Jww : Matrix3(Jww - Jwv * Jvv.partialPivLu().solve(Jvw));
      S6.topLeftCorner<3, 3>() = S;
      Matrix6 A6 = Matrix6::Zero();
      A6.topLeftCorner<3, 3>() = Ra;
      const double e = relative_difference(A6, S6);
      worst = std::max(worst, e);
      ++cases;
      EXPECT_LE(e, kTolerance) << where << "\nreduced\n" << Ra << "\nSchur\n" << S;
      // The Δt part alone (R' − (A_ωωᵀ + ĉ)𝕁_ω), where it is not swamped.
      Matrix6 Z = Matrix6::Zero();
      Z.topLeftCorner<3, 3>() =
          Map::dtau_inv(Vector6(dt * xi)).transpose().template topLeftCorner<3, 3>() *
          inertia.head<3>().asDiagonal();
      Z.topLeftCorner<3, 3>().diagonal() += damping * inertia.head<3>();
      if ((S6 - Z).cwiseAbs().maxCoeff() > 1e-2 * S6.cwiseAbs().maxCoeff()) {
        const double ed = relative_difference(A6 - Z, S6 - Z);
        worst_part = std::max(worst_part, ed);
        EXPECT_LE(ed, 1e-10) << where;
      }
    }
  }
  std::cout << Map::kName << ": " << cases << " reduced-node cases, worst relative difference "
            << worst << " (Δt part alone: " << worst_part << ")\n";
  *worst_out = worst;
  *worst_part_out = worst_part;
}

TEST(ReducedNodeJacobian, ExpMatchesSchurComplementOfJet) {
  double worst = 0, part = 0;
  check_reduced_node<ExpMap>(3.0, &worst, &part);
  EXPECT_LE(worst, kTolerance);
}

TEST(ReducedNodeJacobian, CayleyMatchesSchurComplementOfJet) {
  double worst = 0, part = 0;
  check_reduced_node<CayleyMap>(3.0, &worst, &part);
  EXPECT_LE(worst, kTolerance);
}

// The exp node's Newton iteration starts with the Cayley form (2.7) of R' at
// the same ω: both maps have dτ⁻¹_x = I − ½ad_x + O(|x|²), so the two must
// differ by O(|x|²) relative, x = Δtξ (with and without damping, free and
// pinned). Halving x must quarter the difference (observed order in [1.8, 2.2])
// and the difference stay below |x|²; for Cayley the two are the same matrix.
TEST(ReducedNodeJacobian, ExpApproximationIsSecondOrderInTheStep) {
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> unit(-1, 1), near_one(0.5, 2);
  double worst_order = 0, best_order = 10;
  for (int rep = 0; rep < 40; ++rep) {
    const double dt = 1e-3;
    const double damping = rep % 2 == 0 ? 0.0 : 0.05;
    const bool pinned = rep % 5 == 0;
    Vector6 inertia;
    for (int i = 0; i < 6; ++i) inertia[i] = near_one(rng);
    Vector6 dir;
    for (int i = 0; i < 6; ++i) dir[i] = unit(rng);
    if (pinned) dir.tail<3>().setZero();
    dir.normalize();
    double previous = 0;
    for (const double size : {0.2, 0.1, 0.05, 0.025}) {  // |Δtξ|
      const Vector6 xi = (size / dt) * dir;
      Vector6 p = testing::autodiff_momentum<ExpMap>(xi, inertia, dt, nullptr);
      p += damping * inertia.cwiseProduct(xi);
      for (int i = 0; i < 3; ++i) p[i] *= 1 + 0.1 * unit(rng);
      Vector3 v;
      Matrix3 J, Ja;
      detail::reduced_node_residual<ExpMap>(xi.head<3>(), p, inertia, dt, damping, &v, &J, &Ja);
      const double diff = (Ja - J).norm() / J.norm();
      EXPECT_LE(diff, size * size) << "rep " << rep << " |x| " << size;
      if (previous > 0) {
        const double order = std::log2(previous / diff);
        worst_order = std::max(worst_order, order);
        best_order = std::min(best_order, order);
        EXPECT_GE(order, 1.8) << "rep " << rep << " |x| " << size;
        EXPECT_LE(order, 2.2) << "rep " << rep << " |x| " << size;
      }
      previous = diff;
      Matrix3 Jc, Jca;
      detail::reduced_node_residual<CayleyMap>(xi.head<3>(), p, inertia, dt, damping, &v, &Jc, &Jca);
      EXPECT_EQ(Jc, Jca);
    }
  }
  std::cout << "observed order of the approximate exp node Jacobian: " << best_order << " … "
            << worst_order << "\n";
}

}  // namespace
}  // namespace liebeam
