#include "suturebox/core/angle.hpp"
#include "suturebox/tracing/thread_tracer.hpp"

#include <algorithm>
#include <array>
#include <bitset>
#include <cmath>
#include <cstring>
#ifdef SUTUREBOX_TRACER_DEBUG
#include <cstdio>
#endif
#include <limits>
#include <vector>

#include "suturebox/geometry/segment_distance.hpp"

namespace sb::trace {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;
constexpr std::uint8_t kUnexplored = 255;
constexpr int kMaxFanAngles = 361; // 360 / 1 degree + 1
constexpr int kWidthProbes = 64;   // strongest pixels the thread width is measured at
constexpr int kMaxRun = 32;        // longest mask run counted by the width probe
constexpr int kMaxEndExtensionSteps = 128;
// Plausibility tests of the rejoin of left-out pieces, per image.
constexpr int kMaxRejoinTests = 8;

// A traced piece is a loop (the splice places it at its crossing) when its
// ends are at most half its length apart.
bool is_loop(const Eigen::Vector2d& first, const Eigen::Vector2d& last, double length) noexcept {
    return (first - last).norm() <= 0.5 * length;
}

struct MaskPixel {
    std::int32_t x = 0;
    std::int32_t y = 0;
};

/// A node of the candidate tree of one half-segment: a point and the node it
/// came from. Paths share prefixes, so a path is just the index of its tip.
struct PathNode {
    Eigen::Vector2d p = Eigen::Vector2d::Zero();
    int parent = -1;
};

/// One candidate path of the beam: its tip and what the score needs. Its
/// explored squares and covered boxes live in the beam's grid slots.
struct BeamPath {
    int tip = -1;
    double heading = 0.0; // radians, image frame (x right, y down)
    double sum_turn2 = 0.0;
    int steps = 0;
    long long covered = 0; // mask pixels in the boxes the path touched
    double score = 0.0;
};

/// An extension of a beam path: direction and length of the step, its end.
struct Extension {
    int parent = 0; // index into the current beam
    double heading = 0.0;
    double turn = 0.0;
    Eigen::Vector2d end = Eigen::Vector2d::Zero();
    long long gain = 0;
    double score = 0.0;
    int order = 0; // deterministic tie-break
};

/// A traced segment: a range of the segment point pool.
struct Segment {
    int begin = 0;
    int count = 0;
    double length = 0.0;
};

/// A chain of segments during merging; each entry is a segment and whether it
/// is read backwards.
struct ChainLink {
    int segment = 0;
    bool reversed = false;
};
/// The merge's chains: chain c is links [0, chain_len[c]) of row c.
using ChainTable = std::array<std::array<ChainLink, kMaxSegments>, kMaxSegments>;

using sb::wrap_angle; // core/angle.hpp: bounded on every input

/// Smallest angle between two undirected lines, in [0, pi/2].
double line_angle(double a, double b) noexcept {
    double d = std::fmod(std::abs(a - b), kPi);
    return std::min(d, kPi - d);
}

double angle_between(const Eigen::Vector2d& a, const Eigen::Vector2d& b) noexcept {
    const double c = a.dot(b), s = a.x() * b.y() - a.y() * b.x();
    return std::abs(std::atan2(s, c));
}

} // namespace

Status validate(const TracerParams& p) noexcept {
    const auto bad = [](const char* why) { return Status{fail(Errc::invalid_argument, why)}; };
    if (p.probability_threshold < 1 || p.probability_threshold > 255) return bad("probability_threshold must be in [1, 255]");
    if (!(p.min_component_area_px >= 0.0)) return bad("min_component_area_px must be >= 0");
    if (!(p.min_remaining_px >= 0.0)) return bad("min_remaining_px must be >= 0");
    if (p.max_mask_pixels < 16 || p.max_mask_pixels > 4'000'000) return bad("max_mask_pixels must be in [16, 4000000]");
    if (!(p.reference_width_px >= 16.0)) return bad("reference_width_px must be >= 16");
    double last = 0.0;
    int lengths = 0;
    for (double l : p.step_lengths_px) {
        if (l == 0.0) break;
        if (!(l > last) || !std::isfinite(l)) return bad("step_lengths_px must be positive and increasing");
        last = l;
        ++lengths;
    }
    if (lengths == 0) return bad("step_lengths_px needs at least one length");
    if (!(p.fan_half_angle_deg > 0.0 && p.fan_half_angle_deg <= 180.0)) return bad("fan_half_angle_deg must be in (0, 180]");
    if (!(p.fan_step_deg >= 1.0 && p.fan_step_deg <= p.fan_half_angle_deg)) return bad("fan_step_deg must be in [1, fan_half_angle_deg]");
    if (!(p.first_step_deg >= 1.0 && p.first_step_deg <= 90.0)) return bad("first_step_deg must be in [1, 90]");
    if (p.samples_per_step < 2 || p.samples_per_step > 64) return bad("samples_per_step must be in [2, 64]");
    if (!(p.max_off_mask_fraction >= 0.0 && p.max_off_mask_fraction < 1.0)) return bad("max_off_mask_fraction must be in [0, 1)");
    if (!(p.support_radius_px >= 0.0 && p.support_radius_px <= 3.0)) return bad("support_radius_px must be in [0, 3]");
    if (!(p.explored_cell_px >= 2.0)) return bad("explored_cell_px must be >= 2");
    if (!(p.coverage_box_px >= 2.0)) return bad("coverage_box_px must be >= 2");
    if (!(p.turn_weight >= 0.0)) return bad("turn_weight must be >= 0");
    if (!(p.crossing_max_turn_deg >= 0.0 && p.crossing_max_turn_deg <= 90.0)) return bad("crossing_max_turn_deg must be in [0, 90]");
    if (!(p.crossing_min_angle_deg >= 0.0 && p.crossing_min_angle_deg <= 90.0)) return bad("crossing_min_angle_deg must be in [0, 90]");
    if (!(p.end_prune_px >= 0.0)) return bad("end_prune_px must be >= 0");
    if (p.beam_width < 1 || p.beam_width > kMaxBeamWidth) return bad("beam_width must be in [1, 8]");
    if (p.branches_per_path < 1 || p.branches_per_path > kMaxBeamWidth) return bad("branches_per_path must be in [1, 8]");
    if (!(p.branch_separation_deg >= 0.0)) return bad("branch_separation_deg must be >= 0");
    if (!(p.erase_radius_px >= 0.5)) return bad("erase_radius_px must be >= 0.5");
    if (!(p.max_gap_px >= 0.0)) return bad("max_gap_px must be >= 0");
    if (!(p.max_merge_turn_deg > 0.0 && p.max_merge_turn_deg <= 180.0)) return bad("max_merge_turn_deg must be in (0, 180]");
    if (!(p.merge_turn_weight >= 0.0)) return bad("merge_turn_weight must be >= 0");
    if (!(p.end_direction_px > 0.0)) return bad("end_direction_px must be > 0");
    if (!(p.rejoin_max_gap_px >= 0.0)) return bad("rejoin_max_gap_px must be >= 0");
    if (!(p.rejoin_min_length_px >= 0.0)) return bad("rejoin_min_length_px must be >= 0");
    if (!(p.stub_excursion_max_px >= 0.0)) return bad("stub_excursion_max_px must be >= 0");
    if (!(p.trim_gap_ratio >= 0.0)) return bad("trim_gap_ratio must be >= 0");
    if (!(p.trim_min_turn_deg >= 0.0 && p.trim_min_turn_deg <= 180.0)) return bad("trim_min_turn_deg must be in [0, 180]");
    if (!(p.output_spacing_px >= 0.25 && p.output_spacing_px <= 16.0)) return bad("output_spacing_px must be in [0.25, 16]");
    if (!(p.centre_window_px >= 0.0 && p.centre_window_px <= 16.0)) return bad("centre_window_px must be in [0, 16]");
    if (p.max_segments < 1 || p.max_segments > kMaxSegments) return bad("max_segments must be in [1, 32]");
    if (p.max_steps_per_half < 1 || p.max_steps_per_half > kMaxStepsPerHalf) return bad("max_steps_per_half must be in [1, 256]");
    if (p.max_step_probes < 1000) return bad("max_step_probes must be >= 1000");
    return {};
}

struct ThreadTracer::Workspace {
    // -- per image, sized at create() ------------------------------------------
    int cap_width = 0, cap_height = 0;
    std::vector<std::uint8_t> alive;   // 1: mask pixel not yet erased
    std::vector<std::uint8_t> support; // alive mask pixels within the support radius
    std::vector<std::int32_t> label;   // index into `pixels` or -1
    std::vector<MaskPixel> pixels;     // thresholded pixels, scan order
    std::vector<std::int32_t> parent;  // union-find over `pixels`
    std::vector<std::int32_t> order;   // kept pixels, most confident first
    std::array<std::int32_t, 257> bucket{};
    // -- coarse grids ------------------------------------------------------------
    int cells_cap = 0, boxes_cap = 0;
    std::vector<std::int32_t> box_count; // alive mask pixels per coverage box
    // Per beam slot (two generations): explored squares and covered boxes,
    // as bit sets (a slot is copied whenever a path branches). The heading
    // a square was first crossed with is shared by the paths of a segment.
    std::vector<std::uint64_t> explored[2][kMaxBeamWidth];
    std::vector<std::uint64_t> covered[2][kMaxBeamWidth];
    std::vector<std::uint64_t> seed_explored; // the first half's explored squares, for the second half
    std::vector<std::uint8_t> cell_heading;   // degrees 0..179 mod 180, kUnexplored
    std::vector<std::uint64_t> seed_covered;
    // -- search ------------------------------------------------------------------
    std::vector<PathNode> nodes;
    std::vector<Extension> extensions;
    std::array<double, kMaxFanAngles> fan_offsets{};
    std::array<double, kMaxFanAngles> fan_cos{};
    std::array<double, kMaxFanAngles> fan_sin{};
    std::array<std::uint8_t, kMaxFanAngles> fan_tabled{};
    std::array<std::uint8_t, kMaxFanAngles> fan_valid{};
    std::array<Eigen::Vector2d, kMaxFanAngles> fan_end{};
    // -- segments and output -------------------------------------------------------
    std::vector<Eigen::Vector2d> half_a, half_b; // node chains of the two halves
    std::vector<Eigen::Vector2d> segment_points;
    std::array<Segment, kMaxSegments> segments{};
    std::array<ChainLink, kMaxSegments> links{};
    std::array<int, kMaxSegments + 1> chain_begin{};
    std::vector<Eigen::Vector2d> chain_points; // vertices of the chosen chain
    std::vector<Eigen::Vector2d> out;
};

