#include <cstdio>

#include "commands.hpp"

#ifndef SUTUREBOX_VERSION
#define SUTUREBOX_VERSION "unknown"
#endif

namespace sb::app {

int run_version(const Args& args) {
    if (!args.empty()) {
        std::printf("usage: suturebox version\n  Prints the version of this build.\n");
        return args.size() == 1 && args[0] == "--help" ? kExitOk : kExitBadInput;
    }
    std::printf("suturebox %s\n", SUTUREBOX_VERSION);
    return kExitOk;
}

} // namespace sb::app
