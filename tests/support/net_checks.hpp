#pragma once
// Checks of a converted net shared by the generated-net and real-net tests.

#include "bridge/sumo/sumo_net.hpp"

namespace intentloop::test {

/// Every count and every lane's successor and opposite lanes match an independent
/// reading of the file (xml.etree counts, sumolib topology).
void expect_matches_independent_reading(const SumoNet& net);

/// Node spacing is bounded, and headings agree with the chord between nodes and
/// turn no faster than the lane's own shape does.
void expect_well_resampled(const LaneGraph& graph);

}  // namespace intentloop::test
