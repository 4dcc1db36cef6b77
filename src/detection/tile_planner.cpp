// Tile geometry of the tiled network detector; see tile_planner.hpp.
#include "suturebox/detection/tile_planner.hpp"

#include <algorithm>
#include <cmath>

namespace sb::detect {

namespace {

/// Origins along one axis of the full grid: step `side`, the last moved back
/// to end on the border.
std::vector<int> grid_axis(int extent, int tile, int side) {
    std::vector<int> v;
    for (int x = 0;; x += side) {
        x = std::min(x, extent - tile);
        v.push_back(x);
        if (x + tile >= extent) break;
    }
    return v;
}

/// Liang-Barsky clip of a + t (b - a), t in [0, 1], to [0, w] x [0, h].
bool clip_segment(double ax, double ay, double bx, double by, double w, double h, double& t0, double& t1) noexcept {
    t0 = 0.0;
    t1 = 1.0;
    const double dx = bx - ax, dy = by - ay;
    const double p[4] = {-dx, dx, -dy, dy};
    const double q[4] = {ax, w - ax, ay, h - ay};
    for (int i = 0; i < 4; ++i) {
        if (p[i] == 0.0) {
            if (q[i] < 0.0) return false;
            continue;
        }
        const double r = q[i] / p[i];
        if (p[i] < 0.0) t0 = std::max(t0, r);
        else t1 = std::min(t1, r);
        if (t0 > t1) return false;
    }
    return true;
}

} // namespace

Result<TilePlanner> TilePlanner::create(const TileGeometry& g, int along_budget) {
    if (g.margin < 0) return fail(Errc::invalid_argument, "TilePlanner: the margin must be >= 0");
    if (g.tile - 2 * g.margin < 3) return fail(Errc::invalid_argument, "TilePlanner: the tile must exceed 2 * margin + 2");
    if (g.image_width < g.tile || g.image_height < g.tile)
        return fail(Errc::invalid_argument, "TilePlanner: the image is smaller than one tile");
    if (along_budget < 1) return fail(Errc::invalid_argument, "TilePlanner: the along-polyline budget must be >= 1 tile");
    TilePlanner p;
    p.g_ = g;
    const std::vector<int> xs = grid_axis(g.image_width, g.tile, p.inner_side());
    const std::vector<int> ys = grid_axis(g.image_height, g.tile, p.inner_side());
    p.grid_.reserve(xs.size() * ys.size());
    for (int y : ys)
        for (int x : xs) p.grid_.push_back(TileOrigin{x, y});
    p.along_.assign(static_cast<std::size_t>(along_budget), TileOrigin{});
    p.along_dir_.assign(2 * static_cast<std::size_t>(along_budget), 0.0f);
    return p;
}

PixelRect TilePlanner::inner_region(const TileOrigin& o) const noexcept {
    const int t = g_.tile, m = g_.margin;
    return PixelRect{o.x == 0 ? 0 : o.x + m, o.y == 0 ? 0 : o.y + m,
                     o.x + t >= g_.image_width ? g_.image_width : o.x + t - m,
                     o.y + t >= g_.image_height ? g_.image_height : o.y + t - m};
}

TileOrigin TilePlanner::tile_at(double cx, double cy) const noexcept {
    // Centres come from clipped polylines (finite, within the image), but
    // keep the conversion defined for anything.
    const auto origin = [&](double c, int extent) {
        const double f = std::floor(std::clamp(c, -1.0, static_cast<double>(extent) + 1.0));
        return std::clamp(static_cast<int>(f) - g_.tile / 2, 0, extent - g_.tile);
    };
    return TileOrigin{origin(cx, g_.image_width), origin(cy, g_.image_height)};
}

void TilePlanner::push_polyline_tile(double cx, double cy, double dx, double dy) noexcept {
    ++report_.tiles_needed;
    if (placed_ >= along_budget()) return;
    along_[static_cast<std::size_t>(placed_)] = tile_at(cx, cy);
    along_dir_[2 * static_cast<std::size_t>(placed_)] = static_cast<float>(dx);
    along_dir_[2 * static_cast<std::size_t>(placed_) + 1] = static_cast<float>(dy);
    ++placed_;
}

const std::vector<TileOrigin>& TilePlanner::plan_along(const float* xy, int count) noexcept {
    report_ = AlongPlanReport{};
    placed_ = 0;
    const double step = along_step();
    const double w = g_.image_width, h = g_.image_height;
    // Arc length (inside the image) at which the last placed tile's coverage
    // ends; what lies beyond it when the budget runs out is "uncovered".
    double covered_until = 0.0;
    bool in_run = false;   // walking a stretch of polyline inside the image
    double since = 0.0;    // arc length since the last centre of this run
    double ex = 0.0, ey = 0.0, edx = 1.0, edy = 0.0; // run's current end and direction
    const auto centre = [&](double cx, double cy, double dx, double dy) {
        const int before = placed_;
        push_polyline_tile(cx, cy, dx, dy);
        if (placed_ > before) covered_until = report_.length_px + step / 2.0;
    };
    const auto end_run = [&] {
        // The run's tail beyond half a step from its last centre needs a tile of its own.
        if (in_run && since > step / 2.0) centre(ex, ey, edx, edy);
        in_run = false;
    };
    const auto finite = [&](int i) { return std::isfinite(xy[2 * i]) && std::isfinite(xy[2 * i + 1]); };

    if (xy != nullptr && count == 1 && finite(0) && xy[0] >= 0 && xy[0] <= w && xy[1] >= 0 && xy[1] <= h)
        centre(xy[0], xy[1], 1.0, 0.0);
    for (int i = 0; xy != nullptr && i + 1 < count; ++i) {
        if (!finite(i) || !finite(i + 1)) {
            end_run();
            continue;
        }
        const double ax = xy[2 * i], ay = xy[2 * i + 1], bx = xy[2 * i + 2], by = xy[2 * i + 3];
        double t0 = 0.0, t1 = 0.0;
        if (!clip_segment(ax, ay, bx, by, w, h, t0, t1)) {
            end_run();
            continue;
        }
        const double sx = ax + t0 * (bx - ax), sy = ay + t0 * (by - ay);
        const double fx = ax + t1 * (bx - ax), fy = ay + t1 * (by - ay);
        const double len = std::hypot(fx - sx, fy - sy);
        const double dx = len > 0.0 ? (fx - sx) / len : edx, dy = len > 0.0 ? (fy - sy) / len : edy;
        if (t0 > 0.0 || !in_run) {
            end_run();
            in_run = true;
            since = 0.0;
            centre(sx, sy, dx, dy);
        }
        // Centres every `step` of arc length, continuing the run's spacing.
        double at = step - since;
        for (; at <= len; at += step) {
            const double cl = report_.length_px + at;
            const int before = placed_;
            push_polyline_tile(sx + at * dx, sy + at * dy, dx, dy);
            if (placed_ > before) covered_until = cl + step / 2.0;
        }
        since = len - (at - step);
        report_.length_px += len;
        ex = fx, ey = fy, edx = dx, edy = dy;
        if (t1 < 1.0) end_run();
    }
    end_run();
    report_.tiles_on_polyline = placed_;
    report_.uncovered_length_px =
        report_.budget_exhausted() ? std::max(0.0, report_.length_px - covered_until) : 0.0;

    // Spare tiles: widen the band beside each polyline tile, then repeat.
    const int on_line = placed_;
    const double side = inner_side();
    for (int k = 0; k < on_line && placed_ < along_budget(); ++k) {
        const TileOrigin& o = along_[static_cast<std::size_t>(k)];
        const double cx = o.x + g_.tile / 2, cy = o.y + g_.tile / 2;
        const double nx = -along_dir_[2 * static_cast<std::size_t>(k) + 1];
        const double ny = along_dir_[2 * static_cast<std::size_t>(k)];
        for (int s = -1; s <= 1 && placed_ < along_budget(); s += 2)
            along_[static_cast<std::size_t>(placed_++)] = tile_at(cx + s * side * nx, cy + s * side * ny);
    }
    for (int j = 0; placed_ < along_budget(); ++j) {
        along_[static_cast<std::size_t>(placed_++)] =
            on_line > 0 ? along_[static_cast<std::size_t>(j % on_line)] : grid_[static_cast<std::size_t>(j) % grid_.size()];
    }
    return along_;
}

} // namespace sb::detect
