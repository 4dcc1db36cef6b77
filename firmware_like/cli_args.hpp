#pragma once
// Minimal argument helpers for the subcommands: positional arguments and
// "--name value" options, with errors that say which option was wrong.
#include <cstdio>
#include <optional>
#include <string>

#include "commands.hpp"

namespace sb::app {

/// True when `flag` is present (and removes it).
inline bool take_flag(Args& args, const std::string& flag) {
    for (auto it = args.begin(); it != args.end(); ++it) {
        if (*it == flag) {
            args.erase(it);
            return true;
        }
    }
    return false;
}

/// The value after `--name` (and removes both); nullopt when absent. Sets
/// `error` when the option is present without a value.
inline std::optional<std::string> take_option(Args& args, const std::string& name, bool& error) {
    for (auto it = args.begin(); it != args.end(); ++it) {
        if (*it != name) continue;
        if (it + 1 == args.end()) {
            std::fprintf(stderr, "option %s needs a value\n", name.c_str());
            error = true;
            return std::nullopt;
        }
        std::string value = *(it + 1);
        args.erase(it, it + 2);
        return value;
    }
    return std::nullopt;
}

/// Parses a whole decimal integer; nullopt for anything else.
inline std::optional<long long> parse_integer(const std::string& s) {
    if (s.empty()) return std::nullopt;
    std::size_t used = 0;
    try {
        const long long v = std::stoll(s, &used);
        if (used != s.size()) return std::nullopt;
        return v;
    } catch (...) {
        return std::nullopt;
    }
}

} // namespace sb::app
