#pragma once
// Physics of the simulated suture thread: a nearly inextensible, lightly
// stiff rod under gravity, resting and sliding with friction on the phantom
// and the table, resting on itself where it crosses, threaded through the
// wound (a frictional slider) and held at its needle end by the gripper.
//
// Model (why each choice, in short; details in thread_physics.cpp):
//  * Nodes are material points, `rest_segment_length()` apart; node 0 is
//    the needle end. A renderer may attach patterns to node indices.
//  * Substepped XPBD (Macklin et al., "Small steps in physics simulation"),
//    1.5 ms substeps: implicit, so stable for any stiffness; position-based
//    contact and friction cost O(nodes) per substep.
//  * Stretch is solved *directly*: Newton on the chain's tridiagonal system
//    (up to two iterations per substep; the wound is a fixed virtual point
//    that splits its segment, or pins a node when a half would be shorter
//    than L/10). Why: one Gauss-Seidel sweep per substep lets a 500-node
//    chain stretch by many per cent under load, and the direct solve's
//    multipliers are the tensions that decide whether the wound slips.
//    Newton overshoots sideways on a taut, kinked chain (its transverse
//    waves cross many segments per substep), so each iteration is line
//    searched on the worst constraint error and, if no step helps, two
//    Gauss-Seidel sweeps do that substep instead (stretch_fallbacks()).
//  * Bending is a linear (discrete Laplacian) constraint; its system is a
//    constant pentadiagonal matrix, factorised once and solved directly each
//    substep, so EI means what it says instead of depending on iterations.
//    It is off at the two nodes next to the wound (the thread turns sharply
//    into the tissue there).
//  * Contacts: node spheres (and segment midpoints where a segment bridges
//    the pad's edge) against the pad box (top and side walls) and the
//    table; segment-segment capsules for self contact, from a Verlet pair
//    list built with a uniform-grid hash and rebuilt only when something
//    moved more than half its margin. Coulomb friction in position form.
//    Free nodes move at most 0.4 diameters per substep, so nothing passes
//    through the thread between two contact checks (binds only in fast
//    free fall).
//  * The wound is a material coordinate s pinned to the wound point. A
//    tail pulled (the tail side's tension above the needle side's by more
//    than wound_static_force) slips it by what brings the jump back to the
//    friction limit (wound_kinetic_force while slipping). The needle side
//    is drawn out only before the solve, kinematically: when the straight
//    distance from the anchor to the wound exceeds what the needle side
//    can span below the holding force (the arm is far stronger than the
//    holding force), the wound slips to that distance plus a small slack;
//    and whenever the needle side is that taut it is laid on its chord
//    with the slack as a 2% sag. Why: a thread at the 5 mN holding force
//    (~40x the weight of its needle side) is straight, and Newton on a
//    nearly straight chain is nearly singular (its constraint directions
//    carry no lateral correction): it threw the chain sideways, and its
//    multipliers slipped the wound on steps the line search then rejected
//    (seen in the tail-shortening trials: needle sides 7-17% too long with
//    15-30 mm kinks in the air, a tail drawn from 94 to 18 mm). While laid,
//    the needle side's reported tension is not a measured one.
//
// Units are the world's: mm, s, g (forces in g*mm/s^2 = 1e-6 N).
// Deterministic: single-threaded, fixed loop orders, no address-dependent
// order, so the same inputs give the same trajectory bit for bit.
// No heap: every buffer is a member array sized by kThreadMaxNodes. The
// object is ~200 kB: make it once (static or std::make_unique) at start-up.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include <Eigen/Core>

#include "suturebox/core/result.hpp"
#include "suturebox/sim/world.hpp"