ThreadTracer::ThreadTracer(const TracerParams& params, int max_width, int max_height)
    : params_(params), ws_(std::make_unique<Workspace>()) {
    Workspace& w = *ws_;
    const std::size_t n = static_cast<std::size_t>(max_width) * static_cast<std::size_t>(max_height);
    w.cap_width = max_width;
    w.cap_height = max_height;
    w.alive.assign(n, 0);
    w.support.assign(n, 0);
    w.label.assign(n, -1);
    const std::size_t np = static_cast<std::size_t>(params.max_mask_pixels);
    w.pixels.resize(np);
    w.parent.resize(np);
    w.order.resize(np);
    // Grids for the create() size; an image of another aspect may need more
    // cells, so leave room for a quarter more on each axis.
    const double scale = max_width / params.reference_width_px;
    const auto cells = [&](double side_px) {
        const double s = std::max(1.0, side_px * scale);
        const int gx = static_cast<int>(std::ceil(max_width / s)) + 2;
        const int gy = static_cast<int>(std::ceil(max_height / s)) + 2;
        return static_cast<int>(std::ceil(gx * 1.25)) * static_cast<int>(std::ceil(gy * 1.25));
    };
    w.cells_cap = cells(params.explored_cell_px);
    w.boxes_cap = cells(params.coverage_box_px);
    w.box_count.assign(static_cast<std::size_t>(w.boxes_cap), 0);
    const std::size_t words = (static_cast<std::size_t>(w.boxes_cap) + 63) / 64;
    const std::size_t cell_words = (static_cast<std::size_t>(w.cells_cap) + 63) / 64;
    for (auto& gen : w.explored)
        for (auto& g : gen) g.assign(cell_words, 0);
    w.cell_heading.assign(static_cast<std::size_t>(w.cells_cap), kUnexplored);
    for (auto& gen : w.covered)
        for (auto& g : gen) g.assign(words, 0);
    w.seed_explored.assign(cell_words, 0);
    w.seed_covered.assign(words, 0);
    w.nodes.resize(static_cast<std::size_t>(kMaxBeamWidth) * (kMaxStepsPerHalf + 2));
    w.extensions.resize(static_cast<std::size_t>(kMaxBeamWidth) * kMaxBeamWidth);
    w.half_a.resize(kMaxStepsPerHalf + 2);
    w.half_b.resize(kMaxStepsPerHalf + 2);
    w.segment_points.resize(static_cast<std::size_t>(kMaxSegments) * (2 * kMaxStepsPerHalf + 3));
    w.chain_points.resize(static_cast<std::size_t>(kMaxSegments) * (2 * kMaxStepsPerHalf + 3) +
                          2 * kMaxEndExtensionSteps + 4);
    w.out.resize(kMaxTracePoints);
}

ThreadTracer::~ThreadTracer() = default;

Result<std::unique_ptr<ThreadTracer>> ThreadTracer::create(const TracerParams& params, int max_width, int max_height) {
    if (Status s = validate(params); !s) return fail(s.error().code, s.error().reason);
    if (max_width < 16 || max_height < 16 || max_width > 8192 || max_height > 8192)
        return fail(Errc::invalid_argument, "tracer image size must be within [16, 8192] on each side");
    return std::unique_ptr<ThreadTracer>(new ThreadTracer(params, max_width, max_height));
}

namespace {

/// Everything one trace() call needs: the image, the scaled parameters and
/// the workspace. Lives on the stack of trace().
class TraceRun {
public:
    TraceRun(const TracerParams& p, ThreadTracer::Workspace& w, ImageView prob, TraceStats& stats) noexcept;

    Status threshold_and_prune() noexcept;
    void measure_width() noexcept;
    void trace_segments() noexcept;
    Status merge_and_output(std::span<const Eigen::Vector2d>& out) noexcept;
    void clear() noexcept;

private:
    // geometry helpers
    std::size_t at(int x, int y) const noexcept { return static_cast<std::size_t>(y) * width_ + x; }
    bool inside(int x, int y) const noexcept { return x >= 0 && y >= 0 && x < width_ && y < height_; }
    int cell_of(const Eigen::Vector2d& p) const noexcept;
    /// Explored squares and coverage boxes of these sides (pixels).
    void set_grids(double cell_px, double box_px) noexcept {
        cell_px_ = cell_px;
        box_px_ = box_px;
        cells_x_ = static_cast<int>(std::ceil(width_ / cell_px_)) + 1;
        cells_y_ = static_cast<int>(std::ceil(height_ / cell_px_)) + 1;
        boxes_x_ = static_cast<int>(std::ceil(width_ / box_px_)) + 1;
        boxes_y_ = static_cast<int>(std::ceil(height_ / box_px_)) + 1;
        inv_cell_ = 1.0 / cell_px_;
        inv_box_ = 1.0 / box_px_;
    }
    int box_of(const Eigen::Vector2d& p) const noexcept;
    // The innermost test of the tracer (every probe): rounding by truncation
    // of x + 0.5, valid because anything below -0.5 is outside anyway.
    bool supported(double x, double y) const noexcept {
        const double xs = x + 0.5, ys = y + 0.5;
        if (!(xs >= 0.0 && ys >= 0.0 && xs < width_ && ys < height_)) return false;
        return w_.support[at(static_cast<int>(xs), static_cast<int>(ys))] > 0;
    }
    std::uint8_t prob_at(int x, int y) const noexcept { return prob_.row(y)[x]; }

    bool step_valid(const Eigen::Vector2d& from, const Eigen::Vector2d& dir, double length) noexcept;
    Eigen::Vector2d centre_across(const Eigen::Vector2d& p, const Eigen::Vector2d& dir, double radius,
                                  bool alive_only) const noexcept;
    int fan_extensions(const BeamPath& path, const std::uint64_t* explored, const std::uint64_t* covered, bool full_circle,
                       Extension* out, int capacity) noexcept;
    long long coverage_gain(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const std::uint64_t* covered) const noexcept;
    void mark_step(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double heading, std::uint64_t* explored,
                   std::uint64_t* covered) const noexcept;
    double path_score(long long covered, double sum_turn2, int steps) const noexcept;
    int trace_half(const Eigen::Vector2d& start, double heading, bool full_circle, bool seeded,
                   std::vector<Eigen::Vector2d>& chain, double& first_heading) noexcept;
    void erase_along(const Eigen::Vector2d* pts, int n) noexcept;
    void erase_pixel(int index) noexcept;
    void erase_disc(const Eigen::Vector2d& c, double r) noexcept;
    Eigen::Vector2d end_direction(const Eigen::Vector2d* pts, int n, bool at_back) const noexcept;
    int extend_end(const Eigen::Vector2d& from, Eigen::Vector2d dir, Eigen::Vector2d* out, int capacity) const noexcept;
    int splice_loops(Eigen::Vector2d* v, int nv, int vcap, const ChainTable& chains,
                     const std::array<int, kMaxSegments>& chain_len, int chain_count, int keep) noexcept;

