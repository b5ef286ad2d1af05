// The hand-derived Newton Jacobians of the energy–momentum scheme
// (integrators/energy_momentum_element.hpp) against automatic
// differentiation of the same kernels (ceres::Jet, instantiated only here):
// element forces at random curved, prestressed, nearly rigid, tiny and zero
// increments, in every regime of the removable-singularity blends of (3.6)
// and (3.8), with and without Kelvin–Voigt damping; node terms with loads and
// mass-proportional damping; the driven pin's reaction arm. Both maps.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <map>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "integrators/driven_pin.hpp"
#include "integrators/energy_momentum_element.hpp"
#include "liebeam/discretisation.hpp"
#include "testing/beams.hpp"
#include "testing/random.hpp"

namespace liebeam {
namespace {

using detail::em::ElementFrame;
using detail::em::ElementJacobian;
using detail::em::ElementTerms;
using Jet12 = test::Jet<12>;
using Jet6 = test::Jet<6>;
using Matrix6x12 = Eigen::Matrix<double, 6, 12>;

/// ‖a − b‖_max / ‖b‖_max (∞ for NaN).
template <typename A, typename B>
double relative(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  const double scale = b.cwiseAbs().maxCoeff();
  const double d = test::max_abs_diff(a, b);
  return scale > 0 ? d / scale : d;
}

using JetLD = ceres::Jet<long double, 12>;

/// Force values and Jacobians (12 × 12, rows F_a then F_b) of element_kernel
/// for scalar T at z = (za, zb): the hand-derived ones for T = double, the
/// automatic derivatives for Jets.
template <typename Map, typename T>
std::pair<Eigen::Matrix<double, 12, 1>, Eigen::Matrix<double, 12, 12>> forces(
    const ElementFrame& f, const Vector6& za, const Vector6& zb, ElementTerms<double>* terms) {
  Eigen::Matrix<double, 12, 1> v;
  Eigen::Matrix<double, 12, 12> J;
  if constexpr (std::is_same_v<T, double>) {
    ElementJacobian jac;
    detail::em::element_kernel<Map, double>(f, za, zb, terms, false, &jac);
    v << terms->force_a, terms->force_b;
    J << jac.force_a, jac.force_b;
  } else {
    Vector6T<T> ja, jb;
    for (int i = 0; i < 6; ++i) {
      ja[i] = T(za[i], i);
      jb[i] = T(zb[i], 6 + i);
    }
    ElementTerms<T> jt;
    detail::em::element_kernel<Map, T>(f, ja, jb, &jt, false);
    for (int i = 0; i < 6; ++i) {
      v[i] = static_cast<double>(jt.force_a[i].a);
      v[6 + i] = static_cast<double>(jt.force_b[i].a);
      for (int k = 0; k < 12; ++k) {
        J(i, k) = static_cast<double>(jt.force_a[i].v[k]);
        J(6 + i, k) = static_cast<double>(jt.force_b[i].v[k]);
      }
    }
  }
  return {v, J};
}

/// Hand, Jet and extended-precision Jet (long double: 11 more bits) kernels
/// at one state: each double result's distance from the extended one.
struct Comparison {
  double hand_value = 0, hand_jacobian = 0;  ///< hand vs extended
  double jet_value = 0, jet_jacobian = 0;    ///< Jet<double> vs extended
  double hand_vs_jet = 0;                    ///< hand vs Jet<double>, Jacobians
  ElementTerms<double> terms;
};

template <typename Map>
Comparison compare(const ElementFrame& f, const Vector6& za, const Vector6& zb) {
  Comparison c;
  ElementTerms<double> unused;
  const auto hand = forces<Map, double>(f, za, zb, &c.terms);
  const auto jet = forces<Map, Jet12>(f, za, zb, &unused);
  const auto ext = forces<Map, JetLD>(f, za, zb, &unused);
  c.hand_value = relative(hand.first, ext.first);
  c.hand_jacobian = relative(hand.second, ext.second);
  c.jet_value = relative(jet.first, ext.first);
  c.jet_jacobian = relative(jet.second, ext.second);
  c.hand_vs_jet = relative(hand.second, jet.second);
  return c;
}

/// A scale s in [lo, hi] with ratio(s) in (1.2, 1.8): a state inside a
/// blend. A log grid first (near the noise floor the ratio is not
/// monotone), then bisection between the grid points around the crossing.
template <typename F>
double find_blend(F&& ratio, double lo, double hi) {
  const int n = 400;
  double prev_s = lo, prev_r = ratio(lo);
  for (int k = 1; k <= n; ++k) {
    const double s = lo * std::pow(hi / lo, double(k) / n);
    const double r = ratio(s);
    if (r > 1.2 && r < 1.8) return s;
    if (prev_r <= 1.2 && r >= 1.8) {
      double a = prev_s, b = s;
      for (int it = 0; it < 100; ++it) {
        const double m = std::sqrt(a * b);
        const double rm = ratio(m);
        if (rm > 1.2 && rm < 1.8) return m;
        (rm <= 1.2 ? a : b) = m;
      }
    }
    prev_s = s;
    prev_r = r;
  }
  ADD_FAILURE() << "no scale in the blend";
  return lo;
}

class EnergyMomentumJacobian : public ::testing::TestWithParam<RetractionKind> {};

std::string map_name(const ::testing::TestParamInfo<RetractionKind>& info) {
  return to_string(info.param);
}

constexpr double kJacobianTolerance = 1e-9;

TEST_P(EnergyMomentumJacobian, ElementForcesMatchAutomaticDifferentiation) {
  with_retraction(GetParam(), [&](auto m) {
    using Map = decltype(m);
    test::Rng rng;
    double worst_conditioned = 0, worst_singular_hand = 0, worst_singular_jet = 0;
    int seen_c[3] = {0, 0, 0}, seen_d[3] = {0, 0, 0};  // off, blending, on
    std::map<std::string, std::vector<std::pair<double, double>>> singular_values;  // hand, Jet
    // Well-conditioned states: hand and Jet Jacobians agree to ≤ 1e-9 of the
    // Jacobian's size (both at round-off of the extended reference). Near
    // the removable singularities (nearly rigid increments, inside either
    // blend) the kernel's own rounding is amplified — ρ − D̃z carries ρ's
    // absolute rounding ν and is divided by |Qz|², c is at the rounding of
    // ΔΦ by construction — so both double results carry that error (1e-8 …
    // 1e-2 of the Jacobian); there the hand Jacobian must be as close to the
    // extended reference as the Jet one over all such states (within 4×),
    // and state by state within 100× or 1e-6 (which one of the two double
    // results rounds closer is chance; a wrong derivative is off by O(1)).
    // The force values, state by state, within 100× of the Jet's distance or
    // of its median over the regime's states: one Jet result that happens to
    // round 100× closer than usual is chance too.
    auto record = [&](const Comparison& c, const char* regime, bool conditioned) {
      SCOPED_TRACE(regime);
      if (std::getenv("LIEBEAM_JACOBIAN_DEBUG"))
        std::cout << regime << ": hand " << c.hand_jacobian << ", jet " << c.jet_jacobian
                  << ", hand-jet " << c.hand_vs_jet << ", values " << c.hand_value << " / "
                  << c.jet_value << "; c ratio " << c.terms.c_ratio << ", defect ratio "
                  << c.terms.defect_ratio << "\n";
      if (conditioned) {
        EXPECT_LE(c.hand_vs_jet, kJacobianTolerance);
        EXPECT_LE(c.hand_jacobian, kJacobianTolerance);
        EXPECT_LE(c.hand_value, 1e-12);
        worst_conditioned = std::max(worst_conditioned, c.hand_vs_jet);
      } else {
        EXPECT_LE(c.hand_jacobian, std::max(100 * c.jet_jacobian, 1e-6));
        singular_values[regime].emplace_back(c.hand_value, c.jet_value);
        worst_singular_hand = std::max(worst_singular_hand, c.hand_jacobian);
        worst_singular_jet = std::max(worst_singular_jet, c.jet_jacobian);
      }
      auto bucket = [](double r) { return r <= 1 ? 0 : (r < 2 ? 1 : 2); };
      ++seen_c[bucket(c.terms.c_ratio)];
      ++seen_d[bucket(c.terms.defect_ratio)];
    };
    // The kernel's value-only terms at (za, zb) (where the blends stand).
    auto terms_at = [](const ElementFrame& f, const Vector6& za, const Vector6& zb) {
      ElementTerms<double> t;
      detail::em::element_kernel<Map, double>(f, za, zb, &t, false);
      return t;
    };
    // Curved free beam (spaghetti constants), and the same with Kelvin–Voigt.
    auto beam = testing::random_curved_beam(31, 2);
    BeamModel damped = beam.model;
    damped.damping.kelvin_voigt << 1e-3, 2e-3, 2e-3, 5e-4, 1e-3, 1e-3;
    const Discretisation curved(beam.model, GetParam()), viscous(damped, GetParam());
    // A prestressed straight steel string element (piano C4 constants).
    BeamModel string_model;
    const double L = 0.62, n = 25, radius = 0.5e-3;
    string_model.reference =
        ReferenceShape::straight(Vector3::Zero(), Vector3::UnitX(), L, static_cast<int>(n));
    string_model.properties =
        BeamProperties::from_section(Section::circle(radius), Material{7850, 2e11, 8e10});
    const Discretisation string_disc(string_model, GetParam());
    const double ell = L / n, alpha = 2.7e-3;
    const Se3 h_string(Matrix3::Identity(), Vector3((1 + alpha) * ell, 0, 0));
    for (int trial = 0; trial < 12; ++trial) {
      const Se3 h0 = beam.model.reference.poses[0].inverse() * beam.model.reference.poses[1];
      const Se3 h = h0 * ExpMap::tau<double>(rng.twist(0.05, 0.05));
      for (const Discretisation* d : {&curved, &viscous}) {
        const ElementFrame f = detail::em::make_frame<Map>(*d, 0, h, 1e-3);
        const Vector6 c = rng.twist(0.3, 0.5);
        const Vector6 rigid_b = h.inverse().Ad() * c;
        record(compare<Map>(f, rng.twist(0.3, 0.5), rng.twist(0.3, 0.5)), "generic", true);
        record(compare<Map>(f, 1e-9 * rng.twist(1.0), 1e-9 * rng.twist(1.0)), "tiny", true);
        record(compare<Map>(f, c, rigid_b), "rigid", true);
        record(compare<Map>(f, c + 1e-10 * rng.twist(1.0), rigid_b), "nearly rigid", false);
        record(compare<Map>(f, Vector6::Zero(), Vector6::Zero()), "zero", true);
        // Inside the (3.6) blend: z = s z0 with |c|/c₀ ∈ (1.2, 1.8).
        const Vector6 za0 = rng.twist(1.0), zb0 = rng.twist(1.0);
        const double s = find_blend(
            [&](double sc) { return terms_at(f, sc * za0, sc * zb0).c_ratio; }, 1e-12, 1.0);
        record(compare<Map>(f, s * za0, s * zb0), "c blend", false);
        // Inside the gate of Simpson's c: |ρ|_W/(10⁻⁸ℓ) ∈ (1.2, 1.8). There
        // c_S's rounding ε|∇Φ||ρ|, divided by |ρ|², reaches the Jacobian at
        // ~1e-8 of it (both results): a near-singular regime.
        const double sg = find_blend(
            [&](double sc) { return terms_at(f, sc * za0, sc * zb0).simpson_ratio; }, 1e-12, 1.0);
        record(compare<Map>(f, sg * za0, sg * zb0), "Simpson gate", false);
        // Inside the (3.8) blend: a rigid increment plus s times a strain.
        const Vector6 p = rng.twist(1.0);
        const double sd = find_blend(
            [&](double sc) { return terms_at(f, c, rigid_b + sc * p).defect_ratio; }, 1e-18, 1.0);
        record(compare<Map>(f, c, rigid_b + sd * p), "defect blend", false);
      }
      // Prestressed string: millimetre motion at audio rate, and the blends there.
      // Straight (then, with Cayley, Φ_e is exactly quadratic in ρ and c ≡ 0)
      // and slightly bent, as in a vibrating string.
      const Se3 h_bent = h_string * ExpMap::tau<double>(rng.twist(2e-3, 1e-5));
      const ElementFrame fs = detail::em::make_frame<Map>(string_disc, 3, trial % 2 ? h_bent : h_string);
      const Vector6 za = rng.twist(1e-3, 2e-6), zb = rng.twist(1e-3, 2e-6);
      record(compare<Map>(fs, za, zb), "prestressed", true);
      if (trial % 2 == 1 || !std::is_same_v<Map, CayleyMap>) {
        const double s = find_blend(
            [&](double sc) { return terms_at(fs, sc * za, sc * zb).c_ratio; }, 1e-12, 1e3);
        record(compare<Map>(fs, s * za, s * zb), "prestressed c blend", false);
      }
      const Vector6 rigid_b = fs.h_inv.Ad() * za;
      const double sd = find_blend(
          [&](double sc) { return terms_at(fs, za, rigid_b + sc * zb).defect_ratio; }, 1e-18, 1.0);
      record(compare<Map>(fs, za, rigid_b + sd * zb), "prestressed defect blend", false);
    }
    std::cout << "[ element  ] " << Map::kName << ": hand vs Jet, well-conditioned states "
              << worst_conditioned << "; near the singularities, distance from the extended "
              << "reference: hand " << worst_singular_hand << ", Jet " << worst_singular_jet
              << "; (3.6) off/blend/on " << seen_c[0] << "/"
              << seen_c[1] << "/" << seen_c[2] << ", (3.8) " << seen_d[0] << "/" << seen_d[1]
              << "/" << seen_d[2] << "\n";
    EXPECT_LE(worst_singular_hand, 4 * worst_singular_jet + kJacobianTolerance);
    for (auto& [regime, values] : singular_values) {
      std::vector<double> jet;
      for (const auto& v : values) jet.push_back(v.second);
      std::nth_element(jet.begin(), jet.begin() + jet.size() / 2, jet.end());
      const double median = jet[jet.size() / 2];
      for (const auto& [hand, jet_value] : values)
        EXPECT_LE(hand, std::max({100 * jet_value, 100 * median, 1e-10}))
            << regime << " (Jet median " << median << ")";
    }
    for (int k = 0; k < 3; ++k) {
      EXPECT_GT(seen_c[k], 0) << "(3.6) regime " << k << " not exercised";
      EXPECT_GT(seen_d[k], 0) << "(3.8) regime " << k << " not exercised";
    }
  });
}

TEST_P(EnergyMomentumJacobian, NodeTermsMatchAutomaticDifferentiation) {
  with_retraction(GetParam(), [&](auto m) {
    using Map = decltype(m);
    test::Rng rng;
    double worst = 0;
    for (int trial = 0; trial < 200; ++trial) {
      const Vector6 M = (Vector6() << 20, 10, 10, 1, 1, 1).finished() * rng.uniform(0.1, 2.0);
      const Vector6 mu = rng.twist(3.0);
      const Se3 g = rng.pose(2.0);
      const Vector6 load = trial % 3 == 0 ? Vector6::Zero() : rng.twist(5.0);
      const double dt = rng.uniform(1e-4, 1e-1), c = trial % 2 ? 0.0 : rng.uniform(0, 3);
      const double scale = trial % 4 == 0 ? 1e-8 : 0.5;
      const Vector6 z = rng.twist(scale);
      Matrix6 J;
      Vector6 fbar;
      const Vector6 r =
          detail::em::node_residual<Map, double>(z, M, mu, g, load, dt, c, &fbar, &J);
      const Vector6T<Jet6> zj = test::jet_seed<6>(z);
      Vector6T<Jet6> fj;
      const Vector6T<Jet6> rj = detail::em::node_residual<Map, Jet6>(zj, M, mu, g, load, dt, c, &fj);
      EXPECT_LE(relative(r, test::jet_values(rj)), 1e-14);
      const double e = relative(J, test::jet_jacobian<6, 6>(rj));
      EXPECT_LE(e, kJacobianTolerance) << "trial " << trial;
      worst = std::max(worst, e);
    }
    std::cout << "[ node     ] " << Map::kName << ": worst relative Jacobian " << worst << "\n";
  });
}

TEST_P(EnergyMomentumJacobian, DrivenPinArmMatchesAutomaticDifferentiation) {
  with_retraction(GetParam(), [&](auto m) {
    using Map = decltype(m);
    test::Rng rng;
    double worst = 0;
    for (int trial = 0; trial < 200; ++trial) {
      const Vector6 z = rng.twist(trial % 4 == 0 ? 1e-8 : 0.7);
      const Vector3 rv = rng.vector3(2.0);
      const Eigen::Matrix<double, 3, 6> J = detail::em::pin_arm_jacobian<Map>(z, rv);
      const Vector3T<Jet6> yj =
          detail::em::pin_arm_times<Map, Jet6>(test::jet_seed<6>(z), Vector3T<Jet6>(rv.cast<Jet6>()));
      const double e = relative(J, test::jet_jacobian<6, 3>(yj));
      EXPECT_LE(e, kJacobianTolerance) << "trial " << trial;
      worst = std::max(worst, e);
    }
    std::cout << "[ pin arm  ] " << Map::kName << ": worst relative Jacobian " << worst << "\n";
  });
}


// The second-derivative primitives the Jacobians are built from, against
// Jets: P(x, m) = ∂_x(dτ⁻¹_xᵀ m) and S(x, m) = ∂_x(dτ_xᵀ m) of both maps
// (and dτ_xᵀ m against the matrix)
// (including the exp map's series branches near θ = 0 and up to θ = 3), the
// driven pin's ∂v/∂ω, and the blend's σ'.
TEST_P(EnergyMomentumJacobian, RetractionSecondDerivativesMatchAutomaticDifferentiation) {
  with_retraction(GetParam(), [&](auto m) {
    using Map = decltype(m);
    test::Rng rng;
    double worst_p = 0, worst_s = 0, worst_pin = 0;
    for (int trial = 0; trial < 400; ++trial) {
      const double angle = trial < 40 ? 1e-9 * trial : rng.uniform(0, 3.0);
      const Vector6 x = twist<double>(angle * rng.unit_vector(), rng.vector3(2.0));
      const Vector6 mu = rng.twist(3.0);
      const Vector6T<Jet6> xj = test::jet_seed<6>(x);
      const Vector6T<Jet6> pj = Map::dtau_inv_transpose_times(xj, Vector6T<Jet6>(mu.cast<Jet6>()));
      const Vector6T<Jet6> sj = Map::dtau(xj).transpose() * mu.cast<Jet6>();
      const double ep = relative(Map::dtau_inv_transpose_jacobian(x, mu), test::jet_jacobian<6, 6>(pj));
      const double es = relative(dtau_transpose_jacobian<Map>(x, mu), test::jet_jacobian<6, 6>(sj));
      EXPECT_LE(relative(Map::dtau_transpose_times(x, mu), Vector6(Map::dtau(x).transpose() * mu)),
                1e-14)
          << "dτᵀm, trial " << trial;
      EXPECT_LE(relative(Map::dtau_inv_times(x, mu), Vector6(Map::dtau_inv(x) * mu)), 1e-14)
          << "dτ⁻¹m, trial " << trial;
      EXPECT_LE(ep, 1e-12) << "P, trial " << trial;
      EXPECT_LE(es, 1e-12) << "S, trial " << trial;
      worst_p = std::max(worst_p, ep);
      worst_s = std::max(worst_s, es);
      // Driven pin: x_v = translation_inverse(x_ω, d).
      const Vector3 xw = x.head<3>(), dvec = rng.vector3(1.0);
      Vector3T<test::Jet<3>> wj;
      for (int i = 0; i < 3; ++i) wj[i] = test::Jet<3>(xw[i], i);
      const Vector3T<test::Jet<3>> vj = detail::translation_inverse<Map, test::Jet<3>>(wj, dvec);
      Matrix3 Jv;
      for (int i = 0; i < 3; ++i) Jv.row(i) = vj[i].v.transpose();
      const double epin = relative(detail::translation_inverse_jacobian<Map>(xw, dvec), Jv);
      EXPECT_LE(epin, 1e-12) << "pin, trial " << trial;
      worst_pin = std::max(worst_pin, epin);
    }
    std::cout << "[ primitives ] " << Map::kName << ": P " << worst_p << ", S " << worst_s
              << ", driven pin " << worst_pin << "\n";
  });
  for (double x = 0.5; x < 2.5; x += 0.01) {
    const test::Jet<1> s = detail::em::smooth_switch(test::Jet<1>(x, 0));
    EXPECT_NEAR(detail::em::smooth_switch_derivative(x), s.v[0], 1e-14) << "x = " << x;
  }
}

INSTANTIATE_TEST_SUITE_P(Maps, EnergyMomentumJacobian,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp), map_name);

}  // namespace
}  // namespace liebeam