namespace sb::sim {

inline constexpr std::size_t kThreadMaxNodes = 512;
/// Self-contact candidate pairs kept in the Verlet list; more are dropped
/// (counted by contact_pairs_dropped()).
inline constexpr std::size_t kThreadMaxContactPairs = 4096;

/// Physical and numerical parameters. Defaults: a 2-0 braided absorbable
/// suture (Polysorb-like) on a silicone pad.
struct ThreadParams {
    double length_mm = 250.0;   ///< 100..400 (the paper's 10-40 cm)
    double diameter_mm = 0.38;  ///< 0.35..0.40 (USP 2-0)
    /// Target node spacing; the actual one is length/(nodes-1) <= this.
    /// At most 1 mm; 40 cm at 0.8 mm needs 501 of the 512 nodes.
    double spacing_mm = 0.8;
    double density_g_mm3 = 1.5e-3;     ///< polyglycolic acid, ~1.5 g/cm^3
    double stretch_stiffness = 5.0e8;  ///< EA in g*mm/s^2 (500 N): "nearly inextensible"
    /// EI in g*mm^3/s^2 (1e-9 N*m^2): a braided suture is limp; friction
    /// then holds tail curves of radius >~ 1 cm on the pad.
    double bending_stiffness = 1.0e3;
    double surface_friction_static = 0.8;  ///< thread on silicone / table
    double surface_friction_kinetic = 0.6;
    double self_friction_static = 0.3;     ///< thread on thread
    double self_friction_kinetic = 0.2;
    double damping_per_s = 1.0;  ///< velocity decay rate (air drag, internal losses)
    /// XPBD substep (1e-5 .. 2e-3). 1.5 ms: the 40 cm thread pulled at
    /// 20 mm/s keeps its length within 0.6% and runs ~23x real time on
    /// the reference machine (1 ms: 0.14%, ~19x, below issue 3's 20x).
    double substep_s = 1.5e-3;
    bool wound_enabled = true;   ///< false: a free thread held by the gripper
    /// Tension difference across the wound below which the thread does not
    /// slide (static), and the friction while it slides (kinetic), g*mm/s^2.
    double wound_static_force = 5.0e3;   ///< 5 mN (7x the weight of 40 cm of thread)
    double wound_kinetic_force = 4.0e3;  ///< 4 mN
};

struct ThreadResetOptions {
    /// Wound material coordinate (mm from the needle end). Negative: the
    /// material point of the reset thread closest to the wound point.
    double wound_coordinate = -1.0;
    /// Initial velocity of every free node (tests throw the thread with it).
    Eigen::Vector3d initial_velocity = Eigen::Vector3d::Zero();
};

class ThreadPhysics {
public:
    ThreadPhysics() = default;

    /// Checks and stores the parameters and the phantom. Errors:
    /// invalid_argument (a parameter out of its documented range, the wound
    /// outside the pad), capacity_exceeded (length/spacing needs more than
    /// kThreadMaxNodes nodes). Leaves the thread un-reset (not_ready).
    Status configure(const ThreadParams& params, const Phantom& phantom) noexcept;

    /// Lays the thread along `polyline` (from the needle end), resampled so
    /// consecutive nodes are exactly one rest segment apart (chords, so the
    /// start state satisfies the stretch constraints). The polyline must be
    /// long enough for that (invalid_argument otherwise), must not be more
    /// than 1 mm inside the pad or the table, and, with the wound enabled,
    /// must pass within 3 mm of the wound at the wound coordinate. The
    /// anchor starts at node 0.
    Status reset(std::span<const Eigen::Vector3d> polyline, const ThreadResetOptions& options = {}) noexcept;

    /// Advances `dt` seconds (0 < dt <= 1) while the anchor (node 0, the
    /// gripper) moves linearly from its last position to `anchor_target`.
    /// Errors: not_ready before configure/reset, invalid_argument for a bad
    /// dt or a non-finite target; the state is unchanged on error.
    Status step(double dt, const Eigen::Vector3d& anchor_target) noexcept;

    /// Steps `duration_s` (0 < d <= 60) with the anchor held where it is.
    Status settle(double duration_s) noexcept;

