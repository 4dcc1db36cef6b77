// `suturebox run --replay SEQ`: the replay board; see replay_run.hpp.
#include "replay_run.hpp"

#include <algorithm>
#include <cmath>
#include <memory>
#include <optional>

#include "control_box.hpp"
#include "suturebox/camera/replay_camera.hpp"
#include "suturebox/hal/dry_run_link.hpp"
#include "suturebox/hal/fakes.hpp"
#include "suturebox/io/sequence.hpp"
#include "suturebox/operator/operator_console.hpp"

namespace sb::app {

namespace {

/// The recording's part of a session: the dry-run arm's journal written
/// between ticks, the recorded truth (if any) for the run log, the end of
/// the recording.
class ReplayHooks final : public SessionHooks {
public:
    ReplayHooks(ControlBox& box, camera::ReplayStereoCamera& camera, const SequenceReader& reader,
                hal::DryRunRobotLink& link, hal::Timestamp loop_start, std::FILE* commands_log, ReplayOutcome& o) noexcept
        : box_(box), camera_(camera), reader_(reader), link_(link), loop_start_(loop_start), log_(commands_log), o_(o) {}

    bool before_tick(std::uint64_t, hal::Timestamp, std::string&) override { return true; }

    void after_tick(hal::Timestamp) override {
        hal::DryRunRobotLink::Command c;
        while (link_.take(c)) {
            ++o_.commands_logged;
            if (!log_) continue;
            const hal::Pose& p = c.goal;
            std::fprintf(log_, "%.3f,%s,%.4f,%.4f,%.4f,%.6f,%.6f,%.6f,%.6f,%s\n",
                         static_cast<double>(c.at.ns - loop_start_.ns) * 1e-9, c.jaw ? "jaw" : "servo_cp",
                         p.position.x(), p.position.y(), p.position.z(), p.orientation.w(), p.orientation.x(),
                         p.orientation.y(), p.orientation.z(), c.jaw ? std::to_string(c.jaw_rad).c_str() : "");
        }
    }

    BoardTruth truth(const tail::ModelSamples*) override {
        // The recording's own truth, where it has one (a simulated
        // recording's gt_tail_length), of the frame shown last.
        BoardTruth b;
        const std::size_t shown = camera_.frames_delivered();
        if (shown > 0) {
            const SequenceFrame& f = reader_.frame(shown - 1);
            if (f.gt_tail_length) b.true_tail_mm = *f.gt_tail_length;
        }
        return b;
    }

