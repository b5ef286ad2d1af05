// "No allocation inside a step": a replaced global operator new counts heap
// allocations while the explicit scheme steps (both maps, loads, supports,
// damping, driven ends, and the energy/momentum diagnostic that observers
// call every step).

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <string>
#include <tuple>

#include "liebeam/config.hpp"
#include "liebeam/integrator.hpp"
#include "liebeam/synthesis.hpp"
#include "testing/beams.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// Replacing the global allocation functions is the point here; GCC's
// heuristic takes the malloc/free pair inside them for a mismatch.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) { return operator new(n); }
// The nothrow forms too (std::stable_sort's buffer): otherwise a sanitizer's
// own nothrow new would pair with the free() below (alloc-dealloc mismatch).
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n ? n : 1);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
#pragma GCC diagnostic pop

namespace liebeam {
namespace {

/// A random curved beam with a pinned and a clamped end, gravity and a
/// tabulated point force, damping of both kinds, a driven pin and a driven
/// clamp: every branch a step can take.
testing::RandomBeam held_loaded_damped_driven_beam() {
  auto beam = testing::random_curved_beam(9, 12);
  beam.model.start = Support::kPinned;
  beam.model.end = Support::kClamped;
  beam.model.loads.push_back(Load{Load::Kind::kGravity, 0, Vector3(0, 0, -1), TimeProfile::constant()});
  beam.model.loads.push_back(
      Load{Load::Kind::kForce, 5, Vector3(1, 0, 0), TimeProfile::table({0, 0.05, 0.1}, {0, 1, 0})});
  beam.model.damping.kelvin_voigt.setConstant(1e-4);
  beam.model.damping.mass_proportional = 0.1;
  EndMotion pin, clamp;
  pin.displacement = Vector3(0, 0.1, 0);
  pin.displacement_profile = TimeProfile::table({0, 0.1, 0.2}, {0, 1, 0});
  clamp.rotation = Vector3(0, 0, 0.2);
  clamp.rotation_profile = TimeProfile::ramp(0, 0.2);
  beam.model.start_motion = pin;
  beam.model.end_motion = clamp;
  return beam;
}

class NoAllocation : public ::testing::TestWithParam<RetractionKind> {};

TEST_P(NoAllocation, StepAndDiagnosticsDoNotTouchTheHeap) {
  auto beam = held_loaded_damped_driven_beam();
  IntegratorOptions o;
  o.map = GetParam();
  o.dt = 1e-3;
  auto integrator = make_integrator(beam.model, beam.initial, o);
  integrator->step();  // warm-up
  const long before = g_allocations.load();
  double sink = 0;
  for (int k = 0; k < 200; ++k) {
    integrator->step();
    sink += integrator->diagnostics().total();
  }
  EXPECT_EQ(g_allocations.load() - before, 0);
  EXPECT_TRUE(std::isfinite(sink));
  // The counter works: a vector allocates.
  const long probe = g_allocations.load();
  std::vector<double> v(10);
  EXPECT_GT(g_allocations.load(), probe);
}

INSTANTIATE_TEST_SUITE_P(BothMaps, NoAllocation,
                         ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp),
                         [](const auto& info) { return std::string(to_string(info.param)); });

// The coupled schemes on the native Newton (assembly, block LU, line search,
// simplified Newton, subdivision's save/restore of the state): no heap in a
// step either, with supports, loads, both kinds of damping and driven ends.
// (A rejected attempt that is then subdivided writes its failure message:
// that exceptional path may allocate.)
class NoAllocationCoupled
    : public ::testing::TestWithParam<std::tuple<Scheme, RetractionKind>> {};

TEST_P(NoAllocationCoupled, NativeNewtonStepDoesNotTouchTheHeap) {
  const auto [scheme, map] = GetParam();
  for (bool reuse : {true, false}) {
    SCOPED_TRACE(reuse ? "reuse_jacobian" : "fresh Jacobians");
    auto beam = held_loaded_damped_driven_beam();
    IntegratorOptions o;
    o.scheme = scheme;
    o.map = map;
    o.dt = 1e-3;
    o.reuse_jacobian = reuse;
    auto integrator = make_integrator(beam.model, beam.initial, o);
    integrator->step();  // warm-up
    const long before = g_allocations.load();
    double sink = 0;
    for (int k = 0; k < 100; ++k) {
      const StepStatus& s = integrator->step();
      EXPECT_TRUE(s.converged);
      sink += integrator->diagnostics().total();
    }
    EXPECT_EQ(g_allocations.load() - before, 0);
    EXPECT_TRUE(std::isfinite(sink));
  }
}

INSTANTIATE_TEST_SUITE_P(
    CoupledSchemes, NoAllocationCoupled,
    ::testing::Combine(::testing::Values(Scheme::kImplicit, Scheme::kEnergyMomentum),
                       ::testing::Values(RetractionKind::kCayley, RetractionKind::kExp)),
    [](const auto& info) {
      return std::string(std::get<0>(info.param) == Scheme::kImplicit ? "Implicit"
                                                                       : "EnergyMomentum") +
             "_" + to_string(std::get<1>(info.param));
    });

// Modal synthesis: the per-sample loop (step + outputs) through the contact
// of a strike and a raised-cosine pulse, no heap; order 1 and order 2 (with
// the axial force's quadratic output term).
TEST(NoAllocationSynthesis, StepAndOutputsDoNotTouchTheHeap) {
  const std::pair<const char*, const char*> orders[] = {
      {"synth.order=1", "audio.quantity=\"bridge-force\""},
      {"synth.order=2", "audio.quantity=\"axial-bridge-force\""}};
  for (const char* excitation :
       {"{type=\"strike\", position=0.12}",
        "{type=\"pluck\", pluck=\"pulse\", position=0.3, pulse_duration=1e-3}"}) {
    for (const auto& [order, quantity] : orders) {
      const SimulationConfig cfg = parse_config(
          example_config("piano-c4"), "<piano-c4>",
          {std::string("excitation=") + excitation, "audio.oversampling=2", order, quantity},
          ConfigUse::kSynth);
      ModalSynthesizer synth(modal_basis(cfg), *cfg.excitation, *cfg.audio);
      synth.step();  // warm-up
      const long before = g_allocations.load();
      double sink = 0;
      for (int k = 0; k < 400; ++k) {  // 4.5 ms: the whole contact / pulse
        synth.step();
        sink += synth.output(0) + synth.force();
      }
      EXPECT_EQ(g_allocations.load() - before, 0) << excitation << " " << order;
      EXPECT_TRUE(std::isfinite(sink));
      EXPECT_NE(sink, 0);
    }
  }
}

}  // namespace
}  // namespace liebeam
