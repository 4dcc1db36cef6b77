#pragma once
// Length units are data: a sequence says whether its 3D quantities are in
// m, cm or mm, and code converts through these factors instead of assuming.
#include <optional>
#include <string_view>

namespace sb {

enum class LengthUnit { m, cm, mm };

/// Metres per one unit.
constexpr double metres_per(LengthUnit u) noexcept {
    switch (u) {
        case LengthUnit::m: return 1.0;
        case LengthUnit::cm: return 0.01;
        case LengthUnit::mm: return 0.001;
    }
    return 1.0;
}

/// Factor that converts a length in `from` to a length in `to`.
constexpr double length_scale(LengthUnit from, LengthUnit to) noexcept {
    return metres_per(from) / metres_per(to);
}

constexpr std::string_view to_string(LengthUnit u) noexcept {
    switch (u) {
        case LengthUnit::m: return "m";
        case LengthUnit::cm: return "cm";
        case LengthUnit::mm: return "mm";
    }
    return "?";
}

/// Parses "m", "cm" or "mm"; anything else is nullopt.
constexpr std::optional<LengthUnit> parse_length_unit(std::string_view s) noexcept {
    if (s == "m") return LengthUnit::m;
    if (s == "cm") return LengthUnit::cm;
    if (s == "mm") return LengthUnit::mm;
    return std::nullopt;
}

} // namespace sb