    const TracerParams& p_;
    ThreadTracer::Workspace& w_;
    ImageView prob_;
    TraceStats& stats_;
    int width_ = 0, height_ = 0;
    double scale_ = 1.0;
    double steps_px_[kMaxStepLengths] = {};
    int step_count_ = 0;
    double cell_px_ = 1.0, box_px_ = 1.0;
    double inv_cell_ = 1.0, inv_box_ = 1.0;
    int cells_x_ = 0, cells_y_ = 0, boxes_x_ = 0, boxes_y_ = 0;
    int support_r_ = 1;
    double erase_r_ = 3.0, centre_r_ = 2.0;
    int pixel_count_ = 0, kept_count_ = 0;
    long long remaining_ = 0;
    long long total_at_segment_ = 1;
    int segment_count_ = 0;
    int segment_points_used_ = 0;
    bool out_of_probes_ = false;
};

TraceRun::TraceRun(const TracerParams& p, ThreadTracer::Workspace& w, ImageView prob, TraceStats& stats) noexcept
    : p_(p), w_(w), prob_(prob), stats_(stats), width_(prob.width), height_(prob.height) {
    scale_ = width_ / p.reference_width_px;
    for (double l : p.step_lengths_px) {
        if (l == 0.0 || step_count_ == kMaxStepLengths) break;
        steps_px_[step_count_++] = l * scale_;
    }
    set_grids(std::max(1.0, p.explored_cell_px * scale_), std::max(1.0, p.coverage_box_px * scale_));
    support_r_ = static_cast<int>(std::lround(p.support_radius_px));
    erase_r_ = std::max(0.5, p.erase_radius_px * scale_);
    centre_r_ = p.centre_window_px;
}

int TraceRun::cell_of(const Eigen::Vector2d& p) const noexcept {
    // Truncation, not floor: negative coordinates clamp to 0 either way.
    const int cx = std::clamp(static_cast<int>(p.x() * inv_cell_), 0, cells_x_ - 1);
    const int cy = std::clamp(static_cast<int>(p.y() * inv_cell_), 0, cells_y_ - 1);
    return cy * cells_x_ + cx;
}

int TraceRun::box_of(const Eigen::Vector2d& p) const noexcept {
    const int bx = std::clamp(static_cast<int>(p.x() * inv_box_), 0, boxes_x_ - 1);
    const int by = std::clamp(static_cast<int>(p.y() * inv_box_), 0, boxes_y_ - 1);
    return by * boxes_x_ + bx;
}

// -- Algorithm 1, lines 1-2: threshold, connected components, area filter ------

Status TraceRun::threshold_and_prune() noexcept {
    if (cells_x_ * cells_y_ > w_.cells_cap || boxes_x_ * boxes_y_ > w_.boxes_cap)
        return fail(Errc::invalid_argument, "image aspect needs more explored squares than create() sized");
    const std::uint8_t thr = static_cast<std::uint8_t>(p_.probability_threshold);
    const int cap = p_.max_mask_pixels;
    int n = 0;
    for (int y = 0; y < height_; ++y) {
        const std::uint8_t* row = prob_.row(y);
        for (int x = 0; x < width_; ++x) {
            // Most of a map is background: skip blocks of 32 below the
            // threshold with one vectorisable test.
            if ((x & 31) == 0 && x + 32 <= width_) {
                std::uint8_t hi = 0;
                for (int k = 0; k < 32; ++k) hi = std::max(hi, row[x + k]);
                if (hi < thr) {
                    x += 31;
                    continue;
                }
            }
            if (row[x] < thr) continue;
            if (n == cap) {
                pixel_count_ = n;
                stats_.mask_pixels = n;
                return fail(Errc::capacity_exceeded, "more detected pixels than max_mask_pixels");
            }
            w_.pixels[static_cast<std::size_t>(n)] = MaskPixel{x, y};
            w_.label[at(x, y)] = n;
            w_.parent[static_cast<std::size_t>(n)] = n;
            ++n;
        }
    }
    pixel_count_ = n;
    stats_.mask_pixels = n;
    // Union-find over 8-neighbours already visited in scan order (W, NW, N, NE).
    const auto find = [this](std::int32_t i) {
        while (w_.parent[static_cast<std::size_t>(i)] != i) {
            const std::int32_t g = w_.parent[static_cast<std::size_t>(w_.parent[static_cast<std::size_t>(i)])];
            w_.parent[static_cast<std::size_t>(i)] = g;
            i = g;
        }
        return i;
    };
    for (int i = 0; i < n; ++i) {
        const MaskPixel q = w_.pixels[static_cast<std::size_t>(i)];
        constexpr int dx[4] = {-1, -1, 0, 1};
        constexpr int dy[4] = {0, -1, -1, -1};
        for (int k = 0; k < 4; ++k) {
            const int x = q.x + dx[k], y = q.y + dy[k];
            if (!inside(x, y)) continue;
            const std::int32_t j = w_.label[at(x, y)];
            if (j < 0) continue;
            const std::int32_t a = find(i), b = find(j);
            if (a != b) w_.parent[static_cast<std::size_t>(std::max(a, b))] = std::min(a, b);
        }
    }
    // Component sizes: counted at the roots (reuse `order` as the counter).
    for (int i = 0; i < n; ++i) w_.order[static_cast<std::size_t>(i)] = 0;
    for (int i = 0; i < n; ++i) ++w_.order[static_cast<std::size_t>(find(i))];
    // The area threshold is a length of thread at the reference width; a
    // wider thread covers proportionally more pixels per length.
    measure_width();
    const double min_area = p_.min_component_area_px * scale_ * std::max(1.0, stats_.thread_width_px);
    int components = 0;
    for (int i = 0; i < n; ++i) {
        const std::int32_t r = find(i);
        const bool keep = w_.order[static_cast<std::size_t>(r)] >= min_area;
        if (r == i && keep) ++components;
        const MaskPixel q = w_.pixels[static_cast<std::size_t>(i)];
        if (!keep) {
            ++stats_.removed_small_pixels;
            continue;
        }
        w_.alive[at(q.x, q.y)] = 1;
    }
    stats_.components = components;
    // Support counts and coverage-box counts of the kept pixels; the kept
    // pixels ordered by confidence (counting sort on the 8-bit value, scan
    // order within a value: deterministic).
    std::fill(w_.box_count.begin(), w_.box_count.begin() + boxes_x_ * boxes_y_, 0);
    w_.bucket.fill(0);
    int kept = 0;
    for (int i = 0; i < n; ++i) {
        const MaskPixel q = w_.pixels[static_cast<std::size_t>(i)];
        if (!w_.alive[at(q.x, q.y)]) continue;
        ++kept;
        ++w_.bucket[static_cast<std::size_t>(255 - prob_at(q.x, q.y)) + 1];
        ++w_.box_count[static_cast<std::size_t>(box_of(Eigen::Vector2d(q.x, q.y)))];
        for (int yy = std::max(0, q.y - support_r_); yy <= std::min(height_ - 1, q.y + support_r_); ++yy)
            for (int xx = std::max(0, q.x - support_r_); xx <= std::min(width_ - 1, q.x + support_r_); ++xx)
                ++w_.support[at(xx, yy)];
    }
    for (int v = 1; v < 257; ++v) w_.bucket[static_cast<std::size_t>(v)] += w_.bucket[static_cast<std::size_t>(v - 1)];
    for (int i = 0; i < n; ++i) {
        const MaskPixel q = w_.pixels[static_cast<std::size_t>(i)];
        if (!w_.alive[at(q.x, q.y)]) continue;
        w_.order[static_cast<std::size_t>(w_.bucket[static_cast<std::size_t>(255 - prob_at(q.x, q.y))]++)] = i;
    }
    kept_count_ = kept;
    remaining_ = kept;
    return {};
}

/// The thread's apparent width: at the most confident pixels, the shorter of
/// the horizontal and vertical mask runs through them (a line of width w
/// shows runs of w / |sin| and w / |cos|, so the shorter is w to w * sqrt 2).
void TraceRun::measure_width() noexcept {
    const std::uint8_t thr = static_cast<std::uint8_t>(p_.probability_threshold);
    std::array<int, kWidthProbes> runs{};
    int m = 0;
    // The strongest pixels: the value above which at least kWidthProbes
    // pixels lie (a histogram), then one pass in scan order.
    std::array<int, 256> hist{};
    for (int i = 0; i < pixel_count_; ++i) {
        const MaskPixel q = w_.pixels[static_cast<std::size_t>(i)];
        ++hist[prob_at(q.x, q.y)];
    }
    int cut = 255;
    for (int acc = 0; cut > thr; --cut) {
        acc += hist[static_cast<std::size_t>(cut)];
        if (acc >= kWidthProbes) break;
    }
    {
        for (int i = 0; i < pixel_count_ && m < kWidthProbes; ++i) {
            const MaskPixel q = w_.pixels[static_cast<std::size_t>(i)];
            if (prob_at(q.x, q.y) < cut) continue;
            const auto run = [&](int dx, int dy) {
                int len = 1;
                for (int s = 1; s < kMaxRun; ++s) {
                    const int x = q.x + s * dx, y = q.y + s * dy;
                    if (!inside(x, y) || prob_at(x, y) < thr) break;
                    ++len;
                }
                for (int s = 1; s < kMaxRun; ++s) {
                    const int x = q.x - s * dx, y = q.y - s * dy;
                    if (!inside(x, y) || prob_at(x, y) < thr) break;
                    ++len;
                }
                return len;
            };
            runs[static_cast<std::size_t>(m++)] = std::min(run(1, 0), run(0, 1));
        }
    }
    if (m == 0) {
        stats_.thread_width_px = 0.0;
        return;
    }
    std::sort(runs.begin(), runs.begin() + m);
    // Median, divided by the mean of 1 and sqrt 2 for the unknown direction.
    const double width = runs[static_cast<std::size_t>(m / 2)] / 1.2;
    stats_.thread_width_px = width;
    erase_r_ = std::max(erase_r_, 0.5 * width + 1.5);
    centre_r_ = std::max(centre_r_, 0.5 * width + 1.0);
    // A thread wider than two pixels: steps and squares grow with it (a
    // square smaller than the thread is crossed sideways by the centring
    // and blocks the path). Larger squares need fewer cells than create()
    // sized, so the capacity check stands.
    const double grow = std::max(1.0, width / 2.0);
    if (grow > 1.0) {
        for (int l = 0; l < step_count_; ++l) steps_px_[l] *= grow;
        set_grids(cell_px_ * grow, box_px_ * grow);
    }
}

// -- the local tracer -----------------------------------------------------------------

bool TraceRun::step_valid(const Eigen::Vector2d& from, const Eigen::Vector2d& dir, double length) noexcept {
    // The end must be on the mask (a step may cross a gap, not end in one):
    // tested first, it rejects most directions of the fan with one probe.
    ++stats_.probes;
    if (!supported(from.x() + dir.x() * length, from.y() + dir.y() * length)) return false;
    const int s = p_.samples_per_step;
    const int allowed_off = static_cast<int>(std::floor(p_.max_off_mask_fraction * s + 1e-9));
    int off = 0;
    for (int k = 1; k < s; ++k) {
        const Eigen::Vector2d q = from + dir * (length * k / s);
        ++stats_.probes;
        if (!supported(q.x(), q.y()) && ++off > allowed_off) return false;
    }
    return true;
}

/// Moves p across `dir` to the probability-weighted centre of the mask within
/// `radius` (the ridge), sampling at half-pixel steps with bilinear weights.
Eigen::Vector2d TraceRun::centre_across(const Eigen::Vector2d& p, const Eigen::Vector2d& dir, double radius,
                                        bool alive_only) const noexcept {
    const Eigen::Vector2d nrm(-dir.y(), dir.x());
    const int half = static_cast<int>(std::ceil(radius * 2.0));
    const double floor_w = 0.5 * p_.probability_threshold;
    double sw = 0.0, so = 0.0;
    for (int a = -1; a <= 1; ++a) {
        for (int k = -half; k <= half; ++k) {
            const double o = 0.5 * k;
            const Eigen::Vector2d q = p + nrm * o + dir * (0.75 * a);
            const int x0 = static_cast<int>(std::floor(q.x())), y0 = static_cast<int>(std::floor(q.y()));
            if (x0 < 0 || y0 < 0 || x0 + 1 >= width_ || y0 + 1 >= height_) continue;
            const double fx = q.x() - x0, fy = q.y() - y0;
            double v = 0.0;
            for (int j = 0; j < 2; ++j)
                for (int i = 0; i < 2; ++i) {
                    const int x = x0 + i, y = y0 + j;
                    if (alive_only && !w_.alive[at(x, y)]) continue;
                    const double wgt = (i ? fx : 1.0 - fx) * (j ? fy : 1.0 - fy);
                    v += wgt * std::max(0.0, prob_at(x, y) - floor_w);
                }
            sw += v;
            so += v * o;
        }
    }
    if (sw <= 0.0) return p;
    return p + nrm * (so / sw);
}

long long TraceRun::coverage_gain(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                  const std::uint64_t* covered) const noexcept {
    // Boxes touched by the step's samples, each counted once.
    std::array<int, 66> seen; // scratch: only [0, ns) is read
    int ns = 0;
    long long gain = 0;
    const int s = p_.samples_per_step;
    for (int k = 0; k <= s; ++k) {
        const int box = box_of(a + (b - a) * (static_cast<double>(k) / s));
        if ((covered[box >> 6] >> (box & 63)) & 1u) continue;
        bool dup = false;
        for (int i = 0; i < ns; ++i) dup = dup || seen[static_cast<std::size_t>(i)] == box;
        if (dup) continue;
        seen[static_cast<std::size_t>(ns++)] = box;
        gain += w_.box_count[static_cast<std::size_t>(box)];
    }
    return gain;
}

void TraceRun::mark_step(const Eigen::Vector2d& a, const Eigen::Vector2d& b, double heading, std::uint64_t* explored,
                         std::uint64_t* covered) const noexcept {
    const int s = p_.samples_per_step;
    double h = std::fmod(heading, kPi);
    if (h < 0.0) h += kPi;
    const auto q = static_cast<std::uint8_t>(std::min(179.0, std::floor(h / kDeg)));
    for (int k = 0; k <= s; ++k) {
        const Eigen::Vector2d p = a + (b - a) * (static_cast<double>(k) / s);
        const int c = cell_of(p);
        explored[c >> 6] |= std::uint64_t{1} << (c & 63);
        if (w_.cell_heading[static_cast<std::size_t>(c)] == kUnexplored) w_.cell_heading[static_cast<std::size_t>(c)] = q;
        const int box = box_of(p);
        covered[box >> 6] |= std::uint64_t{1} << (box & 63);
    }
}

double TraceRun::path_score(long long covered, double sum_turn2, int steps) const noexcept {
    const double coverage = static_cast<double>(covered) / static_cast<double>(std::max<long long>(1, total_at_segment_));
    return coverage - p_.turn_weight * (steps > 0 ? sum_turn2 / steps : 0.0);
}

/// The extensions of one path: every fan direction with its smallest valid
/// step; contiguous runs of valid directions are one branch each (the run's
/// middle direction follows the thread), at most branches_per_path of them,
/// the best by the extended path's score.
int TraceRun::fan_extensions(const BeamPath& path, const std::uint64_t* explored, const std::uint64_t* covered,
                             bool full_circle, Extension* out, int capacity) noexcept {
    const double turn_from = path.heading;
    const Eigen::Vector2d from = w_.nodes[static_cast<std::size_t>(path.tip)].p;
    const double step_deg = full_circle ? p_.first_step_deg : p_.fan_step_deg;
    const double half_deg = full_circle ? 180.0 : p_.fan_half_angle_deg;
    const int count = full_circle ? std::min(kMaxFanAngles, static_cast<int>(std::floor(360.0 / step_deg + 1e-9)))
                                  : std::min(kMaxFanAngles, static_cast<int>(std::floor(2.0 * half_deg / step_deg + 1e-9)) + 1);
    const int from_cell = cell_of(from);
    const double cross_turn = p_.crossing_max_turn_deg * kDeg;
    const double cross_angle = p_.crossing_min_angle_deg * kDeg;
    const double ch = std::cos(path.heading), sh = std::sin(path.heading);
    for (int i = 0; i < count; ++i) {
        const double off = (-half_deg + i * step_deg) * kDeg;
        if (w_.fan_offsets[static_cast<std::size_t>(i)] != off || !w_.fan_tabled[static_cast<std::size_t>(i)]) {
            w_.fan_offsets[static_cast<std::size_t>(i)] = off;
            w_.fan_cos[static_cast<std::size_t>(i)] = std::cos(off);
            w_.fan_sin[static_cast<std::size_t>(i)] = std::sin(off);
            w_.fan_tabled[static_cast<std::size_t>(i)] = 1;
        }
        w_.fan_valid[static_cast<std::size_t>(i)] = 0;
        if (stats_.probes >= p_.max_step_probes) {
            out_of_probes_ = true;
            continue;
        }
        const double h = path.heading + off;
        // dir = rotation of the heading by the offset (the offsets' sines
        // and cosines are tabled once per run).
        const double co = w_.fan_cos[static_cast<std::size_t>(i)], so = w_.fan_sin[static_cast<std::size_t>(i)];
        const Eigen::Vector2d dir(ch * co - sh * so, sh * co + ch * so);
        for (int l = 0; l < step_count_; ++l) {
            if (!step_valid(from, dir, steps_px_[l])) continue;
            const Eigen::Vector2d end = from + dir * steps_px_[l];
            // Explored squares: only the current square may be re-entered
            // freely; an earlier one only by going straight across it.
            bool blocked = false;
            for (const Eigen::Vector2d& q : {Eigen::Vector2d(from + dir * (0.5 * steps_px_[l])), end}) {
                const int c = cell_of(q);
                if (c == from_cell || !((explored[c >> 6] >> (c & 63)) & 1u)) continue;
                const double earlier = (w_.cell_heading[static_cast<std::size_t>(c)] + 0.5) * kDeg;
                const bool straight = full_circle ? false : std::abs(wrap_angle(h - turn_from)) <= cross_turn;
                if (!straight || line_angle(earlier, h) < cross_angle) blocked = true;
            }
            if (blocked) break; // a longer step lands further into explored ground
            w_.fan_valid[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(l + 1);
            w_.fan_end[static_cast<std::size_t>(i)] = end;
            break;
        }
    }
    // Runs of valid directions. On the full circle the fan wraps; start the
    // scan at an invalid direction so a run is never split at the seam.
    int first = 0;
    if (full_circle) {
        first = -1;
        for (int i = 0; i < count; ++i)
            if (!w_.fan_valid[static_cast<std::size_t>(i)]) {
                first = i;
                break;
            }
        if (first < 0) first = 0; // valid all round: a blob, not a thread; one run
    }
    int n = 0;
    std::array<Extension, kMaxFanAngles / 2 + 2> runs; // scratch: only [0, nruns) is read
    int nruns = 0;
    for (int k = 0; k < count;) {
        const int i = (first + k) % count;
        if (!w_.fan_valid[static_cast<std::size_t>(i)]) {
            ++k;
            continue;
        }
        int len = 0;
        while (k + len < count && w_.fan_valid[static_cast<std::size_t>((first + k + len) % count)]) ++len;
        const int mid = (first + k + len / 2) % count;
        Extension e;
        e.heading = wrap_angle(path.heading + w_.fan_offsets[static_cast<std::size_t>(mid)]);
        e.turn = full_circle ? 0.0 : wrap_angle(e.heading - turn_from);
        const Eigen::Vector2d dir(std::cos(e.heading), std::sin(e.heading));
        e.end = centre_across(w_.fan_end[static_cast<std::size_t>(mid)], dir, support_r_ + 1.0, true);
        e.order = nruns;
        if (nruns < static_cast<int>(runs.size())) runs[static_cast<std::size_t>(nruns++)] = e;
        k += len;
    }
    // Keep the best runs by the extended path's score (coverage gain and turn).
    for (int r = 0; r < nruns; ++r) {
        Extension& e = runs[static_cast<std::size_t>(r)];
        e.gain = coverage_gain(from, e.end, covered);
        e.score = path_score(path.covered + e.gain, path.sum_turn2 + e.turn * e.turn, path.steps + 1);
    }
    std::sort(runs.begin(), runs.begin() + nruns, [](const Extension& a, const Extension& b) {
        return a.score != b.score ? a.score > b.score : a.order < b.order;
    });
    const double separation = p_.branch_separation_deg * kDeg;
    for (int r = 0; r < nruns && n < std::min(capacity, p_.branches_per_path); ++r) {
        const Extension& e = runs[static_cast<std::size_t>(r)];
        bool close = false;
        for (int j = 0; j < n; ++j) close = close || std::abs(wrap_angle(out[j].heading - e.heading)) < separation;
        if (!close) out[n++] = e;
    }
    return n;
}

/// Beam search from `start`. Writes the best path's points (start first) to
/// `chain` and returns how many; `first_heading` is its first step's
/// direction. `seeded`: begin with the explored squares and covered boxes
/// of the other half (w_.seed_*).
int TraceRun::trace_half(const Eigen::Vector2d& start, double heading, bool full_circle, bool seeded,
                         std::vector<Eigen::Vector2d>& chain, double& first_heading) noexcept {
    const std::size_t cells = (static_cast<std::size_t>(cells_x_ * cells_y_) + 63) / 64 * sizeof(std::uint64_t);
    const std::size_t words = (static_cast<std::size_t>(boxes_x_ * boxes_y_) + 63) / 64;
    int gen = 0;
    int node_count = 0;
    w_.nodes[0] = PathNode{start, -1};
    node_count = 1;
    std::array<BeamPath, kMaxBeamWidth> beam{};
    std::array<BeamPath, kMaxBeamWidth> next{};
    int beam_n = 1;
    beam[0].tip = 0;
    beam[0].heading = heading;
    if (seeded) {
        std::memcpy(w_.explored[0][0].data(), w_.seed_explored.data(), cells);
        std::memcpy(w_.covered[0][0].data(), w_.seed_covered.data(), words * sizeof(std::uint64_t));
    } else {
        std::memset(w_.explored[0][0].data(), 0, cells);
        std::memset(w_.covered[0][0].data(), 0, words * sizeof(std::uint64_t));
        const int b = box_of(start);
        w_.covered[0][0][static_cast<std::size_t>(b >> 6)] |= std::uint64_t{1} << (b & 63);
        beam[0].covered = w_.box_count[static_cast<std::size_t>(b)];
    }
    BeamPath best = beam[0];
    best.score = -std::numeric_limits<double>::infinity();
    std::array<int, kMaxBeamWidth> slot_of{}; // grid slot of each beam path
    slot_of[0] = 0;
    // The best finished path; in the first half also a snapshot of its
    // grids, which seed the second half.
    const auto keep_if_best = [&](const BeamPath& p, int g, int slot) {
        const double s = path_score(p.covered, p.sum_turn2, p.steps);
        if (s > best.score || (best.tip < 0)) {
            best = p;
            best.score = s;
            if (!seeded) {
                std::memcpy(w_.seed_explored.data(), w_.explored[g][slot].data(), cells);
                std::memcpy(w_.seed_covered.data(), w_.covered[g][slot].data(), words * sizeof(std::uint64_t));
            }
        }
    };
    std::array<Extension, kMaxBeamWidth> ext{};
    int depth = 0;
    for (; depth < p_.max_steps_per_half && beam_n > 0; ++depth) {
        int ne = 0;
        for (int b = 0; b < beam_n; ++b) {
            const BeamPath& path = beam[static_cast<std::size_t>(b)];
            const std::uint64_t* explored = w_.explored[gen][static_cast<std::size_t>(slot_of[static_cast<std::size_t>(b)])].data();
            const std::uint64_t* covered = w_.covered[gen][static_cast<std::size_t>(slot_of[static_cast<std::size_t>(b)])].data();
            const bool circle = full_circle && path.steps == 0;
            const int k = fan_extensions(path, explored, covered, circle, ext.data(), kMaxBeamWidth);
            if (k == 0) {
                keep_if_best(path, gen, slot_of[static_cast<std::size_t>(b)]);
                continue;
            }
            for (int i = 0; i < k && ne < static_cast<int>(w_.extensions.size()); ++i) {
                Extension e = ext[static_cast<std::size_t>(i)];
                e.parent = b;
                e.order = b * kMaxBeamWidth + i;
                w_.extensions[static_cast<std::size_t>(ne++)] = e;
            }
        }
        if (ne == 0) {
            beam_n = 0;
            break;
        }
        std::sort(w_.extensions.begin(), w_.extensions.begin() + ne, [](const Extension& a, const Extension& b) {
            return a.score != b.score ? a.score > b.score : a.order < b.order;
        });
        // Survivors: the best, skipping any that ends next to a better one.
        const double prune = p_.end_prune_px * scale_;
        int nn = 0;
        const int ngen = 1 - gen;
        std::array<int, kMaxBeamWidth> next_slot{};
        for (int i = 0; i < ne && nn < p_.beam_width; ++i) {
            const Extension& e = w_.extensions[static_cast<std::size_t>(i)];
            bool near = false;
            for (int j = 0; j < nn; ++j)
                near = near || (w_.nodes[static_cast<std::size_t>(next[static_cast<std::size_t>(j)].tip)].p - e.end).norm() < prune;
            if (near) continue;
            const BeamPath& parent = beam[static_cast<std::size_t>(e.parent)];
            const int pslot = slot_of[static_cast<std::size_t>(e.parent)];
            std::memcpy(w_.explored[ngen][static_cast<std::size_t>(nn)].data(), w_.explored[gen][static_cast<std::size_t>(pslot)].data(), cells);
            std::memcpy(w_.covered[ngen][static_cast<std::size_t>(nn)].data(), w_.covered[gen][static_cast<std::size_t>(pslot)].data(),
                        words * sizeof(std::uint64_t));
            const Eigen::Vector2d from = w_.nodes[static_cast<std::size_t>(parent.tip)].p;
            mark_step(from, e.end, e.heading, w_.explored[ngen][static_cast<std::size_t>(nn)].data(),
                      w_.covered[ngen][static_cast<std::size_t>(nn)].data());
            w_.nodes[static_cast<std::size_t>(node_count)] = PathNode{e.end, parent.tip};
            BeamPath np;
            np.tip = node_count++;
            np.heading = e.heading;
            np.sum_turn2 = parent.sum_turn2 + e.turn * e.turn;
            np.steps = parent.steps + 1;
            np.covered = parent.covered + e.gain;
            np.score = e.score;
            next[static_cast<std::size_t>(nn)] = np;
            next_slot[static_cast<std::size_t>(nn)] = nn;
            ++nn;
        }
        beam = next;
        slot_of = next_slot;
        beam_n = nn;
        gen = ngen;
    }
    if (beam_n > 0) {
        if (depth >= p_.max_steps_per_half) stats_.caps_hit |= cap_steps;
        for (int b = 0; b < beam_n; ++b) keep_if_best(beam[static_cast<std::size_t>(b)], gen, slot_of[static_cast<std::size_t>(b)]);
    }
    // Unwind the best path (tip to root), then reverse to start-first.
    int n = 0;
    for (int i = best.tip; i >= 0 && n < static_cast<int>(chain.size()); i = w_.nodes[static_cast<std::size_t>(i)].parent)
        chain[static_cast<std::size_t>(n++)] = w_.nodes[static_cast<std::size_t>(i)].p;
    std::reverse(chain.begin(), chain.begin() + n);
    first_heading = heading;
    if (n >= 2) {
        const Eigen::Vector2d d = chain[1] - chain[0];
        first_heading = std::atan2(d.y(), d.x());
    }
    stats_.steps += std::max(0, n - 1);
    return n;
}

void TraceRun::erase_pixel(int index) noexcept {
    const MaskPixel q = w_.pixels[static_cast<std::size_t>(index)];
    std::uint8_t& a = w_.alive[at(q.x, q.y)];
    if (!a) return;
    a = 0;
    --remaining_;
    --w_.box_count[static_cast<std::size_t>(box_of(Eigen::Vector2d(q.x, q.y)))];
    for (int yy = std::max(0, q.y - support_r_); yy <= std::min(height_ - 1, q.y + support_r_); ++yy)
        for (int xx = std::max(0, q.x - support_r_); xx <= std::min(width_ - 1, q.x + support_r_); ++xx)
            --w_.support[at(xx, yy)];
}

void TraceRun::erase_disc(const Eigen::Vector2d& c, double r) noexcept {
    const int x0 = std::max(0, static_cast<int>(std::floor(c.x() - r))), x1 = std::min(width_ - 1, static_cast<int>(std::ceil(c.x() + r)));
    const int y0 = std::max(0, static_cast<int>(std::floor(c.y() - r))), y1 = std::min(height_ - 1, static_cast<int>(std::ceil(c.y() + r)));
    for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) {
            if ((Eigen::Vector2d(x, y) - c).squaredNorm() > r * r) continue;
            const std::int32_t i = w_.label[at(x, y)];
            if (i >= 0) erase_pixel(i);
        }
}

/// Erases the mask within erase_r_ of the polyline.
void TraceRun::erase_along(const Eigen::Vector2d* pts, int n) noexcept {
    const double r = erase_r_;
    if (n == 1) erase_disc(pts[0], r);
    for (int k = 0; k + 1 < n; ++k) {
        const Eigen::Vector2d a = pts[k], b = pts[k + 1];
        const Eigen::Vector2d ab = b - a;
        const double len2 = std::max(ab.squaredNorm(), 1e-12);
        const int x0 = std::max(0, static_cast<int>(std::floor(std::min(a.x(), b.x()) - r)));
        const int x1 = std::min(width_ - 1, static_cast<int>(std::ceil(std::max(a.x(), b.x()) + r)));
        const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y(), b.y()) - r)));
        const int y1 = std::min(height_ - 1, static_cast<int>(std::ceil(std::max(a.y(), b.y()) + r)));
        for (int y = y0; y <= y1; ++y)
            for (int x = x0; x <= x1; ++x) {
                const Eigen::Vector2d q(x, y);
                const double t = std::clamp((q - a).dot(ab) / len2, 0.0, 1.0);
                if ((a + ab * t - q).squaredNorm() > r * r) continue;
                const std::int32_t i = w_.label[at(x, y)];
                if (i >= 0) erase_pixel(i);
            }
    }
}

