#pragma once
// A fixture for the Layout.AnUpwardIncludeFailsTheCheck test: predictor/ may
// not include sim/, so cmake/CheckLayers.cmake must fail on this tree.
#include "sim/scenario/scenario.hpp"
