/// @file reports.cpp
/// static.json, modes.json, synth.json and the audio report (reports.hpp).

#include "liebeam/reports.hpp"

#include <numbers>

namespace liebeam {
namespace {

using Layout = JsonWriter::Layout;

void write_wrench(JsonWriter& w, const Vector6& wrench) {
  w.begin_object(Layout::kInline);
  w.member("moment", Vector3(angular(wrench)));
  w.member("force", Vector3(linear(wrench)));
  w.end_object();
}

}  // namespace

std::string static_json(const BeamModel& model, const StaticOptions& options,
                        const StaticResult& result, double wall_seconds) {
  const int N = model.elements();
  std::vector<double> s(N + 1, 0.0);
  for (int e = 0; e < N; ++e) s[e + 1] = s[e] + model.reference.element_lengths[e];
  const bool cantilever = (model.start == Support::kFree) != (model.end == Support::kFree);
  const int tip = cantilever && model.start == Support::kFree ? 0 : N;

  JsonWriter w;
  w.begin_object();
  w.member("converged", result.converged);
  w.member("message", result.message);
  w.member("map", to_string(options.map));
  w.member("elements", N);
  w.member("nodes_count", N + 1);
  w.member("length", s[N]);
  w.key("supports").begin_object(Layout::kInline);
  w.member("start", to_string(model.start)).member("end", to_string(model.end));
  w.end_object();
  w.member("load_steps", result.load_factors.size());
  w.member("load_steps_nominal", options.load_steps);
  w.key("load_factors").array(result.load_factors);
  w.key("iterations_per_step").array(result.iterations_per_step);
  w.key("residual_per_step").array(result.residual_per_step);
  w.member("rejected_steps", result.rejected_steps);
  w.member("tolerance", options.tolerance);
  w.member("max_iterations", options.max_iterations);
  w.member("max_bisections", options.max_bisections);
  w.member("max_residual", result.max_residual);
  w.key("failed_step");
  if (!result.converged && result.failed_iterations > 0) {
    w.begin_object(Layout::kInline);
    w.member("load_factor", result.failed_load_factor);
    w.member("iterations", result.failed_iterations);
    w.member("residual", result.failed_residual);
    w.end_object();
  } else {
    w.null();
  }
  w.member("stability", result.stability);
  w.member("stiffness_ratio", result.stiffness_ratio);
  w.member("wall_seconds", wall_seconds);
  const std::vector<Se3>& g = result.poses;
  const auto node = [&](int a) {
    w.member("s", s[a]);
    w.member("position", g[a].r);
    w.member("rotation_vector", Vector3(so3_log<double>(g[a].R)));
  };
  w.key("tip");
  if (static_cast<int>(g.size()) == N + 1) {
    w.begin_object(Layout::kInline).member("node", tip);
    node(tip);
    w.end_object();
  } else {
    w.null();
  }
  w.key("reactions").begin_object(Layout::kInline);
  for (const auto& [name, support, wrench] :
       {std::tuple{"start", model.start, result.reaction_start},
        std::tuple{"end", model.end, result.reaction_end}}) {
    w.key(name);
    if (support == Support::kFree || result.stresses.empty()) w.null(); else write_wrench(w, wrench);
  }
  w.end_object();
  w.key("nodes").begin_array(Layout::kBlock);
  for (std::size_t a = 0; a < g.size(); ++a) {
    w.begin_object(Layout::kInline);
    node(static_cast<int>(a));
    w.end_object();
  }
  w.end_array();
  w.key("stresses").begin_array(Layout::kBlock);
  for (std::size_t e = 0; e < result.stresses.size(); ++e) {
    const Vector6& l = result.stresses[e];
    w.begin_object(Layout::kInline).member("element", e);
    w.member("moment", Vector3(angular(l)));
    w.member("force", Vector3(linear(l)));
    w.end_object();
  }
  w.end_array();
  w.end_object();
  return w.str();
}

std::string modes_json(const BeamModel& model, RetractionKind map, const ModesResult& result,
                       const StringSetup* string) {
  JsonWriter w;
  w.begin_object();
  w.member("map", to_string(map));
  w.member("elements", model.elements());
  w.member("dofs", result.dofs);
  w.member("rigid_modes", result.rigid_modes);
  w.member("seconds", result.seconds);
  if (string) {
    w.key("string").begin_object(Layout::kInline);
    w.member("length", string->length);
    w.member("reference_length", string->reference_length);
    w.member("stretch", string->stretch);
    w.member("tension", string->tension);
    w.end_object();
  }
  const auto list = [&](const char* key, auto&& value_of) {
    w.key(key).begin_array(Layout::kInline);
    for (const Mode& m : result.modes) value_of(m);
    w.end_array();
  };
  list("frequencies_hz", [&](const Mode& m) { w.value(m.frequency_hz); });
  list("kinds", [&](const Mode& m) { w.value(to_string(m.kind)); });
  list("planes", [&](const Mode& m) {
    if (m.plane == 0) w.null(); else w.value(m.plane == 2 ? "e2" : "e3");
  });
  list("n", [&](const Mode& m) { w.value(m.n); });
  if (string) {
    const StringClosedForms cf{model.properties, string->stretch, string->reference_length};
    list("closed_form_hz", [&](const Mode& m) {
      w.value(cf.frequency_hz(m.kind, m.n, m.plane == 0 ? 2 : m.plane));
    });
  }
  list("energy_shares", [&](const Mode& m) {
    w.begin_object(Layout::kInline);
    w.member("torsion", m.share_torsion).member("axial", m.share_axial);
    w.member("e2", m.share_plane2).member("e3", m.share_plane3);
    w.end_object();
  });
  w.end_object();
  return w.str();
}

std::string synth_json(const ModalBasis& basis, const SynthesisResult& r,
                       const Excitation& excitation, const Losses& losses,
                       const AudioOptions& audio, int elements, RetractionKind map, double scale) {
  using Quantity = AudioOptions::Quantity;
  const double two_pi = 2 * std::numbers::pi;
  JsonWriter w;
  w.begin_object();
  w.member("sample_rate", audio.sample_rate);
  w.member("oversampling", audio.oversampling);
  w.member("duration", audio.duration);
  w.member("samples", audio.samples());
  w.member("channels", r.channels.size());
  w.member("quantity", to_string(audio.quantity));
  w.member("unit", audio.quantity == Quantity::kDisplacement ? "m"
                   : audio.quantity == Quantity::kVelocity   ? "m/s"
                                                             : "N");
  w.key("pickups").array(audio.pickups);
  w.member("file", audio.file);
  w.member("format", to_string(audio.format));
  w.member("peak", peak_of(r.channels));
  w.member("scale", scale);
  w.member("normalize", audio.normalize);
  w.member("excitation", to_string(excitation.type));
  w.member("losses", to_string(losses.model));
  w.key("modes").begin_object(Layout::kInline);
  w.member("count", basis.size());
  w.member("available", basis.available);
  w.member("lowest_hz", basis.omega.empty() ? 0.0 : basis.omega.front() / two_pi);
  w.member("highest_hz", basis.omega.empty() ? 0.0 : basis.omega.back() / two_pi);
  w.member("max_frequency_error", basis.max_frequency_error());
  w.member("elements", elements);
  w.member("map", to_string(map));
  w.end_object();
  w.member("order", basis.order);
  w.key("second_order");
  if (basis.order == 2) {
    const SecondOrderModes& s = basis.second;
    int axial = 0, torsional = 0;
    for (ModeKind k : s.kind) (k == ModeKind::kAxial ? axial : torsional) += 1;
    w.begin_object(Layout::kInline);
    w.member("modes", s.size()).member("axial", axial).member("torsional", torsional);
    w.member("candidates", s.candidates).member("pairs", s.pairs);
    w.member("terms", s.source_terms());
    w.member("stiffness_terms", s.stiffness.size()).member("gyroscopic_terms", s.gyroscopic.size());
    w.member("inertial_terms", s.inertial.size());
    w.member("axial_bridge_rank", s.axial_bridge_hessian.rows());
    w.member("highest_hz", s.omega.empty() ? 0.0 : s.omega.back() / two_pi);
    w.member("setup_seconds", s.setup_seconds);
    w.end_object();
  } else {
    w.null();
  }
  w.member("internal_steps", r.internal_steps);
  w.member("setup_seconds", basis.setup_seconds);
  w.member("wall_seconds", r.wall_seconds);
  w.member("real_time_factor", r.real_time_factor);
  w.key("contact");
  if (excitation.type == Excitation::Type::kStrike) {
    const ContactReport& c = r.contact;
    w.begin_object(Layout::kInline);
    w.member("ended", c.ended).member("duration", c.duration).member("max_force", c.max_force);
    w.member("max_compression", c.max_compression).member("impulse", c.impulse);
    w.member("release_velocity", c.release_velocity).member("contacts", c.contacts);
    w.end_object();
  } else {
    w.null();
  }
  w.end_object();
  return w.str();
}

void write_audio_report(JsonWriter& w, const NonlinearString& string, const AudioOptions& audio,
                        const StringDriver& driver, const AudioRecorder& recorder,
                        std::optional<double> scale, double wall_seconds) {
  const auto& channels = recorder.channels();
  const long samples = channels.empty() ? 0 : static_cast<long>(channels[0].size());
  const double seconds = double(samples) / audio.sample_rate;
  w.begin_object();
  w.member("file", audio.file);
  w.member("sample_rate", audio.sample_rate);
  w.member("oversampling", audio.oversampling);
  w.member("samples", samples);
  w.member("planned_samples", audio.samples());
  w.member("channels", recorder.channel_count());
  w.member("quantity", to_string(audio.quantity));
  w.member("format", to_string(audio.format));
  w.key("pickups").array(audio.pickups);
  w.member("peak", peak_of(channels));
  w.key("scale");
  if (scale) w.value(*scale); else w.null();
  w.member("real_time_factor", wall_seconds > 0 ? seconds / wall_seconds : 0.0);
  w.member("excitation", to_string(string.excitation.type));
  w.member("excitation_node", string.excitation_node);
  w.key("losses").begin_object(Layout::kInline);
  w.member("b1", string.b1).member("b2", string.b2);
  w.end_object();
  if (string.excitation.type == Excitation::Type::kStrike) {
    w.key("hammer").begin_object(Layout::kInline);
    w.member("contact_duration", driver.contact_duration());
    w.member("max_force", driver.max_force());
    w.member("impulse", driver.impulse());
    w.member("velocity_final", driver.hammer_velocity());
    w.end_object();
  }
  if (string.force_load < 0) {
    w.key("pluck").begin_object(Layout::kInline);
    w.member("amplitude", string.pluck_amplitude).member("static_force", string.pluck_force);
    w.end_object();
  }
  w.end_object();
}

}  // namespace liebeam