// -- Algorithm 1, lines 4-10: segments -------------------------------------------------

void TraceRun::trace_segments() noexcept {
    const double min_remaining = p_.min_remaining_px * scale_ * std::max(1.0, stats_.thread_width_px);
    int cursor = 0; // into w_.order: most confident first
    const int seg_cap = static_cast<int>(w_.segment_points.size());
    while (remaining_ > 0 && static_cast<double>(remaining_) >= min_remaining) {
        if (segment_count_ == p_.max_segments) {
            stats_.caps_hit |= cap_segments;
            break;
        }
        if (out_of_probes_ || stats_.probes >= p_.max_step_probes) {
            stats_.caps_hit |= cap_probes;
            break;
        }
        while (cursor < kept_count_) {
            const MaskPixel q = w_.pixels[static_cast<std::size_t>(w_.order[static_cast<std::size_t>(cursor)])];
            if (w_.alive[at(q.x, q.y)]) break;
            ++cursor;
        }
        if (cursor == kept_count_) break;
        const MaskPixel s = w_.pixels[static_cast<std::size_t>(w_.order[static_cast<std::size_t>(cursor)])];
        const Eigen::Vector2d start(s.x, s.y);
        total_at_segment_ = remaining_;
        std::fill(w_.cell_heading.begin(), w_.cell_heading.begin() + cells_x_ * cells_y_, kUnexplored);
        double h1 = 0.0, h2 = 0.0;
        const int na = trace_half(start, 0.0, true, false, w_.half_a, h1);
        int nb = 1;
        if (na >= 2) nb = trace_half(start, wrap_angle(h1 + kPi), false, true, w_.half_b, h2);
        else w_.half_b[0] = start;
        // Segment = reversed second half + first half (the start once).
        const int count = na + nb - 1;
        if (na >= 2 && segment_points_used_ + count <= seg_cap) {
            Segment& seg = w_.segments[static_cast<std::size_t>(segment_count_++)];
            seg.begin = segment_points_used_;
            seg.count = count;
            int k = seg.begin;
            for (int i = nb - 1; i >= 1; --i) w_.segment_points[static_cast<std::size_t>(k++)] = w_.half_b[static_cast<std::size_t>(i)];
            for (int i = 0; i < na; ++i) w_.segment_points[static_cast<std::size_t>(k++)] = w_.half_a[static_cast<std::size_t>(i)];
            seg.length = 0.0;
            for (int i = seg.begin + 1; i < seg.begin + count; ++i)
                seg.length += (w_.segment_points[static_cast<std::size_t>(i)] - w_.segment_points[static_cast<std::size_t>(i - 1)]).norm();
            segment_points_used_ += count;
            erase_along(&w_.segment_points[static_cast<std::size_t>(seg.begin)], count);
        }
        // Progress is guaranteed: the start pixel goes in any case.
        erase_disc(start, erase_r_);
    }
    stats_.segments = segment_count_;
}

