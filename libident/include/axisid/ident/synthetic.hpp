/// @file
/// Synthetic identification logs made from a model: the paper's protocols (current-loop steps
/// logged fast, Fig. 10; closed-loop velocity steps in both directions, Fig. 8), PRBS and chirp
/// runs, with encoder quantisation and seeded current noise. What a real axis log looks like:
/// `w` and `q` are what the encoder measures, `i` carries noise.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

#include "axisid/axis/model_file.hpp"
#include "axisid/ident/dataset.hpp"

namespace axisid::ident {

using ::axisid::to_string;

enum class Excitation {
  current_steps,   ///< open loop, steps of u (the current-loop protocol), fast sampling
  velocity_steps,  ///< closed loop, w_ref (or q_ref ramps) steps +A, 0, -A, 0, ...
  prbs,            ///< closed loop if the model has a controller (else open loop), PRBS reference
  chirp,           ///< closed loop if the model has a controller (else open loop), swept sine
};
inline constexpr EnumNames<Excitation, 4> kExcitationNames{
    "excitation",
    {{{Excitation::current_steps, "current_steps"},
      {Excitation::velocity_steps, "velocity_steps"},
      {Excitation::prbs, "prbs"},
      {Excitation::chirp, "chirp"}}}};
static_assert(kExcitationNames.well_formed());
constexpr const auto& enum_names(Excitation) noexcept { return kExcitationNames; }

struct GenerateOptions {
  Excitation kind = Excitation::velocity_steps;
  double duration = 8.0;  ///< s, > 0
  /// Sample rate in Hz; 0 = default (10 kHz for current_steps, else 1/Ts of the controller).
  double rate_hz = 0.0;
  /// Amplitude of the reference (w units for velocity references, q units for position ones,
  /// u units for open-loop commands); 0 = a default suited to the model (documented in
  /// docs/datasets.md).
  double amplitude = 0.0;
  double step_period = 0.0;               ///< s, length of each step or PRBS hold; 0 = default
  double chirp_f0 = 0.2, chirp_f1 = 5.0;  ///< Hz
  double noise_i = 0.0;  ///< standard deviation of the current noise (i units), >= 0
  double noise_w = 0.0;  ///< standard deviation added to the logged velocity, >= 0
  std::uint64_t seed = 1;
  axis::SimulationOptions simulation{};
  std::string check() const;
};

/// Simulates the protocol and returns the log (channels t, [w_ref|q_ref], u, i, w, q, with the
/// units of the model file and metadata recording the generator settings).
/// @throws std::invalid_argument on bad options (e.g. a closed-loop protocol without controller).
Experiment generate_log(const axis::ModelFile& model, const GenerateOptions& options);

}  // namespace axisid::ident
