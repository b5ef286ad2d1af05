#pragma once
/// @file reports.hpp
/// The JSON reports of liebeam's computations, exactly as the command-line
/// tool writes them, so that a program linking liebeam writes the same files:
/// static.json (solve_static), modes.json (compute_modes), synth.json
/// (ModalSynthesizer) and the "audio" object of a sounding run's
/// summary.json. All go through JsonWriter (json.hpp): numbers with 17
/// significant digits, NaN and ±inf as null, strings escaped.
///
/// static.json:
/// <pre>
/// { "converged": bool, "message": "...", "map", "elements", "nodes_count", "length", "supports": {"start", "end"},
///   "load_steps": converged increments used, "load_steps_nominal",
///   "load_factors": [...], "iterations_per_step": [...], "residual_per_step": [...],
///   "rejected_steps", "tolerance", "max_iterations", "max_bisections",
///   "max_residual", "failed_step": null | {"load_factor", "iterations", "residual"},
///   "stability": "stable" | "unstable" | "not checked: <why>", "stiffness_ratio",
///   "wall_seconds",
///   "tip": {"node", "s", "position": [3], "rotation_vector": [3]},
///   "reactions": {"start": null | {"moment": [3], "force": [3]}, "end": ...},
///   "nodes": [{"s", "position": [3], "rotation_vector": [3]}, ...],
///   "stresses": [{"element", "moment": [3], "force": [3]}, ...] }
/// </pre>
/// s is the reference arc length of the node; the tip is the free end of a
/// cantilever (the last node otherwise); rotation vectors are so3_log(R)
/// (angle ≤ π), spatial frame; reactions are spatial (moment about the
/// node's centre); stresses λ_e are body-frame (force[0] is the tension).
/// When not converged, the poses are those of the last converged increment
/// and "converged": false, "message" say so.
///
/// modes.json:
/// <pre>
/// { "map", "elements", "dofs", "rigid_modes", "seconds",
///   "string": {"length", "reference_length", "stretch", "tension"}   (strings only),
///   "frequencies_hz": [...], "kinds": [...], "planes": ["e2" | "e3" | null, ...], "n": [...],
///   "closed_form_hz": [...]   (strings only: StringClosedForms of eq. 21),
///   "energy_shares": [{"torsion", "axial", "e2", "e3"}, ...] }
/// </pre>
///
/// synth.json:
/// <pre>
/// { "sample_rate", "oversampling", "duration", "samples", "channels", "quantity", "unit",
///   "pickups": [...], "file", "format", "peak", "scale", "normalize", "excitation", "losses",
///   "modes": {"count", "available", "lowest_hz", "highest_hz", "max_frequency_error", "elements", "map"},
///   "internal_steps", "setup_seconds", "wall_seconds", "real_time_factor",
///   "contact": null | {"ended", "duration", "max_force", "max_compression", "impulse",
///                      "release_velocity", "contacts"} }
/// </pre>
///
/// The "audio" object of summary.json (write_audio_report):
/// <pre>
/// { "file", "sample_rate", "oversampling", "samples", "planned_samples", "channels",
///   "quantity", "format", "pickups": [...], "peak", "scale" (null: the WAV could not be scaled),
///   "real_time_factor", "excitation", "excitation_node", "losses": {"b1", "b2"},
///   "hammer": {"contact_duration", "max_force", "impulse", "velocity_final"}   (strike only),
///   "pluck": {"amplitude", "static_force"}   (pluck release only) }
/// </pre>

#include <optional>
#include <string>

#include "liebeam/audio.hpp"
#include "liebeam/beam_model.hpp"
#include "liebeam/excitation.hpp"
#include "liebeam/json.hpp"
#include "liebeam/modes.hpp"
#include "liebeam/statics.hpp"
#include "liebeam/synthesis.hpp"

namespace liebeam {

/// static.json of solve_static(model, options, …) = result, which took `wall_seconds`.
std::string static_json(const BeamModel& model, const StaticOptions& options,
                        const StaticResult& result, double wall_seconds);

/// modes.json of compute_modes(model, map, …) = result; `string` (a
/// prestressed string, eq. 19) adds its data and the closed forms.
std::string modes_json(const BeamModel& model, RetractionKind map, const ModesResult& result,
                       const StringSetup* string = nullptr);

/// synth.json of a modal synthesis: `basis` (of a model with `elements`
/// elements and strain map `map`) run with `excitation`, `losses` and
/// `audio` gave `result`; the WAV was written with `scale` (wav_scale).
std::string synth_json(const ModalBasis& basis, const SynthesisResult& result,
                       const Excitation& excitation, const Losses& losses,
                       const AudioOptions& audio, int elements, RetractionKind map, double scale);

/// The "audio" object of summary.json: `string` run for `wall_seconds` of
/// wall time with `driver` and `recorder` (as configured by `audio`); `scale`
/// is the WAV's (wav_scale), none when it could not be computed. Writes one
/// JSON value (a block object) into `w`, e.g. from a SummaryJsonWriter section.
void write_audio_report(JsonWriter& w, const NonlinearString& string, const AudioOptions& audio,
                        const StringDriver& driver, const AudioRecorder& recorder,
                        std::optional<double> scale, double wall_seconds);

}  // namespace liebeam
