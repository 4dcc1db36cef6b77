#pragma once
// Where the tiled detector looks: the geometry of square T x T network tiles
// on an image, without OpenCV (so it is unit-tested on its own).
//
// A tile's *inner region* is the part of its output the detector keeps: the
// tile minus `margin` pixels at each edge (where the network saw padding, not
// image), except on an edge that lies on the image border, where the inner
// region runs to the border (there is no better tile for those pixels).
// Tiles are always placed fully inside the image (the image must be at least
// one tile in each direction).
//
// Two plans:
//  - the full grid: tiles whose inner regions cover every pixel; origins step
//    by T - 2*margin, so inner regions abut, and the last row/column is
//    moved back to end on the image border (it overlaps its neighbour).
//  - along a polyline (tracking mode): exactly `budget` tiles. Tile centres
//    are put on the polyline (clipped to the image) every `step` pixels of
//    arc length, step = T - 2*margin - 2 (two pixels under the inner region's
//    side, for whole-pixel placement), starting at the polyline's first
//    point (the needle end) and ending at its last, so every polyline point
//    lies in some tile's inner region. A polyline that leaves the image and
//    comes back starts a new run of centres where it re-enters. When the
//    polyline needs more tiles than the budget, the part nearest its start
//    is covered and the rest reported (AlongPlanReport). Spare tiles widen
//    the band: each polyline tile, in order from the start, gets a neighbour
//    offset by T - 2*margin perpendicular to the local direction (one side,
//    then the other, before the next tile); tiles still spare repeat the plan's first tiles (or,
//    when no part of the polyline is in the image, the grid's first tiles),
//    so the cost is the budget's whatever the polyline.
//
// Plans are computed into storage allocated by create(): planning does not
// allocate.
#include <cstdint>
#include <vector>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"

namespace sb::detect {

struct TileGeometry {
    int image_width = 0;
    int image_height = 0;
    int tile = 0;   ///< T: side of a square tile in pixels
    int margin = 0; ///< pixels discarded at each tile edge (not at the image border)
};

/// Top-left corner of a T x T tile (fully inside the image).
struct TileOrigin {
    int x = 0;
    int y = 0;
};

using PixelRect = ::sb::PixelRect; ///< core/image.hpp

/// How well the last along-polyline plan covered the polyline.
struct AlongPlanReport {
    int tiles_needed = 0;            ///< tiles the in-image polyline needs (may exceed the budget)
    int tiles_on_polyline = 0;       ///< of the budget, tiles centred on the polyline
    double length_px = 0.0;          ///< arc length of the polyline inside the image
    double uncovered_length_px = 0.0; ///< of that, the arc length (at the far end) no tile covers
    bool budget_exhausted() const noexcept { return tiles_needed > tiles_on_polyline; }
};

class TilePlanner {
public:
    /// Checks the geometry (tile > 2*margin + 2, margin >= 0, image at least
    /// one tile each way) and allocates the grid and a plan of `along_budget`
    /// tiles (>= 1).
    static Result<TilePlanner> create(const TileGeometry& geometry, int along_budget);

    const TileGeometry& geometry() const noexcept { return g_; }
    /// Side of the inner region of a tile away from the image border.
    int inner_side() const noexcept { return g_.tile - 2 * g_.margin; }
    /// Arc length between tile centres along a polyline.
    int along_step() const noexcept { return inner_side() - 2; }
    int along_budget() const noexcept { return static_cast<int>(along_.size()); }

    /// The full grid (row by row, top to bottom), computed by create().
    const std::vector<TileOrigin>& grid() const noexcept { return grid_; }

    /// Plans exactly along_budget() tiles along `xy` (x0, y0, x1, y1, ...;
    /// `count` points; non-finite points break the polyline) and returns
    /// them; valid until the next call.
    const std::vector<TileOrigin>& plan_along(const float* xy, int count) noexcept;
    const AlongPlanReport& along_report() const noexcept { return report_; }

    /// The part of the tile at `o` whose output is kept.
    PixelRect inner_region(const TileOrigin& o) const noexcept;
    /// The tile centred (to the pixel) on (cx, cy), moved inside the image.
    TileOrigin tile_at(double cx, double cy) const noexcept;

private:
    TilePlanner() = default;
    void place_run(double ax, double ay, double bx, double by, double& carry, bool new_run) noexcept;
    void push_polyline_tile(double cx, double cy, double dx, double dy) noexcept;

    TileGeometry g_;
    std::vector<TileOrigin> grid_;
    std::vector<TileOrigin> along_;
    std::vector<float> along_dir_; ///< unit direction (dx, dy) of the polyline at each polyline tile
    int placed_ = 0;
    AlongPlanReport report_;
};

} // namespace sb::detect
