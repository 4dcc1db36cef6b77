#pragma once
// Configuration of module 4, 3D thread tracking (config/tracking.yml),
// loaded and checked at start-up. Every key is required; a bad value stops
// the command with a message that names the file, the key and the problem.
#include <string>

#include "suturebox/core/load_error.hpp"
#include "suturebox/tracking/thread_tracker.hpp"

namespace sb::app {

LoadResult<track::TrackingParams> load_tracking_params(const std::string& path);

} // namespace sb::app