    // ---- ground truth -------------------------------------------------
    bool ready() const noexcept { return ready_; }
    std::size_t node_count() const noexcept { return n_; }
    /// Centre line: node positions, node 0 the needle end.
    std::span<const Eigen::Vector3d> nodes() const noexcept { return {x_.data(), n_}; }
    double rest_segment_length() const noexcept { return seg_len_; }
    double total_length() const noexcept { return params_.length_mm; }
    /// Current length of the node polyline (rest length + stretch).
    double polyline_length() const noexcept;
    /// False with the wound disabled or once the tail end has been pulled
    /// through it; the tail is then 0.
    bool wound_engaged() const noexcept { return wound_engaged_; }
    /// Where the centre line is pinned: Phantom::wound_world() raised by the
    /// thread radius (the centre of a thread lying on the skin).
    Eigen::Vector3d wound_point() const noexcept { return wound_; }
    /// Material coordinate (mm from node 0) of the thread point in the wound.
    double wound_coordinate() const noexcept { return s_wound_; }
    /// total length - wound coordinate (0 when the wound is not engaged).
    double tail_length() const noexcept { return wound_engaged_ ? params_.length_mm - s_wound_ : 0.0; }
    /// Position of material coordinate s (clamped to [0, length]).
    Eigen::Vector3d material_point(double s) const noexcept;
    Eigen::Vector3d anchor() const noexcept { return anchor_; }
    double time() const noexcept { return time_; }
    std::uint64_t substep_count() const noexcept { return substeps_; }
    /// Tensions (g*mm/s^2) on either side of the wound in the last substep.
    double wound_needle_tension() const noexcept { return tension_needle_; }
    double wound_tail_tension() const noexcept { return tension_tail_; }
    /// Largest tension of any segment in the last substep.
    double max_tension() const noexcept { return tension_max_; }
    std::size_t contact_pairs() const noexcept { return pair_count_; }
    std::uint64_t contact_pairs_dropped() const noexcept { return pairs_dropped_; }
    std::uint64_t pair_list_rebuilds() const noexcept { return rebuilds_; }
    /// Substeps whose Newton stretch solve was rejected for Gauss-Seidel.
    std::uint64_t stretch_fallbacks() const noexcept { return gs_fallbacks_; }
    const ThreadParams& params() const noexcept { return params_; }
    const Phantom& phantom() const noexcept { return phantom_; }
    /// FNV-1a over the bytes of every position and velocity and the wound
    /// coordinate: equal hashes = identical trajectories, for determinism checks.
    std::uint64_t state_hash() const noexcept;

private:
    struct Pair {
        std::uint16_t i;
        std::uint16_t j;
    };

    void substep(const Eigen::Vector3d& anchor_pos) noexcept;
    void factor_bending() noexcept;
    void solve_bending() noexcept;
    static constexpr int kStretchIterations = 2;
    /// Worst constraint error (in segments) after which no second Newton
    /// iteration is done: 1e-3 L over 500 segments is < 0.1 % of the length.
    static constexpr double kStretchTolerance = 1e-3;
    /// One Newton iteration; false when it only slipped the wound (to be
    /// solved again) or was rejected.
    bool solve_stretch_and_wound(bool first, bool may_resolve) noexcept;
    void update_wound(double jump, double limit, double gain) noexcept;
    void pre_slip_wound() noexcept;
    static constexpr int kLineSearchTries = 4;
    void solve_stretch_gauss_seidel() noexcept;
    static constexpr int kGaussSeidelSweeps = 2;
    void rebuild_pairs() noexcept;
    void solve_self_contact() noexcept;
    void solve_surfaces() noexcept;
    /// Pushes point p = (1-b) x_i + b x_j out along n by `depth` and applies
    /// Coulomb friction to its tangential motion during the substep.
    void contact_response(std::size_t i, std::size_t j, double b, const Eigen::Vector3d& n, double depth, double mu_s,
                          double mu_k) noexcept;
    int wound_segment() const noexcept;

