"""The hand-written mutants of the safety-critical code that the test suite
must kill (tests/mutation/check-mutants.py applies each to a scratch copy,
rebuilds and runs CTest). Each is a fault a careless edit could make and a
test must catch:

    name     what the mutant is, in a few words
    file     the source file, from the repository root
    find     text that occurs exactly once in the file
    replace  what it becomes
    targets  the test binaries to rebuild
    tests    the CTest entries to run (a regular expression for ctest -R)

A mutant whose `find` no longer occurs exactly once fails the check: the
list must follow the code.
"""

RUNTIME = ["test_runtime"]
RUNTIME_TESTS = "^test_runtime:"
HAL = ["test_hal"]
HAL_TESTS = "^test_hal:"
SUPERVISOR = "src/runtime/safety_supervisor.cpp"
FAST_GROUP = "src/runtime/fast_group.cpp"
LOOP = "src/runtime/fixed_rate_loop.cpp"
PROTOCOL = "hal/src/can/dvrk_protocol.cpp"
LINK = "hal/src/can/dvrk_can_link.cpp"
WATCHDOG = "hal/src/linux_watchdog.cpp"
LINK_LOCK = "hal/src/link_lock.cpp"
TRANSPORT = "hal/src/can/socketcan_transport.cpp"
THRESHOLD = "src/detection/threshold_detector.cpp"