    bool exhausted(std::string& why) override {
        if (box_.perception().counters().frames_end_of_stream == 0) return false;
        why = "the recording ended";
        return true;
    }

private:
    ControlBox& box_;
    camera::ReplayStereoCamera& camera_;
    const SequenceReader& reader_;
    hal::DryRunRobotLink& link_;
    hal::Timestamp loop_start_;
    std::FILE* log_;
    ReplayOutcome& o_;
};

} // namespace

Eigen::AlignedBox3d dry_run_reach() {
    return Eigen::AlignedBox3d(Eigen::Vector3d(-160.0, -110.0, 3.0), Eigen::Vector3d(160.0, 110.0, 170.0));
}

Eigen::Vector3d default_dry_run_start() { return Eigen::Vector3d(0.0, 40.0, 100.0); }

ReplayOutcome run_replay(const ReplaySetup& setup) {
    ReplayOutcome o;
    auto reader = SequenceReader::open(setup.sequence);
    if (!reader) {
        o.error = reader.error().message();
        return o;
    }
    const SequenceDescription& d = reader->description();
    o.frames_in_recording = reader->frame_count();
    if (!d.T_world_camera) {
        o.error = reader->sequence_file() +
                  ": T_world_camera: absent; a replay needs the camera's pose in the arm's frame (world z up)";
        return o;
    }
    if (d.units != LengthUnit::mm) {
        o.error = reader->sequence_file() + ": units: " + std::string(to_string(d.units)) +
                  "; the control box works in mm, and a replay does not rescale a recording";
        return o;
    }
    if (!dry_run_reach().contains(setup.arm_start.position)) {
        o.error = "--arm-start: outside the dry-run arm's reach (x -160..160, y -110..110, z 3..170 mm)";
        return o;
    }
    const StereoRectification& rect = reader->calibration().rectification;
    auto stereo = RectifiedStereo::from_projections(rect.P1, rect.P2);
    if (!stereo) {
        o.error = reader->sequence_file() + ": the rectified projections are unusable: " + stereo.error().reason;
        return o;
    }
    // The perception period: the recording's frame period unless asked.
    int period_ms = setup.period_ms;
    if (period_ms <= 0) {
        const std::int64_t nominal =
            o.frames_in_recording >= 2
                ? (reader->frame(o.frames_in_recording - 1).t_ns - reader->frame(0).t_ns) /
                      static_cast<std::int64_t>(o.frames_in_recording - 1)
                : 100'000'000;
        period_ms = static_cast<int>(std::clamp<std::int64_t>((nominal + 500'000) / 1'000'000, 10, 1000));
    }
    o.period_ms = period_ms;

    // The replay board. Its clock starts at the first frame's time, and
    // each frame is due at its recorded time on it: the models carry the
    // recording's times, and the loop waits for a frame as for a camera.
    hal::LockstepClock clock(hal::Timestamp{reader->frame(0).t_ns});
    std::string why;
    auto camera = camera::ReplayStereoCamera::open(setup.sequence, clock, /*real_time=*/true, why);
    if (!camera) {
        o.error = why.empty() ? camera.error().reason : why;
        return o;
    }
    hal::DryRunRobotLink link(setup.arm_start);
    hal::FakeWatchdog watchdog; // no watchdog to kick: the kicks are counted
    Board board;
    board.clock = &clock;
    board.lockstep = &clock;
    board.camera = camera->get();
    board.link = &link;
    board.watchdog = &watchdog;
    board.stereo = *stereo;
    board.width = reader->width();
    board.height = reader->height();
    board.T_world_left = Eigen::Isometry3d(*d.T_world_camera);
    board.workspace = dry_run_reach();
    board.needle_region = default_needle_region();
    ControlBoxSettings cs;
    cs.period_ms = period_ms;
    cs.full_batches = setup.full_batches;
    cs.rig = setup.rig;
    cs.tracer = setup.tracer;
    cs.tracking = setup.tracking;
    cs.detector = setup.detector;
    std::unique_ptr<ControlBox> box = ControlBox::create(board, cs, why);
    if (!box) {
        o.error = setup.sequence + ": " + why;
        return o;
    }

    o.ran = true;
    if (setup.progress) {
        const Eigen::Vector3d& p = setup.arm_start.position;
        std::fprintf(setup.progress,
                     "replay %s: %zu frames at %d ms behind the camera; the arm a DRY RUN from (%.1f, %.1f, %.1f) mm: "
                     "its commands are computed and logged, never sent; %s\n",
                     setup.sequence.c_str(), o.frames_in_recording, period_ms, p.x(), p.y(), p.z(),
                     setup.held                                     ? "HELD: no operator start is taken"
                     : setup.start_at_once                          ? "the operator's start at 0 s (--start)"
                     : setup.console && setup.console->interactive() ? "the operator's start from the terminal"
                                                                     : "the operator's start from stdin");
        std::fflush(setup.progress);
    }
    if (setup.commands_log) std::fprintf(setup.commands_log, "t_s,command,x,y,z,qw,qx,qy,qz,jaw_rad\n");
    ReplayHooks hooks(*box, **camera, *reader, link, clock.now(), setup.commands_log, o);
    SessionSetup ss;
    ss.max_seconds = setup.max_seconds;
    ss.start_at_once = setup.start_at_once;
    ss.held = setup.held;
    ss.console = setup.console;
    ss.progress = setup.progress;
    ss.run_log = setup.run_log;
    const SessionEnd end = run_session(*box, hooks, ss);
    hooks.after_tick(clock.now()); // what the last tick journaled

    const tail::TailShorteningMachine& machine = box->machine();
    const perception::PerceptionCounters& pk = box->perception().counters();
    o.failure = end.failure;
    o.ended_because = end.ended_because;
    o.started = end.started;
    o.held = setup.held;
    o.arm_state = hal::to_string(box->fast().last_state.operating_state);
    o.cycle_heap_allocations = end.cycle_heap_allocations;
    o.first_allocating_tick_s = static_cast<double>(end.first_allocating_tick_ns) * 1e-9;
    o.frames_replayed = (*camera)->frames_delivered();
    o.corrupt_frames = (*camera)->corrupt_frames();
    if (o.corrupt_frames > 0) o.corrupt_frame_why = (*camera)->describe_corrupt_frame();
    o.models = pk.models_delivered;
    o.lost = pk.lost;
    o.final_state = tail::to_string(machine.state());
    o.safety_fault = rt::to_string(box->supervisor().latched().fault);
    o.goals_sent = box->fast().sent;
    o.holds_sent = box->fast().held;
    o.refused = box->fast().refused;
    o.servo_commands = link.servo_commands();
    o.servo_refused = link.servo_refused();
    o.heartbeats = link.heartbeats();
    o.transport_sends = hal::DryRunRobotLink::transport_sends();
    o.journal_lost = link.journal_lost();
    for (int i = 0; i < machine.transition_count(); ++i) {
        const tail::Transition& tr = machine.transition(i);
        char line[320];
        std::snprintf(line, sizeof line, "%.2f s %s -> %s: %s", static_cast<double>(tr.at.ns - end.loop_start.ns) * 1e-9,
                      tail::to_string(tr.from), tail::to_string(tr.to), tr.reason);
        o.transitions.emplace_back(line);
    }
    return o;
}

} // namespace sb::app