    ThreadParams params_{};
    Phantom phantom_{};
    bool configured_ = false;
    bool ready_ = false;

    // Derived constants.
    std::size_t n_ = 0;
    double seg_len_ = 1.0;
    double radius_ = 0.19;
    double node_mass_ = 1.0;
    double inv_mass_ = 1.0;
    double h_ = 1e-3;
    double cos_yaw_ = 1.0, sin_yaw_ = 0.0;
    double v_max_ = 1.0;
    double margin_ = 0.3;
    double cell_ = 1.0;
    std::size_t self_skip_ = 2;

    // State.
    std::array<Eigen::Vector3d, kThreadMaxNodes> x_{};
    std::array<Eigen::Vector3d, kThreadMaxNodes> x_prev_{};
    std::array<Eigen::Vector3d, kThreadMaxNodes> v_{};
    std::array<double, kThreadMaxNodes> w_{};
    Eigen::Vector3d anchor_ = Eigen::Vector3d::Zero();
    Eigen::Vector3d wound_ = Eigen::Vector3d::Zero();
    double s_wound_ = 0.0;
    bool wound_engaged_ = false;
    bool wound_sliding_ = false;
    int wound_k_ = -1;       ///< wound segment during the current substep
    int pinned_node_ = -1;   ///< node pinned at the wound in this solve (short half), or -1
    Eigen::Vector3d pin_pos_ = Eigen::Vector3d::Zero();
    double wound_dir_ = 1.0; ///< +1: slipping towards the needle side
    bool stretch_rejected_ = false;
    double last_stretch_error_ = 0.0;
    std::uint64_t gs_fallbacks_ = 0;
    std::array<Eigen::Vector3d, kThreadMaxNodes> x_save_{};   ///< stick point of the wound's friction spring
    double time_ = 0.0;
    std::uint64_t substeps_ = 0;
    double tension_needle_ = 0.0, tension_tail_ = 0.0, tension_max_ = 0.0;

    // Stretch solver scratch: n_ constraints at most (n_-1 segments, one split by the wound).
    std::array<Eigen::Vector3d, kThreadMaxNodes + 1> sdir_{};
    std::array<double, kThreadMaxNodes + 1> sc_{}, sdiag_{}, soff_{}, sl_{}, srest_{}, slam_{};
    std::array<int, kThreadMaxNodes + 1> sa_{}, sb_{};

    // Bending: banded LDL^T of the constant pentadiagonal system.
    std::array<double, kThreadMaxNodes> bd_{}, bdinv_{}, bl1_{}, bl2_{};
    std::array<Eigen::Vector3d, kThreadMaxNodes> blam_{};
    std::array<std::uint8_t, kThreadMaxNodes> bactive_{};
    int bending_wound_k_ = -2;  ///< wound segment the factorisation was built for
    double bend_alpha_tilde_ = 0.0;
    double bend_h_ = 0.0; ///< substep the factorisation was built for

    // Self contact: grid hash (counting sort into buckets) and Verlet pairs.
    static constexpr std::size_t kBuckets = 2048;
    std::array<std::uint32_t, kBuckets + 1> bucket_start_{};
    std::array<std::uint16_t, kThreadMaxNodes> bucket_items_{};
    std::array<std::uint16_t, kThreadMaxNodes> seg_bucket_{};
    std::array<Eigen::Vector3d, kThreadMaxNodes> mids_{};
    std::array<std::array<std::int64_t, 3>, kThreadMaxNodes> cells_{};
    std::array<Eigen::Vector3d, kThreadMaxNodes> x_ref_{};  ///< positions at the last rebuild
    std::array<Pair, kThreadMaxContactPairs> pairs_{};
    std::size_t pair_count_ = 0;
    std::uint64_t pairs_dropped_ = 0;
    std::uint64_t rebuilds_ = 0;
    double max_disp2_ = 0.0;
    bool pairs_valid_ = false;
};

} // namespace sb::sim
