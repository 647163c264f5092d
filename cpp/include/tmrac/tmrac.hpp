// Umbrella header.
#pragma once

#include "tmrac/adaptive_law.hpp"
#include "tmrac/controller_state.hpp"
#include "tmrac/discretization.hpp"
#include "tmrac/errors.hpp"
#include "tmrac/lyapunov.hpp"
#include "tmrac/output_feedback.hpp"
#include "tmrac/parallel.hpp"
#include "tmrac/plant.hpp"
#include "tmrac/projection.hpp"
#include "tmrac/reference_model.hpp"
#include "tmrac/simulate.hpp"
#include "tmrac/state_feedback.hpp"
#include "tmrac/step_status.hpp"
#include "tmrac/transfer_function.hpp"
#include "tmrac/tube.hpp"
#include "tmrac/tube_adaptation.hpp"
