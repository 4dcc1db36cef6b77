#pragma once
// ThreadTracer: module 2, the analytic 2D thread tracer of the paper's
// Algorithm 1. A noisy per-pixel thread probability map in, one ordered
// path of sub-pixel points along the thread out:
//
//   1. mask = probability >= threshold; connected components (8-connected)
//      smaller than an area are removed;
//   2. while enough mask remains (and the segment cap allows): start at the
//      most confident remaining pixel, grow candidate paths both ways with a
//      local analytic tracer (a beam search over steps within an angular
//      fan, a step valid only if the mask supports it along its length, an
//      explored-cell set so a path does not double back but may cross itself
//      straight), keep the best by score (coverage of the mask minus the
//      mean squared change of direction), erase it from the mask;
//   3. merge the segments pairwise by lowest matching cost (gap between end
//      points, continuity of direction) until no admissible pair remains;
//      the longest chain is the thread, the rest are dropped as false
//      detections;
//   4. densify the chain and centre every point on the mask's ridge across
//      the path (probability-weighted), so the trace is sub-pixel.
//
// Pixel quantities of TracerParams are given at `reference_width_px` and are
// scaled by image width / reference width, so one configuration serves a
// 1280x720 stereo camera and a 640x480 endoscope. Where the thread is wider
// than a pixel or two, the tracer measures its apparent width from the mask
// and widens the erase corridor and the centring window to match.
//
// All buffers are allocated by create() for the largest image; trace() does
// not touch the heap. Every loop has a hard cap from TracerParams, and one
// overall budget of step probes bounds the whole trace (a cap that is hit is
// reported in TraceStats::caps_hit, never silent).
#include <cstdint>
#include <memory>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"

namespace sb::trace {

inline constexpr int kMaxStepLengths = 4;   ///< step lengths tried, smallest valid first
inline constexpr int kMaxBeamWidth = 8;     ///< candidate paths kept per depth
inline constexpr int kMaxSegments = 32;     ///< segments traced per image
inline constexpr int kMaxStepsPerHalf = 256; ///< steps of one half-segment
inline constexpr int kMaxTracePoints = 4096; ///< points of the ordered output trace

/// The defaults are those of firmware_like/config/tracer.yml (the rig reads
/// the file; these serve tests and benchmarks).
struct TracerParams {
    // -- Algorithm 1, lines 1-2 ------------------------------------------------
    int probability_threshold = 77;   ///< 8-bit probability (0.3 * 255) at or above which a pixel is mask
    double min_component_area_px = 6; ///< components smaller than this (at the reference width, scaled by area) go
    double min_remaining_px = 12;     ///< stop tracing when fewer mask pixels remain (thresh_s, scaled like the area)
    int max_mask_pixels = 20000;      ///< capacity of the mask pixel list; more is an error (a broken detection)

    // -- the local tracer --------------------------------------------------------
    double reference_width_px = 1032.0; ///< image width the pixel quantities below are given at
    double step_lengths_px[kMaxStepLengths] = {6.0, 9.0, 12.0, 18.0}; ///< increasing; 0 ends the list (authors: 12, 18, 24, 32)
    double fan_half_angle_deg = 90.0;   ///< directions tried around the heading ...
    double fan_step_deg = 2.0;          ///< ... in these steps
    double first_step_deg = 4.0;        ///< all 360 degrees in these steps for the first step
    int samples_per_step = 10;          ///< points checked along a step ...
    double max_off_mask_fraction = 0.3; ///< ... of which at most this fraction may be off the mask
    double support_radius_px = 1.0;     ///< a sample is on the mask within this distance of a mask pixel (1 or 2)
    double explored_cell_px = 10.0;     ///< side of the explored squares (authors: 20)
    double coverage_box_px = 10.0;      ///< side of the coverage boxes of the score (the authors')
    double turn_weight = 5.0;           ///< score = coverage - turn_weight * mean(turn^2), turn in radians
    double crossing_max_turn_deg = 20.0; ///< a path may re-enter its explored squares only this straight ...
    double crossing_min_angle_deg = 30.0; ///< ... and across the earlier heading there by at least this much
    double end_prune_px = 3.0;          ///< of two candidates ending this close, only the better one is kept
    int beam_width = 4;                 ///< candidate paths kept per depth (<= kMaxBeamWidth)
    int branches_per_path = 3;          ///< extensions of one path kept per depth, at least ...
    double branch_separation_deg = 10.0; ///< ... this far apart in direction
    double erase_radius_px = 3.0;       ///< mask erased within this distance of a traced path (widened for wide threads)