// -- Algorithm 1, lines 11-15: merging, then the output trace ------------------------

Eigen::Vector2d TraceRun::end_direction(const Eigen::Vector2d* pts, int n, bool at_back) const noexcept {
    // Outward direction at one end, over end_direction_px of the path.
    const double want = p_.end_direction_px * scale_;
    const Eigen::Vector2d tip = at_back ? pts[n - 1] : pts[0];
    Eigen::Vector2d ref = tip;
    double acc = 0.0;
    for (int k = 1; k < n; ++k) {
        const Eigen::Vector2d q = at_back ? pts[n - 1 - k] : pts[k];
        acc += (q - ref).norm();
        ref = q;
        if (acc >= want) break;
    }
    const Eigen::Vector2d d = tip - ref;
    const double len = d.norm();
    return len > 1e-9 ? Eigen::Vector2d(d / len) : Eigen::Vector2d(1.0, 0.0);
}

/// Walks on from a chain end along the mask (the original threshold, before
/// erasing), one pixel at a time, re-centring on the ridge; stops where the
/// mask ends. Returns the points written.
int TraceRun::extend_end(const Eigen::Vector2d& from, Eigen::Vector2d dir, Eigen::Vector2d* out, int capacity) const noexcept {
    // On the mask where the bilinear probability reaches the threshold: a
    // pixel-neighbourhood test would walk up to a pixel past the real end.
    const double thr = p_.probability_threshold;
    const auto on_mask = [&](const Eigen::Vector2d& q) {
        const int x0 = static_cast<int>(std::floor(q.x())), y0 = static_cast<int>(std::floor(q.y()));
        if (x0 < 0 || y0 < 0 || x0 + 1 >= width_ || y0 + 1 >= height_) return false;
        const double fx = q.x() - x0, fy = q.y() - y0;
        const double v = (1.0 - fy) * ((1.0 - fx) * prob_at(x0, y0) + fx * prob_at(x0 + 1, y0)) +
                         fy * ((1.0 - fx) * prob_at(x0, y0 + 1) + fx * prob_at(x0 + 1, y0 + 1));
        return v >= thr;
    };
    const int limit = std::min(capacity, static_cast<int>(std::ceil(2.0 * steps_px_[step_count_ - 1])));
    Eigen::Vector2d p = from;
    int n = 0;
    for (int k = 0; k < std::min(limit, kMaxEndExtensionSteps); ++k) {
        Eigen::Vector2d q = p + dir;
        if (!on_mask(q)) break;
        q = centre_across(q, dir, centre_r_, false);
        const Eigen::Vector2d d = q - p;
        if (d.norm() < 1e-6) break;
        // Follow the ridge, but never turn by more than ~30 degrees a pixel.
        Eigen::Vector2d nd = d.normalized();
        if (nd.dot(dir) < 0.85) break;
        dir = (0.7 * dir + 0.3 * nd).normalized();
        out[n++] = q;
        p = q;
    }
    return n;
}

/// Loops longer than this many step vertices are not searched for a
/// crossing in their middle (a small loop has a few dozen).
constexpr int kMaxLoopVertices = 48;

/// A small loop of the thread: where the thread crosses itself and curls
/// round tighter than the steps can follow, the tracer goes straight across
/// the crossing and traces the loop as a segment of its own, whose two ends
/// lie next to the chain where it crosses. Such a segment is spliced into
/// the chain there, in the orientation that continues the chain's
/// directions on both sides (a crossing is passed straight). Returns the
/// new vertex count.
int TraceRun::splice_loops(Eigen::Vector2d* v, int nv, int vcap, const ChainTable& chains,
                           const std::array<int, kMaxSegments>& chain_len, int chain_count, int keep) noexcept {
    const double step0 = steps_px_[0];
    const double attach = 1.5 * step0 + erase_r_;
    const auto nearest = [&](const Eigen::Vector2d& q, double& dist) {
        double best = std::numeric_limits<double>::infinity(), pos = 0.0;
        for (int k = 0; k + 1 < nv; ++k) {
            const Eigen::Vector2d ab = v[k + 1] - v[k];
            const double t = std::clamp((q - v[k]).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
            const double d = (v[k] + ab * t - q).norm();
            if (d < best) {
                best = d;
                pos = k + t;
            }
        }
        dist = best;
        return pos;
    };
    const auto chain_dir = [&](int from, int to) {
        const Eigen::Vector2d d = v[std::clamp(to, 0, nv - 1)] - v[std::clamp(from, 0, nv - 1)];
        const double n = d.norm();
        return n > 1e-9 ? Eigen::Vector2d(d / n) : Eigen::Vector2d(1.0, 0.0);
    };
    // A loop may have been traced in pieces that the merge joined (the two
    // sides of a teardrop): every chain left out of the
    // thread is a candidate, its points gathered in the output buffer
    // (unused until the densification after this).
    Eigen::Vector2d* const sp = w_.out.data();
    const int sp_cap = static_cast<int>(w_.out.size());
    for (int c = 0; c < chain_count; ++c) {
        if (c == keep || nv < 3) continue;
        struct {
            int count = 0;
            double length = 0.0;
        } sg;
        for (int k = 0; k < chain_len[static_cast<std::size_t>(c)]; ++k) {
            const ChainLink l = chains[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)];
            const Segment& part = w_.segments[static_cast<std::size_t>(l.segment)];
            const Eigen::Vector2d* pp = w_.segment_points.data() + part.begin;
            for (int i = 0; i < part.count && sg.count < sp_cap; ++i) {
                const Eigen::Vector2d q = l.reversed ? pp[part.count - 1 - i] : pp[i];
                if (sg.count > 0) sg.length += (q - sp[sg.count - 1]).norm();
                sp[sg.count++] = q;
            }
        }
        if (sg.count < 3 || sg.length < 3.0 * step0) continue;
        if (!is_loop(sp[0], sp[sg.count - 1], sg.length)) continue;
        double d0 = 0.0, d1 = 0.0;
        (void)nearest(sp[0], d0);
        (void)nearest(sp[sg.count - 1], d1);
        if (d0 > attach || d1 > attach) {
            // The pieces may have been joined at the crossing instead of
            // round the loop (the smaller gap wins the merge): then the
            // loop touches the chain in its middle. Close it and open it
            // there instead. Bounded: kMaxLoopVertices x the chain's.
            if (sg.count > kMaxLoopVertices) continue;
            int at = -1;
            double best = attach;
            for (int i = 1; i + 1 < sg.count; ++i) {
                double d = 0.0;
                (void)nearest(sp[i], d);
                if (d <= best) {
                    best = d;
                    at = i;
                }
            }
            if (at < 0) continue;
            std::rotate(sp, sp + at, sp + sg.count);
        }
        const Eigen::Vector2d e0 = sp[0], e1 = sp[sg.count - 1];
        const double p0 = nearest(e0, d0), p1 = nearest(e1, d1);
#ifdef SUTUREBOX_TRACER_DEBUG
        std::fprintf(stderr, "splice cand chain %d: ends (%.1f,%.1f) %.1f px, (%.1f,%.1f) %.1f px, attach %.1f\n", c, e0.x(), e0.y(), d0, e1.x(), e1.y(), d1, attach);
#endif
        if (d0 > attach || d1 > attach) continue;
        const int k0 = static_cast<int>(std::floor(std::min(p0, p1)));
        const int k1 = static_cast<int>(std::ceil(std::max(p0, p1)));
        // Both ends at one crossing: at most a few steps of chain between them.
        double between = 0.0;
        for (int k = k0; k < k1 && k + 1 < nv; ++k) between += (v[k + 1] - v[k]).norm();
#ifdef SUTUREBOX_TRACER_DEBUG
        std::fprintf(stderr, "  between %.1f limit %.1f\n", between, 3.0 * step0 + 2.0 * attach);
#endif
        if (between > 3.0 * step0 + 2.0 * attach) continue;
        if (nv + sg.count > vcap) break;
        // Orientation: into the loop continuing the chain's direction before
        // the crossing, out of it continuing the direction after it.
        const Eigen::Vector2d d_in = chain_dir(k0 - 2, k0), d_out = chain_dir(k1, k1 + 2);
        const Eigen::Vector2d s_first = (sp[std::min(2, sg.count - 1)] - e0).normalized();
        const Eigen::Vector2d s_last = (e1 - sp[std::max(0, sg.count - 3)]).normalized();
        const double forward = angle_between(d_in, s_first) + angle_between(s_last, d_out);
        const double backward = angle_between(d_in, -s_last) + angle_between(-s_first, d_out);
        const bool reversed = backward < forward;
        // v[0..k0] + loop + v[k1..nv): the chain's shortcut across the
        // crossing (vertices strictly between) goes.
        const int keep_head = k0 + 1, tail_from = std::max(k1, keep_head);
        const int tail = nv - tail_from;
        const int shift = keep_head + sg.count - tail_from;
        if (shift > 0)
            for (int i = tail - 1; i >= 0; --i) v[tail_from + shift + i] = v[tail_from + i];
        else
            for (int i = 0; i < tail; ++i) v[tail_from + shift + i] = v[tail_from + i];
        for (int i = 0; i < sg.count; ++i) v[keep_head + i] = reversed ? sp[sg.count - 1 - i] : sp[i];
        nv = keep_head + sg.count + tail;
        ++stats_.merges;
        --stats_.dropped_segments;
    }
    return nv;
}

