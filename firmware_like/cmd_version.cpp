#include <cstdio>

#include "commands.hpp"

#ifndef SUTUREBOX_VERSION
#define SUTUREBOX_VERSION "unknown"
#endif

namespace sb::app {

int run_version(const Args&) {
    std::printf("suturebox %s\n", SUTUREBOX_VERSION);
    return kExitOk;
}

} // namespace sb::app