    // -- merging -----------------------------------------------------------------
    double max_gap_px = 160.0;          ///< end points further apart are never joined
    double max_merge_turn_deg = 60.0;   ///< nor ends whose directions disagree with the gap by more than this
    double merge_turn_weight = 1.0;     ///< cost = (gap / step + 1/4) * (1 + weight * (bend^2 + turn_a^2 + turn_b^2))
    double end_direction_px = 24.0;     ///< an end's direction is taken over this length of its path
    double rejoin_max_gap_px = 48.0;    ///< after merging, a left-out piece this close to an end of the thread joins it at any bend (0: never) ...
    double rejoin_min_length_px = 24.0; ///< ... when it is at least this long and the two ends are each other's nearest approach
    double stub_excursion_max_px = 60.0; ///< a T-join's stub up to this long is run out and back, not dropped (0: always dropped)
    double trim_gap_ratio = 1.5;        ///< a piece at an end of the thread shorter than this x the gap it was joined across ... (0: never)
    double trim_min_turn_deg = 30.0;    ///< ... at a turn of more than this is dropped (a speck, not thread)

    // -- output --------------------------------------------------------------------
    double output_spacing_px = 1.5; ///< spacing of the densified trace (not scaled: it is about pixels)
    double centre_window_px = 2.0;  ///< half-width of the ridge-centring window (widened for wide threads)

    // -- caps that bound the time ----------------------------------------------------
    int max_segments = 16;          ///< <= kMaxSegments
    int max_steps_per_half = 192;   ///< <= kMaxStepsPerHalf
    int max_step_probes = 160000;   ///< samples checked over the whole trace
};

/// Bits of TraceStats::caps_hit.
enum TracerCap : std::uint32_t {
    cap_segments = 1u << 0,      ///< mask remained when max_segments were traced
    cap_steps = 1u << 1,         ///< a half-segment reached max_steps_per_half
    cap_probes = 1u << 2,        ///< the probe budget ran out (tracing stopped early)
    cap_trace_points = 1u << 3,  ///< the densified trace was cut at kMaxTracePoints
};

struct TraceStats {
    int mask_pixels = 0;          ///< at or above the threshold
    int removed_small_pixels = 0; ///< in components below the area
    int components = 0;           ///< kept components
    int segments = 0;             ///< traced
    int merges = 0;
    int dropped_segments = 0;     ///< not part of the final chain
    int rejoined_pieces = 0;      ///< left-out pieces joined to an end of the thread after the merge
    int stub_excursions = 0;      ///< T-join stubs run out and back instead of dropped
    int trimmed_pieces = 0;       ///< short end pieces joined across a longer gap at a turn, dropped
    int stubs_on_path = 0;        ///< T-join stubs removed as a second trace of thread the path has
    int steps = 0;                ///< accepted steps of all kept candidates
    long long probes = 0;         ///< samples checked
    double thread_width_px = 0.0; ///< apparent width measured on the mask
    double length_px = 0.0;       ///< of the output trace
    double gap_px = 0.0;          ///< of it bridged across gaps between segments
    std::uint32_t caps_hit = 0;   ///< TracerCap bits
};

/// One traced image: `points` (ordered along the thread, rectified pixel
/// coordinates, pixel centres at integers) view the tracer's own buffer and
/// stay valid until the next trace().
struct Trace {
    std::span<const Eigen::Vector2d> points;
    TraceStats stats;
};

class ThreadTracer {
public:
    /// Start-up: checks `params` and allocates every buffer for images up to
    /// max_width x max_height.
    static Result<std::unique_ptr<ThreadTracer>> create(const TracerParams& params, int max_width, int max_height);
    ~ThreadTracer();
    ThreadTracer(const ThreadTracer&) = delete;
    ThreadTracer& operator=(const ThreadTracer&) = delete;

    /// Traces the thread in `probability` (gray8, 0..255 = probability x 255).
    /// Errors: invalid_argument (not gray8 or larger than the create() size),
    /// capacity_exceeded (more mask pixels than max_mask_pixels), not_converged
    /// (no segment could be traced: nothing that looks like a thread). No heap.
    Result<Trace> trace(ImageView probability) noexcept;

    const TracerParams& params() const noexcept { return params_; }

    struct Workspace; ///< the buffers, defined in the .cpp

private:
    ThreadTracer(const TracerParams& params, int max_width, int max_height);
    TracerParams params_;
    std::unique_ptr<Workspace> ws_;
};

/// Checks a parameter set (create() calls it); the reason names the field.
Status validate(const TracerParams& params) noexcept;

} // namespace sb::trace