Status TraceRun::merge_and_output(std::span<const Eigen::Vector2d>& out) noexcept {
    const int ns = segment_count_;
    if (ns == 0) return fail(Errc::not_converged, "no thread segment could be traced");
    const Eigen::Vector2d* base = w_.segment_points.data();
    const auto seg_pts = [&](int s) { return base + w_.segments[static_cast<std::size_t>(s)].begin; };
    // Chains: chain c holds links [chain_begin[c], chain_begin[c+1]) in order.
    // Kept as small arrays and rebuilt on every merge (at most 32 x 32).
    ChainTable chains{};
    std::array<int, kMaxSegments> chain_len{};
    // A chain end that lies on the thread at a T-join (the stub's end at the
    // junction) is closed: the thread already passes there, so a piece
    // joined to it over a gap would branch off the thread (tiers-300005
    // frame 0: an arc beyond a hidden stretch was joined 85 px straight
    // ahead of a hairpin's stub instead of to the thread's end round the
    // hidden turn). It still joins an end within near_px (a corner), and
    // the rejoin leaves it alone. Bit kFrontClosed / kBackClosed per chain.
    constexpr std::uint8_t kFrontClosed = 1, kBackClosed = 2;
    std::array<std::uint8_t, kMaxSegments> closed{};
    const auto end_closed = [&](int c, bool back) {
        return (closed[static_cast<std::size_t>(c)] & (back ? kBackClosed : kFrontClosed)) != 0;
    };
    int nc = ns;
    for (int s = 0; s < ns; ++s) {
        chains[static_cast<std::size_t>(s)][0] = ChainLink{s, false};
        chain_len[static_cast<std::size_t>(s)] = 1;
    }
    // The end of link `l` that faces the chain's back (or front), and the
    // outward direction there.
    const auto link_end = [&](const ChainLink& l, bool back, Eigen::Vector2d& pt, Eigen::Vector2d& dir) {
        const Segment& sg = w_.segments[static_cast<std::size_t>(l.segment)];
        // The segment's own end that is the chain's end.
        const bool seg_back = back != l.reversed;
        pt = seg_back ? seg_pts(l.segment)[sg.count - 1] : seg_pts(l.segment)[0];
        dir = end_direction(seg_pts(l.segment), sg.count, seg_back);
    };
    const auto chain_end = [&](int c, bool back, Eigen::Vector2d& pt, Eigen::Vector2d& dir) {
        const auto& ch = chains[static_cast<std::size_t>(c)];
        link_end(back ? ch[static_cast<std::size_t>(chain_len[static_cast<std::size_t>(c)] - 1)] : ch[0], back, pt, dir);
    };
    const auto chain_length = [&](int c) {
        double length = 0.0;
        for (int k = 0; k < chain_len[static_cast<std::size_t>(c)]; ++k)
            length += w_.segments[static_cast<std::size_t>(chains[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)].segment)].length;
        return length;
    };
    // Distance from p to segment s's traced path.
    const auto distance_to_segment_path = [&](int s, const Eigen::Vector2d& p) {
        const Segment& sg = w_.segments[static_cast<std::size_t>(s)];
        const Eigen::Vector2d* sp = seg_pts(s);
        double best = sg.count == 1 ? (sp[0] - p).norm() : std::numeric_limits<double>::infinity();
        for (int q = 0; q + 1 < sg.count; ++q) best = std::min(best, geo::segment_distance(p, sp[q], sp[q + 1]));
        return best;
    };
    // Distance from p to the traced path of `n` chain links (their segments,
    // not the gaps between them).
    const auto distance_to_links = [&](const ChainLink* links, int n, const Eigen::Vector2d& p) {
        double best = std::numeric_limits<double>::infinity();
        for (int k = 0; k < n; ++k) best = std::min(best, distance_to_segment_path(links[k].segment, p));
        return best;
    };
    const double step0 = steps_px_[0];
    const double max_gap = p_.max_gap_px * scale_;
    const double max_turn = p_.max_merge_turn_deg * kDeg;
    // "Near" ends: a few steps apart, more for a wide thread (its erase
    // corridor leaves a wider gap at a corner).
    const double near_px = 3.0 * step0 + 2.0 * erase_r_;
    // The bend a join of ends `d` apart may make: max_turn, growing to a
    // hairpin for ends within half of near_px.
    const auto bend_allowed = [&](double d) {
        const double near = std::max(0.0, 1.0 - d / near_px);
        return max_turn + std::min(1.0, 2.0 * near) * (std::max(max_turn, kPi) - max_turn);
    };
    // Joins chain j to chain i: chain i oriented so its joined end is at the
    // back, then chain j oriented so its joined end is at the front; chain i
    // holds the result, chain j is removed (the last chain takes its place).
    const auto join_ends = [&](int i, bool i_back, int j, bool j_back) {
#ifdef SUTUREBOX_TRACER_DEBUG
        {
            Eigen::Vector2d pa, da, pb, db;
            chain_end(i, i_back, pa, da);
            chain_end(j, j_back, pb, db);
            std::fprintf(stderr, "join ends: chain %d %s (%.1f,%.1f) + chain %d %s (%.1f,%.1f)\n", i, i_back ? "back" : "front",
                         pa.x(), pa.y(), j, j_back ? "back" : "front", pb.x(), pb.y());
        }
#endif
        std::array<ChainLink, kMaxSegments> merged{};
        int m = 0;
        const int li = chain_len[static_cast<std::size_t>(i)], lj = chain_len[static_cast<std::size_t>(j)];
        for (int k = 0; k < li && m < kMaxSegments; ++k) {
            ChainLink l = chains[static_cast<std::size_t>(i)][static_cast<std::size_t>(i_back ? k : li - 1 - k)];
            if (!i_back) l.reversed = !l.reversed;
            merged[static_cast<std::size_t>(m++)] = l;
        }
        for (int k = 0; k < lj && m < kMaxSegments; ++k) {
            ChainLink l = chains[static_cast<std::size_t>(j)][static_cast<std::size_t>(j_back ? lj - 1 - k : k)];
            if (j_back) l.reversed = !l.reversed;
            merged[static_cast<std::size_t>(m++)] = l;
        }
        chains[static_cast<std::size_t>(i)] = merged;
        chain_len[static_cast<std::size_t>(i)] = m;
        // The merged chain's ends: i's other end at the front, j's at the back.
        closed[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>((end_closed(i, !i_back) ? kFrontClosed : 0) |
                                                                        (end_closed(j, !j_back) ? kBackClosed : 0));
        chains[static_cast<std::size_t>(j)] = chains[static_cast<std::size_t>(nc - 1)];
        chain_len[static_cast<std::size_t>(j)] = chain_len[static_cast<std::size_t>(nc - 1)];
        closed[static_cast<std::size_t>(j)] = closed[static_cast<std::size_t>(nc - 1)];
        --nc;
        ++stats_.merges;
    };
    // A chain whose two ends nearly meet (within a step and the erase
    // radius: the gap a step leaves across a crossing) is a loop that the
    // steps went round, its ends at the crossing: it takes no part in
    // T-joins, and splice_loops puts it in at the crossing, straight
    // through. T-joined by an end into the strand beside it, or taking that
    // strand's end in a T-join, it turned the thread onto the loop
    // (tiers-300013 frame 1 with the gt masks: the strand's far side was
    // left over, and the rejoin joined it across the 24 px between the
    // thread's two ends).
    const auto closed_loop = [&](int c) {
        const double length = chain_length(c);
        if (length < 3.0 * step0) return false;
        Eigen::Vector2d f, b, df, db;
        chain_end(c, false, f, df);
        chain_end(c, true, b, db);
        return (f - b).norm() <= step0 + erase_r_ && is_loop(f, b, length);
    };
    int segment_total = ns; // grows when a T-join splits a segment
    const double max_stub = 5.0 * step0;
    // Every end-end merge removes a chain and every T-join splits a segment:
    // bounded by the chain count plus the segment table's room.
    for (int round = 0; nc > 1 && round < 2 * kMaxSegments; ++round) {
        // Flags by operator[], which does not throw (set()/test() check
        // their range with an exception, in a noexcept function): every
        // index is a chain below nc <= kMaxSegments.
        std::bitset<kMaxSegments> loop_chain; // closed_loop of every chain, this round
        for (int c = 0; c < nc; ++c) loop_chain[static_cast<std::size_t>(c)] = closed_loop(c);
        double best = std::numeric_limits<double>::infinity();
        int bi = -1, bj = -1;
        bool bi_back = false, bj_back = false;
        for (int i = 0; i < nc; ++i)
            for (int j = i + 1; j < nc; ++j)
                for (int e = 0; e < 4; ++e) {
                    const bool ib = (e & 1) != 0, jb = (e & 2) != 0;
                    Eigen::Vector2d pa, da, pb, db;
                    chain_end(i, ib, pa, da);
                    chain_end(j, jb, pb, db);
                    const Eigen::Vector2d g = pb - pa;
                    const double d = g.norm();
                    if (d > max_gap) continue;
                    if (d > near_px && (end_closed(i, ib) || end_closed(j, jb))) continue;
                    // A closed loop's own ends meet where the thread crosses
                    // into it: it joins only there, at a corner's gap, or is
                    // spliced in below. Its cheapest join had run straight on
                    // across the tissue to another strand's end, and the
                    // thread ended in the loop (tiers-300003 frame 3, gt masks).
                    if (d > near_px && (loop_chain[static_cast<std::size_t>(i)] || loop_chain[static_cast<std::size_t>(j)]))
                        continue;
                    const double bend = angle_between(da, -db);
                    double ta = 0.0, tb = 0.0;
                    if (d > 1e-9) {
                        const Eigen::Vector2d gu = g / d;
                        ta = angle_between(da, gu);
                        tb = angle_between(gu, -db);
                    }
                    // Over a short gap the gap's own direction is noise, and
                    // a sharp corner of the thread (the wound makes one; a small
                    // loop the steps cut across is another) shows as a large
                    // bend between the ends: within near_px of each other the bend
                    // allowed grows to 180 degrees (a hairpin) at half that. The cost still
                    // prefers the straightest join.
                    const double wgap = std::min(1.0, d / step0);
                    const double allowed = bend_allowed(d);
                    if (bend > allowed || wgap * std::max(ta, tb) > allowed) continue;
                    // The gap dominates: two ends that nearly touch belong
                    // together even round a sharp corner (the wound makes
                    // one), far ends only when the directions agree.
                    const double turn2 = bend * bend + wgap * (ta * ta + tb * tb);
                    const double cost = (d / step0 + 0.25) * (1.0 + p_.merge_turn_weight * turn2);
                    if (cost < best) {
                        best = cost;
                        bi = i;
                        bj = j;
                        bi_back = ib;
                        bj_back = jb;
                    }
                }
        // T-joins: a chain's end touching the inside of another chain (the
        // wound, where the thread leaves the tissue next to where it went
        // in; a strand folded back on itself). The end joins there and the
        // chain continues along the other's longer side; the shorter side
        // (the stub) is split off. Only ends within near_px of the other
        // chain, and only while the segment table has room for the split.
        double tbest = std::numeric_limits<double>::infinity();
        int ti = -1, tj = -1, tlink = -1, tvert = -1;
        bool ti_back = false, t_keep_back = false;
        if (segment_total + 1 < kMaxSegments) {
            for (int i = 0; i < nc; ++i)
                for (int e = 0; e < 2 && !loop_chain[static_cast<std::size_t>(i)]; ++e) {
                    const bool ib = e != 0;
                    Eigen::Vector2d pa, da;
                    chain_end(i, ib, pa, da);
                    // A long chain may cut off a longer stub than a short
                    // one (up to 30% of its own length, at most 10 steps):
                    // what it brings outweighs the stub it drops (a tail
                    // that ends where it enters a small loop, the loop
                    // traced from the other side; tiers-300004 frame 3).
                    const double stub_limit = std::clamp(0.3 * chain_length(i), max_stub, 10.0 * step0);
                    for (int j = 0; j < nc; ++j) {
                        if (j == i || loop_chain[static_cast<std::size_t>(j)]) continue;
                        const auto& ch = chains[static_cast<std::size_t>(j)];
                        const int lj = chain_len[static_cast<std::size_t>(j)];
                        double along = 0.0;
                        const double total = chain_length(j);
                        for (int k = 0; k < lj; ++k) {
                            const ChainLink l = ch[static_cast<std::size_t>(k)];
                            const Segment& sg = w_.segments[static_cast<std::size_t>(l.segment)];
                            const Eigen::Vector2d* sp = seg_pts(l.segment);
                            const auto at_q = [&](int q) { return l.reversed ? sp[sg.count - 1 - q] : sp[q]; };
                            double seg_along = along;
                            for (int q = 1; q + 1 < sg.count; ++q) { // interior vertices of the segment
                                const Eigen::Vector2d vq = at_q(q);
                                seg_along += (vq - at_q(q - 1)).norm();
                                const double d = (vq - pa).norm();
                                if (d > near_px) continue;
                                const double front_len = seg_along, back_len = total - seg_along;
                                const bool keep_back = back_len >= front_len;
                                const double stub = std::min(front_len, back_len);
                                // A stub is short (the overlap at the wound, a fold);
                                // a longer side is a strand crossing, not a junction.
                                if (stub < 1e-9 || stub > stub_limit) continue;
                                // Direction along j from the vertex into the kept side.
                                const Eigen::Vector2d nxt = keep_back ? at_q(q + 1) : at_q(q - 1);
                                Eigen::Vector2d dj = nxt - vq;
                                if (dj.norm() < 1e-9) continue;
                                dj.normalize();
                                const double bend = angle_between(da, dj);
                                if (bend > bend_allowed(d)) continue;
                                // Dropping the stub costs like a gap of its length.
                                const double cost = (d / step0 + 0.25) * (1.0 + p_.merge_turn_weight * bend * bend) + stub / step0;
                                if (cost < tbest) {
                                    tbest = cost;
                                    ti = i;
                                    tj = j;
                                    tlink = k;
                                    tvert = q;
                                    ti_back = ib;
                                    t_keep_back = keep_back;
                                }
                            }
                            along += sg.length;
                        }
                    }
                }
        }
        // End-to-end joins first: a T-join only where no end is left to join.
        if (ti >= 0 && bi < 0) {
#ifdef SUTUREBOX_TRACER_DEBUG
            std::fprintf(stderr, "T-join: chain %d %s into chain %d link %d vertex %d, keep %s\n", ti, ti_back ? "back" : "front", tj,
                         tlink, tvert, t_keep_back ? "back" : "front");
#endif
            // Split chain tj at (tlink, tvert): the link's segment becomes two
            // segments sharing the vertex.
            auto& ch = chains[static_cast<std::size_t>(tj)];
            const int lj = chain_len[static_cast<std::size_t>(tj)];
            const ChainLink l = ch[static_cast<std::size_t>(tlink)];
            const Segment whole = w_.segments[static_cast<std::size_t>(l.segment)];
            const int qs = l.reversed ? whole.count - 1 - tvert : tvert; // vertex index in storage order
            Segment first{whole.begin, qs + 1, 0.0}, second{whole.begin + qs, whole.count - qs, 0.0};
            for (Segment* sg : {&first, &second})
                for (int r = 1; r < sg->count; ++r)
                    sg->length += (base[sg->begin + r] - base[sg->begin + r - 1]).norm();
            const int new_index = segment_total++;
            w_.segments[static_cast<std::size_t>(l.segment)] = first;
            w_.segments[static_cast<std::size_t>(new_index)] = second;
            // In chain order the link reads first then second (or, reversed,
            // second then first).
            const ChainLink la = l.reversed ? ChainLink{new_index, true} : ChainLink{l.segment, false};
            const ChainLink lb = l.reversed ? ChainLink{l.segment, true} : ChainLink{new_index, false};
            std::array<ChainLink, kMaxSegments> front{}, back{};
            int nf = 0, nb = 0;
            for (int k = 0; k < tlink; ++k) front[static_cast<std::size_t>(nf++)] = ch[static_cast<std::size_t>(k)];
            front[static_cast<std::size_t>(nf++)] = la;
            back[static_cast<std::size_t>(nb++)] = lb;
            for (int k = tlink + 1; k < lj; ++k) back[static_cast<std::size_t>(nb++)] = ch[static_cast<std::size_t>(k)];
            // The kept side, oriented to start at the junction.
            std::array<ChainLink, kMaxSegments> kept{};
            int nk = 0;
            if (t_keep_back) {
                for (int k = 0; k < nb; ++k) kept[static_cast<std::size_t>(nk++)] = back[static_cast<std::size_t>(k)];
            } else {
                for (int k = nf - 1; k >= 0; --k) {
                    ChainLink r = front[static_cast<std::size_t>(k)];
                    r.reversed = !r.reversed;
                    kept[static_cast<std::size_t>(nk++)] = r;
                }
            }
            // Chain ti with its joined end at the back, then the kept side.
            std::array<ChainLink, kMaxSegments> merged{};
            int m = 0;
            const int li = chain_len[static_cast<std::size_t>(ti)];
            for (int k = 0; k < li && m < kMaxSegments; ++k) {
                ChainLink r = chains[static_cast<std::size_t>(ti)][static_cast<std::size_t>(ti_back ? k : li - 1 - k)];
                if (!ti_back) r.reversed = !r.reversed;
                merged[static_cast<std::size_t>(m++)] = r;
            }
            // A short stub of one piece is run out and back before the kept
            // side: where the thread folds back on itself so tightly that
            // its two sides are one line (a hairpin), or dives into the
            // tissue there (the wound), the stub is thread the path passes
            // twice, once in sight.
            const int stub_links = t_keep_back ? nf : nb;
            const ChainLink stub_link = t_keep_back ? la : lb;
            bool excursion = p_.stub_excursion_max_px > 0.0 && stub_links == 1 && m + nk + 2 <= kMaxSegments &&
                             w_.segments[static_cast<std::size_t>(stub_link.segment)].length <= p_.stub_excursion_max_px * scale_;
            bool stub_on_path = false;
            if (excursion) {
                // ... unless it lies on thread the path already has (its tip and
                // its middle within the erase radius of other traced pieces):
                // then the stub is a second trace of that strand, on from a
                // crossing or round a loop the kept side runs round too, and it
                // is removed. Run out and back it put thread where there is
                // none in the other view (tiers-300018 frame 3: a stub 22 px up
                // the thread's first strand from where the loop crosses it; the
                // right image, which sees the crossing elsewhere, got a 17 px
                // spike); left as a piece of its own, its free end could join
                // across a gap (tiers-300013 frame 1). A small loop traced as
                // the stub ends on the path too, but its middle is away from
                // it: it is run round.
                const Segment& ss = w_.segments[static_cast<std::size_t>(stub_link.segment)];
                const Eigen::Vector2d* sp = seg_pts(stub_link.segment);
                const bool tip_back = t_keep_back ? la.reversed : !lb.reversed; // la ends, lb starts at the junction
                const Eigen::Vector2d tip = sp[tip_back ? ss.count - 1 : 0];
                // The vertex half way along the stub.
                int middle = 0;
                for (double along = 0.0; middle + 1 < ss.count && along < 0.5 * ss.length; ++middle)
                    along += (sp[middle + 1] - sp[middle]).norm();
                const auto on_path = [&](const Eigen::Vector2d& p) {
                    if (distance_to_links(kept.data(), nk, p) <= erase_r_) return true;
                    for (int c = 0; c < nc; ++c)
                        if (c != tj && distance_to_links(chains[static_cast<std::size_t>(c)].data(), chain_len[static_cast<std::size_t>(c)], p) <= erase_r_)
                            return true;
                    return false;
                };
                stub_on_path = on_path(tip) && on_path(sp[middle]);
                excursion = !stub_on_path;
            }
            if (excursion) {
                // Outward from the junction, then back: `la` ends at the
                // junction (reversed runs outward), `lb` starts there.
                const ChainLink out_link = t_keep_back ? ChainLink{la.segment, !la.reversed} : lb;
                const ChainLink back_link = ChainLink{out_link.segment, !out_link.reversed};
                merged[static_cast<std::size_t>(m++)] = out_link;
                merged[static_cast<std::size_t>(m++)] = back_link;
            }
            for (int k = 0; k < nk && m < kMaxSegments; ++k) merged[static_cast<std::size_t>(m++)] = kept[static_cast<std::size_t>(k)];
            chains[static_cast<std::size_t>(ti)] = merged;
            chain_len[static_cast<std::size_t>(ti)] = m;
            // The merged chain ends where ti's other end and tj's kept side
            // end; the stub replaces chain tj, closed at the junction.
            const bool tj_front_closed = end_closed(tj, false), tj_back_closed = end_closed(tj, true);
            closed[static_cast<std::size_t>(ti)] = static_cast<std::uint8_t>(
                (end_closed(ti, !ti_back) ? kFrontClosed : 0) |
                ((t_keep_back ? tj_back_closed : tj_front_closed) ? kBackClosed : 0));
            if (excursion || stub_on_path) {
                // The stub is in the thread: chain tj goes (the last takes its place).
                ch = chains[static_cast<std::size_t>(nc - 1)];
                chain_len[static_cast<std::size_t>(tj)] = chain_len[static_cast<std::size_t>(nc - 1)];
                closed[static_cast<std::size_t>(tj)] = closed[static_cast<std::size_t>(nc - 1)];
                --nc;
                if (excursion) ++stats_.stub_excursions;
                if (stub_on_path) ++stats_.stubs_on_path;
            } else if (t_keep_back) {
                ch = front;
                chain_len[static_cast<std::size_t>(tj)] = nf;
                closed[static_cast<std::size_t>(tj)] = static_cast<std::uint8_t>((tj_front_closed ? kFrontClosed : 0) | kBackClosed);
            } else {
                ch = back;
                chain_len[static_cast<std::size_t>(tj)] = nb;
                closed[static_cast<std::size_t>(tj)] = static_cast<std::uint8_t>(kFrontClosed | (tj_back_closed ? kBackClosed : 0));
            }
            ++stats_.merges;
            continue;
        }
        if (bi < 0) break;
        join_ends(bi, bi_back, bj, bj_back);
    }
    // The thread is the chain with the most traced length.
    int keep = 0;
    double keep_len = -1.0;
    for (int c = 0; c < nc; ++c) {
        const double len = chain_length(c);
        if (len > keep_len) {
            keep_len = len;
            keep = c;
        }
    }
    // A short piece at an end of the thread, joined to it across a gap
    // longer than itself at a turn, is more likely a speck than thread: a
    // one-step scrap of a small loop or a hairpin's tip, a false detection
    // on the pad's edge (tiers-300012 frame 1, tiers-300003 frame 2). Joined, it
    // draws the thread's end out over empty tissue, where the model can
    // only be wrong. It is dropped (repeatedly, at both ends). Where the
    // join runs straight on, the piece is the thread seen beyond an
    // occluder and stays.
    if (p_.trim_gap_ratio > 0.0) {
        const double min_turn = p_.trim_min_turn_deg * kDeg;
        auto& ch = chains[static_cast<std::size_t>(keep)];
        int& n = chain_len[static_cast<std::size_t>(keep)];
        for (int e = 0; e < 2; ++e) {
            const bool back = e == 1;
            while (n > 1) {
                const ChainLink piece = back ? ch[static_cast<std::size_t>(n - 1)] : ch[0];
                const ChainLink next = back ? ch[static_cast<std::size_t>(n - 2)] : ch[1];
                // The join: from next's end (outwards dn) across the gap to
                // the piece's near end (outwards dp).
                Eigen::Vector2d pn, dn, pp, dp;
                link_end(next, back, pn, dn);
                link_end(piece, !back, pp, dp);
                const double gap = (pp - pn).norm();
                const double length = w_.segments[static_cast<std::size_t>(piece.segment)].length;
                if (!(length < p_.trim_gap_ratio * gap)) break; // also a T-join's split (no gap)
                const Eigen::Vector2d gu = (pp - pn) / gap;
                const double turn = std::max({angle_between(dn, -dp), angle_between(dn, gu), angle_between(gu, -dp)});
                if (!(turn > min_turn)) break;
#ifdef SUTUREBOX_TRACER_DEBUG
                std::fprintf(stderr, "trim: segment %d (%.1f px) joined across %.1f px at %.0f deg\n", piece.segment, length, gap,
                             turn / kDeg);
#endif
                if (!back)
                    for (int k = 0; k + 1 < n; ++k) ch[static_cast<std::size_t>(k)] = ch[static_cast<std::size_t>(k + 1)];
                --n;
                // The new end was a join: open.
                closed[static_cast<std::size_t>(keep)] &= static_cast<std::uint8_t>(back ? ~kBackClosed : ~kFrontClosed);
                // The piece becomes a chain of its own (there is room: every
                // join removed one), left out like any other.
                chains[static_cast<std::size_t>(nc)][0] = ChainLink{piece.segment, false};
                chain_len[static_cast<std::size_t>(nc)] = 1;
                closed[static_cast<std::size_t>(nc)] = 0;
                ++nc;
                ++stats_.trimmed_pieces;
            }
        }
    }
    // Pieces the merge could not join at a plausible bend, but which lie
    // next to an end of the thread: the thread went on out of sight (under
    // an occluder, over the pad's edge) and came back round a turn the gap
    // hides, or round a sharp corner whose apex the detector missed. Joined
    // nearest first, at any bend; only pieces long enough not to be
    // specks of false detection, and not loops (closed pieces are spliced
    // in where the thread crosses itself, below).
    if (p_.rejoin_max_gap_px > 0.0) {
        const double rejoin_gap = p_.rejoin_max_gap_px * scale_;
        const double rejoin_len = p_.rejoin_min_length_px * scale_;
        const auto distance_to_chain = [&](int c, const Eigen::Vector2d& p) {
            return distance_to_links(chains[static_cast<std::size_t>(c)].data(), chain_len[static_cast<std::size_t>(c)], p);
        };
        // A join is plausible when the two ends are each other's nearest
        // approach: a false detection crossing near the thread's end (a
        // dark line on the tissue) comes closer to it in its middle than at
        // its ends. Each test walks two chains: at most kMaxRejoinTests.
        const double slack = step0;
        std::bitset<4 * kMaxSegments> refused; // bit 4 j + e: candidate found implausible (operator[]: no throw)
        for (int tests = 0; nc > 1 && tests < kMaxRejoinTests; ++tests) {
            double best = std::numeric_limits<double>::infinity();
            int bj = -1, be = 0;
            for (int j = 0; j < nc; ++j) {
                if (j == keep || chain_length(j) < rejoin_len) continue;
                Eigen::Vector2d f, b, df, dbk;
                chain_end(j, false, f, df);
                chain_end(j, true, b, dbk);
                if (is_loop(f, b, chain_length(j))) continue; // splice_loops places it
                for (int e = 0; e < 4; ++e) {
                    if (refused[static_cast<std::size_t>(4 * j + e)]) continue;
                    if (end_closed(keep, (e & 1) != 0) || end_closed(j, (e & 2) != 0)) continue;
                    Eigen::Vector2d pa, da, pb, db;
                    chain_end(keep, (e & 1) != 0, pa, da);
                    chain_end(j, (e & 2) != 0, pb, db);
                    const double d = (pb - pa).norm();
                    if (d <= rejoin_gap && d < best) {
                        best = d;
                        bj = j;
                        be = e;
                    }
                }
            }
            if (bj < 0) break;
            const bool bk_back = (be & 1) != 0, bj_back = (be & 2) != 0;
            Eigen::Vector2d pa, da, pb, db;
            chain_end(keep, bk_back, pa, da);
            chain_end(bj, bj_back, pb, db);
            if (best > distance_to_chain(bj, pa) + slack || best > distance_to_chain(keep, pb) + slack) {
                refused[static_cast<std::size_t>(4 * bj + be)] = true;
                continue;
            }
            const int last = nc - 1;
#ifdef SUTUREBOX_TRACER_DEBUG
            std::fprintf(stderr, "rejoin:\n");
#endif
            join_ends(keep, bk_back, bj, bj_back);
            if (keep == last) keep = bj; // join_ends moved the last chain into bj's place
            refused.reset();             // the chains were renumbered
            ++stats_.rejoined_pieces;
        }
    }
    stats_.dropped_segments = nc - 1; // pieces left out of the thread
#ifdef SUTUREBOX_TRACER_DEBUG
    // Developer aid (cmake -DSUTUREBOX_TRACER_DEBUG=ON): the segments and chains on stderr.
    {
        for (int sg = 0; sg < ns; ++sg) {
            const Segment& g = w_.segments[static_cast<std::size_t>(sg)];
            const Eigen::Vector2d a = seg_pts(sg)[0], b = seg_pts(sg)[g.count - 1];
            std::fprintf(stderr, "seg %d: %d pts len %.1f (%.1f,%.1f)-(%.1f,%.1f):", sg, g.count, g.length, a.x(), a.y(), b.x(), b.y());
            for (int k = 0; k < g.count; ++k) std::fprintf(stderr, " %.1f,%.1f", seg_pts(sg)[k].x(), seg_pts(sg)[k].y());
            std::fprintf(stderr, "\n");
        }
        std::fprintf(stderr, "chains %d keep %d len %d\n", nc, keep, chain_len[static_cast<std::size_t>(keep)]);
        for (int c = 0; c < nc; ++c) {
            std::fprintf(stderr, " chain %d:", c);
            for (int k = 0; k < chain_len[static_cast<std::size_t>(c)]; ++k) {
                const ChainLink l = chains[static_cast<std::size_t>(c)][static_cast<std::size_t>(k)];
                std::fprintf(stderr, " %d%s", l.segment, l.reversed ? "r" : "");
            }
            std::fprintf(stderr, "\n");
        }
    }
#endif
    // Chain vertices, with the two ends extended along the mask.
    const int vcap = static_cast<int>(w_.chain_points.size());
    int nv = 0;
    Eigen::Vector2d* v = w_.chain_points.data();
    // Reserve room at the front for the head extension: write it after.
    std::array<Eigen::Vector2d, kMaxEndExtensionSteps> head{};
    {
        const auto& ch = chains[static_cast<std::size_t>(keep)];
        for (int k = 0; k < chain_len[static_cast<std::size_t>(keep)]; ++k) {
            const ChainLink l = ch[static_cast<std::size_t>(k)];
            const Segment& sg = w_.segments[static_cast<std::size_t>(l.segment)];
            const Eigen::Vector2d* sp = seg_pts(l.segment);
            for (int i = 0; i < sg.count && nv < vcap; ++i) {
                const Eigen::Vector2d q = l.reversed ? sp[sg.count - 1 - i] : sp[i];
                if (nv > 0 && (q - v[nv - 1]).norm() < 1e-9) continue;
                if (nv > 0 && k > 0 && i == 0) stats_.gap_px += (q - v[nv - 1]).norm();
                v[nv++] = q;
            }
        }
    }
    nv = splice_loops(v, nv, vcap, chains, chain_len, nc, keep);
    int nh = 0;
    if (nv >= 2) {
        const Eigen::Vector2d dh = end_direction(v, nv, false);
        nh = extend_end(v[0], dh, head.data(), kMaxEndExtensionSteps);
        const Eigen::Vector2d dt = end_direction(v, nv, true);
        nv += extend_end(v[nv - 1], dt, v + nv, std::min(kMaxEndExtensionSteps, vcap - nv));
    }
    // Densify at output_spacing_px and centre each point on the ridge.
    Eigen::Vector2d* o = w_.out.data();
    int no = 0;
    const double spacing = p_.output_spacing_px;
    const auto emit = [&](const Eigen::Vector2d& q, const Eigen::Vector2d& dir) {
        if (no == kMaxTracePoints) {
            stats_.caps_hit |= cap_trace_points;
            return;
        }
        o[no++] = centre_across(q, dir, centre_r_, false);
    };
    // The head extension, outermost first.
    for (int i = nh - 1; i >= 0 && no < kMaxTracePoints; --i) o[no++] = head[static_cast<std::size_t>(i)];
    double carry = 0.0;
    for (int k = 0; k + 1 < nv; ++k) {
        const Eigen::Vector2d a = v[k], b = v[k + 1];
        const double len = (b - a).norm();
        if (len < 1e-9) continue;
        const Eigen::Vector2d dir = (b - a) / len;
        double s = carry;
        for (; s < len; s += spacing) emit(a + dir * s, dir);
        carry = s - len;
    }
    if (nv >= 1 && no < kMaxTracePoints) o[no++] = v[nv - 1];
    // Drop consecutive duplicates the centring may have made.
    int kept = 0;
    for (int i = 0; i < no; ++i) {
        if (kept > 0 && (o[i] - o[kept - 1]).squaredNorm() < 1e-6) continue;
        o[kept++] = o[i];
    }
    no = kept;
    double length = 0.0;
    for (int i = 1; i < no; ++i) length += (o[i] - o[i - 1]).norm();
    stats_.length_px = length;
    if (no < 2) return fail(Errc::not_converged, "the traced thread is shorter than two points");
    out = std::span<const Eigen::Vector2d>(o, static_cast<std::size_t>(no));
    return {};
}

