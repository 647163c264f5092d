// What a controller step did with its sample.
#pragma once

namespace tmrac {

//! What a step did with its sample.
enum class StepStatus {
  ok = 0,             //!< u computed, internal state advanced
  invalid_input = 1,  //!< non-finite or mis-sized x or r: last good u returned, state untouched
  invalid_output = 2,  //!< the computed u was not finite: last good u returned, state untouched
  //! Hedging only: u computed (limited to u_max) and state advanced, but the command
  //! exceeded the limit by more than control_lost_factor * u_max (tube_adaptation.hpp): the
  //! plant is past what the limited actuator can hold; the hedge is bounded from here on.
  control_lost = 3
};

}  // namespace tmrac