MUTANTS = [
    # -- the supervisor's latches ------------------------------------------
    dict(name="the arm-heartbeat latch deleted", file=SUPERVISOR,
         find="    if (now - heard_at > limits_.arm_heartbeat_timeout_ns) {\n"
              "        latch(Fault::arm_heartbeat_lost,",
         replace="    if (false && now - heard_at > limits_.arm_heartbeat_timeout_ns) {\n        latch(Fault::arm_heartbeat_lost,",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the heartbeat timeout one tick early (>= for >)", file=SUPERVISOR,
         find="now - heard_at > limits_.arm_heartbeat_timeout_ns",
         replace="now - heard_at >= limits_.arm_heartbeat_timeout_ns",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the stale-pose latch deleted", file=SUPERVISOR,
         find="> limits_.arm_pose_timeout_ns) {\n        latch(",
         replace="> limits_.arm_pose_timeout_ns && false) {\n        latch(",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the arm's FAULT state not latched", file=SUPERVISOR,
         find="if (state.operating_state == hal::OperatingState::fault) {\n        latch(",
         replace="if (false) {\n        latch(",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="a bus-off link not latched", file=SUPERVISOR,
         find="if (state.bus_off) {\n        latch(",
         replace="if (false) {\n        latch(",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the last fault overwrites the first", file=SUPERVISOR,
         find="    if (!latched_code_.compare_exchange_strong(expected, -1, std::memory_order_acq_rel)) return;",
         replace="    (void)expected;\n    latched_code_.store(-1, std::memory_order_release);",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="commands accepted while stopped", file=SUPERVISOR,
         find="    if (stopped()) return false;\n    if (!goal.position.allFinite()",
         replace="    if (!goal.position.allFinite()",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="a command accepted before any measured pose", file=SUPERVISOR,
         find="    if (!have_measured_) {\n        latch(Fault::command_without_pose,",
         replace="    if (false) {\n        latch(Fault::command_without_pose,",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the step limit not checked", file=SUPERVISOR,
         find="    if (step > limits_.max_step) {",
         replace="    if (false) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the speed limit not checked", file=SUPERVISOR,
         find="if (dt > 0.0 && step / dt > limits_.max_speed) {",
         replace="if (dt > 0.0 && step / dt > limits_.max_speed && false) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="one failed camera frame fewer tolerated (>= for >)", file=SUPERVISOR,
         find="if (++bad_frames_ > limits_.max_bad_frames)",
         replace="if (++bad_frames_ >= limits_.max_bad_frames)",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="a good camera frame does not reset the count", file=SUPERVISOR,
         find="    if (status == hal::FrameStatus::ok) {\n        bad_frames_ = 0;",
         replace="    if (status == hal::FrameStatus::ok) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the perception timeout not checked", file=SUPERVISOR,
         find="> limits_.perception_timeout_ns)\n        latch(",
         replace="> limits_.perception_timeout_ns && false)\n        latch(",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="checkpoints out of order accepted", file=SUPERVISOR,
         find=" || limits_.checkpoints[next_checkpoint_] != id) {",
         replace=" || (limits_.checkpoints[next_checkpoint_] != id && false)) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="late checkpoints accepted", file=SUPERVISOR,
         find="if (now - deadline_ > limits_.checkpoint_window_ns) {",
         replace="if (false) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    # -- the fast group ------------------------------------------------------
    dict(name="the watchdog kicked after a failed cycle", file=FAST_GROUP,
         find="    if (s.end_cycle(now) && c_.watchdog) {",
         replace="    s.end_cycle(now);\n    if (c_.watchdog) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the stop's reaction not done while stopped", file=FAST_GROUP,
         find="    if (reaction != StopReaction::none) {\n        react(reaction, c_.clock->now());\n",
         replace="    if (reaction != StopReaction::none) {\n",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the host heartbeat sent while the stop disables the arm", file=FAST_GROUP,
         find="    if (s.heartbeat_withheld()) {",
         replace="    if (false) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="a disable not repeated for an arm that has not confirmed it", file=FAST_GROUP,
         find="c_.last_state.last_message_at > c_.requested_at;",
         replace="true;",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    # -- the stop's reaction and the reset (supervisor) ----------------------
    dict(name="a hold streamed with no measured pose", file=SUPERVISOR,
         find="const bool hold_ok = have_measured_ && ",
         replace="const bool hold_ok = ",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="a hold streamed to a pose outside the workspace", file=SUPERVISOR,
         find=" &&\n                             limits_.workspace.contains(last_measured_.position);",
         replace=";",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="a link fault held, not disabled, once its condition cleared", file=SUPERVISOR,
         find="if (leaves_arm_untrusted(latched().fault) || must_disable) {",
         replace="if ((false && leaves_arm_untrusted(latched().fault)) || must_disable) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="no disable after the hold's time", file=SUPERVISOR,
         find="if (must_disable || now - reaction_since_ >= limits_.disable_after_ns) {",
         replace="if (must_disable) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the e-stop not latched", file=SUPERVISOR,
         find="if (state == hal::EStopState::pressed) latch(",
         replace="if (false) latch(",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the reset taken with the e-stop pressed", file=SUPERVISOR,
         find="    if (estop_wired_ && estop_ != hal::EStopState::released)\n        return fail(",
         replace="    if (false)\n        return fail(",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the arm enabled while a stop is latched", file=SUPERVISOR,
         find="    if (stopped()) {\n        enables_refused_.fetch_add(1, std::memory_order_acq_rel);\n        return false;\n    }\n",
         replace="",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the reset taken with the arm silent", file=SUPERVISOR,
         find="    if (arm_untrusted_ != nullptr) return fail(Errc::not_ready, arm_untrusted_);\n",
         replace="",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="a refused command not reported as a task error", file=FAST_GROUP,
         find="    // error, which the supervisor latches.\n    return sent;",
         replace="    // error, which the supervisor latches.\n    (void)sent;\n    return {};",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    # -- the loop's counters -------------------------------------------------
    dict(name="the slip counter off by one", file=LOOP,
         find="group.stats.slips += current - group.next;",
         replace="group.stats.slips += current - group.next - 1;",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="stale activations run late in a burst, not skipped", file=LOOP,
         find="    if (now < deadline_of(g, group.next + 1)) return true;",
         replace="    if (now >= deadline_of(g, 0)) return true;",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the overrun counter never drains", file=LOOP,
         find="        } else if (st.leak > 0) {\n            --st.leak;",
         replace="        } else if (st.leak > 0) {",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="the overrun limit reported on every overrun", file=LOOP,
         find="if (!st.leak_tripped && sink_)",
         replace="if (sink_)",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    dict(name="a task error not reported", file=LOOP,
         find="if (sink_) sink_->on_loop_fault(group.spec.name, slot.spec.name, \"task error\", t1);",
         replace="(void)t1;",
         targets=RUNTIME, tests=RUNTIME_TESTS),
    # -- the CAN link: CRC and sequence ---------------------------------------
    dict(name="the CRC not checked", file=PROTOCOL,
         find="bool sealed(const canfd_frame& f) noexcept { return get_u16(f.data + f.len - 2) == ",
         replace="bool sealed(const canfd_frame& f) noexcept { return true || get_u16(f.data + f.len - 2) == ",
         targets=HAL, tests=HAL_TESTS),
    dict(name="the CRC does not cover the identifier", file=PROTOCOL,
         find="    for (int i = 0; i < 4; ++i) step(static_cast<std::uint8_t>(id >> (8 * i)));\n",
         replace="    (void)id;\n",
         targets=HAL, tests=HAL_TESTS),
    dict(name="sequence gaps not counted", file=LINK,
         find="    if (have_status_ && s.sequence != next_status_sequence_)\n        state_.messages_dropped +=",
         replace="    if (false)\n        state_.messages_dropped +=",
         targets=HAL, tests=HAL_TESTS),
    dict(name="sequence gaps counted one short", file=LINK,
         find="static_cast<std::uint16_t>(s.sequence - next_status_sequence_);",
         replace="static_cast<std::uint16_t>(s.sequence - next_status_sequence_ - 1);",
         targets=HAL, tests=HAL_TESTS),
    dict(name="a corrupt frame applied", file=LINK,
         find="            if (!decoded) ++counters_.corrupt_frames;\n            return decoded.has_value();",
         replace="            if (!decoded) ++counters_.corrupt_frames;\n            return true || decoded.has_value();",
         targets=HAL, tests=HAL_TESTS),
    # -- the link lock: two instances never drive one arm -----------------------
    dict(name="the link lock never taken (flock skipped)", file=LINK_LOCK,
         find="        locked = ::flock(fd, LOCK_EX | LOCK_NB);",
         replace="        locked = 0;",
         targets=HAL, tests=HAL_TESTS),
    dict(name="the link lock not taken by the transport's open", file=TRANSPORT,
         find="    auto lock = LinkLock::acquire(interface, lock_dir, why);\n    if (!lock) return Unexpected<Error>{lock.error()};",
         replace="    LinkLock unlocked;\n    auto* lock = &unlocked;\n    (void)lock_dir;",
         targets=HAL, tests=HAL_TESTS),
    # -- the watchdog driver ---------------------------------------------------
    dict(name="arm does not kick", file=WATCHDOG,
         find="    if (device_.keepalive(fd_) != 0) {\n        error_ = path_ + \": WDIOC_KEEPALIVE failed: \"",
         replace="    if (false) {\n        error_ = path_ + \": WDIOC_KEEPALIVE failed: \"",
         targets=HAL, tests=HAL_TESTS),
    dict(name="the timeout rounded down to whole seconds", file=WATCHDOG,
         find="static_cast<int>((timeout_ns + 999'999'999) / 1'000'000'000);",
         replace="static_cast<int>(timeout_ns / 1'000'000'000);",
         targets=HAL, tests=HAL_TESTS),
    dict(name="disarm closes without the magic character", file=WATCHDOG,
         find="    const bool magic = device_.write_magic(fd_) == 1;",
         replace="    const bool magic = true;",
         targets=HAL, tests=HAL_TESTS),
    dict(name="a kick after disarm reaches the device", file=WATCHDOG,
         find="    if (fd_ < 0) return fail(Errc::not_ready, \"the watchdog is not armed\");",
         replace="",
         targets=HAL, tests=HAL_TESTS),
    # -- the threshold detector's tracking mode --------------------------------
    # Both keep detect_along's argument checks, so that only a test of what
    # tracking mode writes can tell them from the real one.
    dict(name="tracking mode checks its arguments and writes nothing", file=THRESHOLD,
         find="                                       const DetectionView& out) noexcept {\n    return detect_full(rgb, out);",
         replace="                                       const DetectionView& out) noexcept {\n"
                 "    const auto fits = [&](const ImageView& v) { return !v.empty() && v.width == width_ && v.height == height_; };\n"
                 "    if (!fits(rgb) || !fits(out.probability) || !fits(out.observed)) return fail(Errc::invalid_argument, \"mutant\");\n"
                 "    return {};",
         targets=["test_threshold_detector"], tests="^test_threshold_detector:"),
    dict(name="tracking mode writes the probability but not the observed map", file=THRESHOLD,
         find="                                       const DetectionView& out) noexcept {\n    return detect_full(rgb, out);",
         replace="                                       const DetectionView& out) noexcept {\n"
                 "    if (out.observed.empty() || out.observed.width != width_ || out.observed.height != height_)\n"
                 "        return fail(Errc::invalid_argument, \"mutant\");\n"
                 "    return hsv_.detect(rgb, out.probability);",
         targets=["test_threshold_detector"], tests="^test_threshold_detector:"),
]
