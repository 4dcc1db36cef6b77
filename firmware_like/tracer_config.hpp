#pragma once
// Configuration of module 2, the 2D thread tracer (config/tracer.yml),
// loaded and checked at start-up. Every key is required; a bad value stops
// the command with a message that names the file, the key and the problem.
#include <string>

#include "suturebox/core/load_error.hpp"
#include "suturebox/tracing/thread_tracer.hpp"

namespace sb::app {

LoadResult<trace::TracerParams> load_tracer_params(const std::string& path);

} // namespace sb::app