void TraceRun::clear() noexcept {
    // Only the pixels this run touched: the cost is bounded by the mask, not the image.
    for (int i = 0; i < pixel_count_; ++i) {
        const MaskPixel q = w_.pixels[static_cast<std::size_t>(i)];
        w_.label[at(q.x, q.y)] = -1;
        w_.alive[at(q.x, q.y)] = 0;
        for (int yy = std::max(0, q.y - support_r_); yy <= std::min(height_ - 1, q.y + support_r_); ++yy)
            for (int xx = std::max(0, q.x - support_r_); xx <= std::min(width_ - 1, q.x + support_r_); ++xx)
                w_.support[at(xx, yy)] = 0;
    }
}

} // namespace

Result<Trace> ThreadTracer::trace(ImageView probability) noexcept {
    if (probability.empty() || probability.format != PixelFormat::gray8)
        return fail(Errc::invalid_argument, "tracer input must be a gray8 probability map");
    if (probability.width > ws_->cap_width || probability.height > ws_->cap_height)
        return fail(Errc::invalid_argument, "probability map is larger than the tracer was created for");
    // The buffers are indexed with the image's own width.
    if (static_cast<std::size_t>(probability.width) * probability.height > ws_->alive.size())
        return fail(Errc::invalid_argument, "probability map is larger than the tracer was created for");
    Trace result;
    TraceRun run(params_, *ws_, probability, result.stats);
    Status s = run.threshold_and_prune();
    if (s) {
        run.trace_segments();
        s = run.merge_and_output(result.points);
    }
    run.clear();
    if (!s) return fail(s.error().code, s.error().reason);
    return result;
}

} // namespace sb::trace
