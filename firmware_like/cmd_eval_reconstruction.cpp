// `suturebox eval reconstruction` and `suturebox eval tracking`: score 3D
// thread models (result.yml) against the ground truth of their sequences, per
// tier and overall, in the layout of the paper's Table II
// (docs/reconstruction.md, "Evaluation").
//
//   eval reconstruction|tracking SEQ --result RESULT.yml [SEQ --result RESULT.yml ...]
//                       --json FILE [--overlays DIR] [--allow-missing]
//
// Every SEQ is followed by the result computed on it; several pairs are
// scored into one table. The figures are in reconstruction_metrics.hpp.
// `eval tracking` is the same command (one implementation, EvalMode says
// what differs) that also reports the tracker's per-frame states (the result
// frames' `tracking` and `tracking_reason` keys); `eval reconstruction`'s
// output and JSON do not mention them.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "cli_args.hpp"
#include "suturebox/io/file_access.hpp"
#include "commands.hpp"
#include "reconstruction_metrics.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/io/pnm.hpp"
#include "suturebox/io/result_file.hpp"
#include "suturebox/io/sequence.hpp"

namespace sb::app {

namespace {

namespace fs = std::filesystem;

/// What differs between the two commands that share this file.
struct EvalMode {
    const char* who;         ///< message prefix, "suturebox eval reconstruction"
    const char* heading;     ///< the summary line's first words
    const char* json_format; ///< the JSON's `format`
    bool tracking;           ///< report the tracker's states
};

constexpr EvalMode kReconstruction{"suturebox eval reconstruction", "3D reconstruction",
                                   "suturebox-eval-reconstruction", false};
constexpr EvalMode kTracking{"suturebox eval tracking", "3D tracking", "suturebox-eval-tracking", true};

void print_usage(std::FILE* out, const EvalMode& mode) {
    const int indent = static_cast<int>(std::strlen("usage: ") + std::strlen(mode.who) + 1);
    std::fprintf(out,
                 "usage: %s SEQ --result RESULT.yml [SEQ --result RESULT.yml ...]\n"
                 "%*s--json FILE [--overlays DIR] [--allow-missing]\n",
                 mode.who, indent, "");
    std::fprintf(out,
                 "  Scores the 3D thread models of RESULT.yml against the ground truth of SEQ, per tier\n"
                 "  (the frames' `tier` key) and overall, in the layout of the paper's Table II: mean and\n"
                 "  max reprojection error (curve points projected into both rectified images, distance\n"
                 "  to the nearest gt mask pixel), gt coverage (gt mask pixels within 2 px of the\n"
                 "  projected polyline), 3D centre-line error against gt_curve (model -> gt and\n"
                 "  gt -> model), length error, and the frames rejected (ok: 0, or no result).\n"
                 "  Give one `SEQ --result RESULT.yml` pair per sequence; all pairs go into one table.\n");
    if (mode.tracking)
        std::fprintf(out,
                     "  Also the tracker's states (the result frames' `tracking` key: init, tracked, reinit,\n"
                     "  lost): the frames in each state, and every reinit and lost frame with its\n"
                     "  `tracking_reason`, printed under the table and in the JSON's `tracking` object.\n");
    std::fprintf(out,
                 "  --json FILE      the same figures as JSON (groups tier1..tier4, overall; per frame%s)\n"
                 "  --overlays DIR   for every scored frame DIR/<seq>-<index>_L.ppm and _R.ppm: the\n"
                 "                   rectified image, gt mask tinted yellow, the reprojected curve\n"
                 "                   coloured blue (head, t=0) -> green -> red (t=1); tools/pnm2png.py\n"
                 "                   converts them to PNG\n"
                 "  --allow-missing  a sequence frame without a result frame counts as rejected (by\n"
                 "                   default the result must have exactly the sequence's frames)\n"
                 "  Exit 0 when scored, 2 for bad usage or bad/mismatched input files.\n",
                 mode.tracking ? "; tracking" : "");
}

int usage(const EvalMode& mode) {
    print_usage(stderr, mode);
    return kExitBadInput;
}

int fail(const EvalMode& mode, const std::string& message) {
    std::fprintf(stderr, "%s: %s\n", mode.who, message.c_str());
    return kExitBadInput;
}

/// One SEQ --result RESULT.yml pair, loaded and matched.
struct Pair {
    std::string seq_dir;
    std::string result_path;
    std::string name; ///< overlay file prefix
    std::optional<SequenceReader> seq;
    ResultFile result;
    std::optional<RectifiedStereo> stereo;
    std::vector<const ResultFrame*> result_of; ///< per sequence frame; null: no result
    double result_scale = 1.0;                 ///< result units -> sequence units
    double report_scale = 1.0;                 ///< sequence units -> report units
};

/// What the JSON's per-frame list says about one frame.
struct FrameRecord {
    std::size_t pair = 0;
    int index = 0;
    int tier = 0;
    const char* status = "scored"; ///< scored, rejected, no_result
    eval::FrameScore score;
    double scale = 1.0; ///< sequence units -> report units
};

std::string json_string(const std::string& s) {
    std::string out = "\"";
    for (const char ch : s) {
        const auto c = static_cast<unsigned char>(ch);
        if (c == '"' || c == '\\') {
            out += '\\';
            out += ch;
        } else if (c < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out += buf;
        } else {
            out += ch;
        }
    }
    return out + "\"";
}

/// A number for JSON: null where undefined.
std::string num(double v) {
    if (!std::isfinite(v)) return "null";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.9g", v);
    return buf;
}

std::string group_json(const eval::GroupScore& g, double to_mm, const std::string& pad) {
    std::ostringstream o;
    const std::string in = pad + "  ";
    o << "{\n"
      << in << "\"frames\": " << g.frames << ", \"scored\": " << g.scored << ", \"rejected\": " << g.rejected
      << ", \"rejected_fraction\": " << num(g.rejected_fraction()) << ",\n"
      << in << "\"reprojection\": {\"mean_px\": " << num(g.reprojection_mean_px())
      << ", \"max_px\": " << num(g.reprojection_max()) << ", \"points\": " << g.reprojection_points
      << ", \"points_behind_camera\": " << g.points_behind_camera << ", \"images\": " << g.images_scored
      << ", \"images_without_mask\": " << g.images_without_mask
      << ", \"images_with_empty_mask\": " << g.images_with_empty_mask << "},\n"
      << in << "\"coverage\": {\"fraction\": " << num(g.coverage()) << ", \"gt_pixels\": " << g.gt_pixels
      << ", \"gt_pixels_covered\": " << g.gt_pixels_covered << "},\n"
      << in << "\"centre_line\": {\"frames\": " << g.curve_frames
      << ", \"frames_without_gt_curve\": " << g.frames_without_gt_curve
      << ", \"model_to_gt_mean\": " << num(g.model_to_gt_mean())
      << ", \"model_to_gt_max\": " << num(g.model_to_gt_max_value())
      << ", \"gt_to_model_mean\": " << num(g.gt_to_model_mean())
      << ", \"gt_to_model_max\": " << num(g.gt_to_model_max_value())
      << ", \"model_to_gt_mean_mm\": " << num(to_mm * g.model_to_gt_mean())
      << ", \"model_to_gt_max_mm\": " << num(to_mm * g.model_to_gt_max_value())
      << ", \"gt_to_model_mean_mm\": " << num(to_mm * g.gt_to_model_mean())
      << ", \"gt_to_model_max_mm\": " << num(to_mm * g.gt_to_model_max_value()) << "},\n"
      << in << "\"length\": {\"frames\": " << g.curve_frames << ", \"abs_error_mean\": " << num(g.length_abs_mean())
      << ", \"abs_error_max\": " << num(g.length_abs_max_value())
      << ", \"abs_error_mean_mm\": " << num(to_mm * g.length_abs_mean())
      << ", \"abs_error_max_mm\": " << num(to_mm * g.length_abs_max_value())
      << ", \"rel_error_mean\": " << num(g.length_rel_mean())
      << ", \"rel_error_max\": " << num(g.length_rel_max_value()) << "}\n"
      << pad << "}";
    return o.str();
}

std::string frame_json(const FrameRecord& r, double to_mm) {
    std::ostringstream o;
    o << "{\"pair\": " << r.pair << ", \"index\": " << r.index << ", \"tier\": " << r.tier << ", \"status\": \""
      << r.status << "\"";
    if (std::string(r.status) == "scored") {
        const eval::FrameScore& s = r.score;
        const double k = r.scale * to_mm;
        const bool c = s.has_gt_curve;
        o << ", \"reprojection_mean_px\": " << num(s.reprojection_mean_px())
          << ", \"reprojection_max_px\": " << num(s.reprojection_points ? s.reprojection_max_px : NAN)
          << ", \"reprojection_points\": " << s.reprojection_points << ", \"coverage\": " << num(s.coverage())
          << ", \"gt_pixels\": " << s.gt_pixels << ", \"gt_pixels_covered\": " << s.gt_pixels_covered
          << ", \"model_to_gt_mean_mm\": " << num(c ? k * s.model_to_gt_sum / static_cast<double>(s.model_points) : NAN)
          << ", \"model_to_gt_max_mm\": " << num(c ? k * s.model_to_gt_max : NAN)
          << ", \"gt_to_model_mean_mm\": " << num(c ? k * s.gt_to_model_sum / static_cast<double>(s.gt_points) : NAN)
          << ", \"length_error_mm\": " << num(c ? k * std::abs(s.model_length - s.gt_length) : NAN);
    }
    o << "}";
    return o.str();
}

/// One table cell: "-" where the group has no data.
std::string cell(double v, const char* fmt) {
    if (!std::isfinite(v)) return "-";
    char buf[32];
    std::snprintf(buf, sizeof buf, fmt, v);
    return buf;
}

void print_table(const eval::TierTable& t, double to_mm) {
    constexpr std::size_t kOrder[] = {1, 2, 3, 4, 0};
    auto row = [&](const char* label, auto value, const char* fmt) {
        std::printf("%-26s", label);
        for (std::size_t k : kOrder) std::printf(" | %9s", cell(value(t.groups[k]), fmt).c_str());
        std::printf("\n");
    };
    std::printf("%-26s |    Tier 1 |    Tier 2 |    Tier 3 |    Tier 4 |   Overall\n", "");
    row("Mean reproj. err. (px)", [](const eval::GroupScore& g) { return g.reprojection_mean_px(); }, "%.2f");
    row("Max reproj. err. (px)", [](const eval::GroupScore& g) { return g.reprojection_max(); }, "%.2f");
    row("GT coverage (%)", [](const eval::GroupScore& g) { return 100.0 * g.coverage(); }, "%.1f");
    row("3D error mean (mm)", [&](const eval::GroupScore& g) { return to_mm * g.model_to_gt_mean(); }, "%.3f");
    row("3D error max (mm)", [&](const eval::GroupScore& g) { return to_mm * g.model_to_gt_max_value(); }, "%.3f");
    row("3D gt->model mean (mm)", [&](const eval::GroupScore& g) { return to_mm * g.gt_to_model_mean(); }, "%.3f");
    row("Length error (mm)", [&](const eval::GroupScore& g) { return to_mm * g.length_abs_mean(); }, "%.2f");
    row("Length error (%)", [](const eval::GroupScore& g) { return 100.0 * g.length_rel_mean(); }, "%.2f");
    std::printf("%-26s", "Rejected (frames)");
    for (std::size_t k : kOrder) {
        const eval::GroupScore& g = t.groups[k];
        char buf[32];
        if (g.frames == 0) std::snprintf(buf, sizeof buf, "-");
        else std::snprintf(buf, sizeof buf, "%d/%d", g.rejected, g.frames);
        std::printf(" | %9s", buf);
    }
    std::printf("\n");
}

/// Loads one pair and matches its result frames to the sequence's frames.
int load_pair(const EvalMode& mode, Pair& p, bool allow_missing) {
    auto seq = SequenceReader::open(p.seq_dir);
    if (!seq) return fail(mode, seq.error().message());
    p.seq.emplace(std::move(*seq));
    const SequenceReader& s = *p.seq;
    auto result = read_result_file(p.result_path);
    if (!result) return fail(mode, result.error().message());
    p.result = std::move(*result);
    const auto& rect = s.calibration().rectification;
    auto stereo = RectifiedStereo::from_projections(rect.P1, rect.P2);
    if (!stereo)
        return fail(mode, s.directory() + "/" + s.description().calibration + ": rectified projections P1/P2: " +
                    stereo.error().reason);
    p.stereo.emplace(*stereo);
    p.result_scale = length_scale(p.result.units, s.description().units);

    p.result_of.assign(s.frame_count(), nullptr);
    std::map<int, std::size_t> position; // sequence frame index -> position
    for (std::size_t i = 0; i < s.frame_count(); ++i) position[s.frame(i).index] = i;
    const std::size_t n = p.result.frames.size();
    for (std::size_t k = 0; k < n; ++k) {
        const ResultFrame& rf = p.result.frames[k];
        const std::string where = p.result_path + ": frames[" + std::to_string(k) + "]: index " + std::to_string(rf.index);
        if (allow_missing) {
            const auto it = position.find(rf.index);
            if (it == position.end()) return fail(mode, where + " is not a frame of " + s.sequence_file());
            p.result_of[it->second] = &rf;
            continue;
        }
        if (k >= s.frame_count())
            return fail(mode, where + ": the result has " + std::to_string(n) + " frames but " + s.sequence_file() +
                        " has " + std::to_string(s.frame_count()));
        if (rf.index != s.frame(k).index)
            return fail(mode, where + ", but frame " + std::to_string(k) + " of " + s.sequence_file() + " has index " +
                        std::to_string(s.frame(k).index));
        p.result_of[k] = &rf;
    }
    if (!allow_missing && n < s.frame_count())
        return fail(mode, p.result_path + ": the result has " + std::to_string(n) + " frames but " + s.sequence_file() +
                    " has " + std::to_string(s.frame_count()) + ": no result for frame index " +
                    std::to_string(s.frame(n).index) + " (--allow-missing counts such frames as rejected)");
    return kExitOk;
}

/// Copies a rectified image into an RGB buffer for an overlay.
void to_rgb(const ImageBuffer& src, ImageBuffer& dst) {
    const std::uint8_t* in = src.data();
    std::uint8_t* out = dst.data();
    const std::size_t pixels = static_cast<std::size_t>(src.width()) * static_cast<std::size_t>(src.height());
    if (src.format() == PixelFormat::rgb8) {
        std::copy(in, in + 3 * pixels, out);
        return;
    }
    for (std::size_t i = 0; i < pixels; ++i) out[3 * i] = out[3 * i + 1] = out[3 * i + 2] = in[i];
}


/// The tracker's states over every frame of the table (EvalMode::tracking).
struct TrackingSummary {
    struct Event {
        std::size_t pair = 0;
        int index = 0;
        std::string state, reason;
    };
    /// Frames per state: the tracker's four first, any other value after them
    /// in the order it first appears.
    std::vector<std::pair<std::string, int>> states{{"init", 0}, {"tracked", 0}, {"reinit", 0}, {"lost", 0}};
    int without_state = 0; ///< frames whose result frame has no `tracking` key, or that have no result frame
    std::vector<Event> events; ///< every reinit and lost frame, in table order

    void add(std::size_t pair, int index, const ResultFrame* rf) {
        if (rf == nullptr || rf->tracking.empty()) {
            ++without_state;
            return;
        }
        auto it = std::find_if(states.begin(), states.end(), [&](const auto& s) { return s.first == rf->tracking; });
        if (it == states.end()) it = states.insert(states.end(), {rf->tracking, 0});
        ++it->second;
        if (rf->tracking == "reinit" || rf->tracking == "lost") events.push_back({pair, index, rf->tracking, rf->tracking_reason});
    }
    bool recorded() const {
        return std::any_of(states.begin(), states.end(), [](const auto& s) { return s.second > 0; });
    }
};

void print_tracking(const TrackingSummary& t, const std::vector<Pair>& pairs) {
    if (!t.recorded()) {
        std::printf("tracking: no tracking states were recorded (no result frame has a `tracking` key)\n");
        return;
    }
    std::printf("tracking states:");
    for (std::size_t k = 0; k < t.states.size(); ++k)
        std::printf("%s %s %d", k ? "," : "", t.states[k].first.c_str(), t.states[k].second);
    std::printf("; frames without a state: %d; reinit/lost events: %zu\n", t.without_state, t.events.size());
    for (const TrackingSummary::Event& e : t.events)
        std::printf("  %-6s  %s frame %6d  %s\n", e.state.c_str(), pairs[e.pair].name.c_str(), e.index,
                    e.reason.empty() ? "(no reason recorded)" : e.reason.c_str());
}

std::string tracking_json(const TrackingSummary& t, const std::vector<Pair>& pairs) {
    std::ostringstream o;
    o << "{\n    \"states\": {";
    for (std::size_t k = 0; k < t.states.size(); ++k)
        o << (k ? ", " : "") << json_string(t.states[k].first) << ": " << t.states[k].second;
    o << "},\n    \"frames_without_state\": " << t.without_state << ",\n    \"events\": [";
    for (std::size_t k = 0; k < t.events.size(); ++k) {
        const TrackingSummary::Event& e = t.events[k];
        o << (k ? "," : "") << "\n      {\"pair\": " << e.pair << ", \"sequence\": " << json_string(pairs[e.pair].seq_dir)
          << ", \"index\": " << e.index << ", \"state\": " << json_string(e.state)
          << ", \"reason\": " << json_string(e.reason) << "}";
    }
    o << (t.events.empty() ? "" : "\n    ") << "]\n  }";
    return o.str();
}

int run_eval_results(const Args& args_in, const EvalMode& mode) {
    Args args = args_in;
    if (take_flag(args, "--help")) {
        print_usage(stdout, mode);
        return kExitOk;
    }
    bool bad = false;
    const auto json_path = take_option(args, "--json", bad);
    const auto overlay_dir = take_option(args, "--overlays", bad);
    const bool allow_missing = take_flag(args, "--allow-missing");
    if (bad || !json_path) return usage(mode);
    std::vector<Pair> pairs;
    for (std::size_t i = 0; i < args.size(); i += 3) {
        if (args[i].rfind("--", 0) == 0) {
            std::fprintf(stderr, "%s: expected SEQ, got '%s'\n", mode.who, args[i].c_str());
            return usage(mode);
        }
        if (i + 2 >= args.size() || args[i + 1] != "--result") {
            std::fprintf(stderr, "%s: SEQ '%s' needs its --result RESULT.yml after it\n", mode.who, args[i].c_str());
            return usage(mode);
        }
        Pair p;
        p.seq_dir = args[i];
        p.result_path = args[i + 2];
        pairs.push_back(std::move(p));
    }
    if (pairs.empty()) return usage(mode);

    // Load and check everything before any work: a bad file stops the run.
    for (Pair& p : pairs)
        if (const int rc = load_pair(mode, p, allow_missing); rc != kExitOk) return rc;
    // One report unit: the sequences' common unit, else mm.
    LengthUnit report_unit = pairs.front().seq->description().units;
    for (const Pair& p : pairs)
        if (p.seq->description().units != report_unit) report_unit = LengthUnit::mm;
    const double to_mm = length_scale(report_unit, LengthUnit::mm);
    // Overlay names: the sequence folder's name, made unique by position where two share one.
    std::map<std::string, int> name_count;
    for (Pair& p : pairs) {
        p.report_scale = length_scale(p.seq->description().units, report_unit);
        p.name = fs::path(p.seq_dir).lexically_normal().filename().string();
        if (p.name.empty() || p.name == ".") p.name = fs::path(p.seq_dir).lexically_normal().parent_path().filename().string();
        if (p.name.empty() || p.name == "." || p.name == "..") p.name = "seq";
        ++name_count[p.name];
    }
    for (std::size_t k = 0; k < pairs.size(); ++k)
        if (name_count[pairs[k].name] > 1) pairs[k].name += "-p" + std::to_string(k + 1);
    // The overlays are an output folder (file_access.hpp): built beside DIR
    // and renamed into place at the end, replacing only an earlier one of
    // ours, never a folder of someone's images.
    std::optional<OutputFolder> overlay_folder;
    if (overlay_dir) {
        auto folder = OutputFolder::begin(*overlay_dir);
        if (!folder) return fail(mode, "--overlays: " + folder.error().message());
        overlay_folder.emplace(std::move(*folder));
    }
    if (auto ok = check_output_file(*json_path, "{"); !ok) return fail(mode, "--json: " + ok.error().message());

    eval::TierTable table;
    TrackingSummary tracking;
    std::vector<FrameRecord> records;
    int overlays = 0;
    for (std::size_t pi = 0; pi < pairs.size(); ++pi) {
        Pair& p = pairs[pi];
        SequenceReader& seq = *p.seq;
        SequenceFrameBuffers buffers = seq.make_buffers();
        ImageBuffer overlay;
        if (overlay_dir) overlay = ImageBuffer(seq.width(), seq.height(), PixelFormat::rgb8);
        for (std::size_t i = 0; i < seq.frame_count(); ++i) {
            const SequenceFrame& f = seq.frame(i);
            const ResultFrame* rf = p.result_of[i];
            FrameRecord rec;
            rec.pair = pi;
            rec.index = f.index;
            rec.tier = f.tier;
            rec.scale = p.report_scale;
            tracking.add(pi, f.index, rf);
            if (rf == nullptr || !rf->ok) {
                rec.status = rf == nullptr ? "no_result" : "rejected";
                table.add_rejected(f.tier);
                records.push_back(rec);
                std::printf("  %s frame %6d  tier %d  %s\n", p.name.c_str(), f.index, f.tier,
                            rf == nullptr ? "rejected (no result frame)" : "rejected (ok: 0)");
                continue;
            }
            if (auto r = seq.read_frame(i, buffers); !r) return fail(mode, r.error().message());
            std::optional<eval::MaskIndex> mask_l, mask_r;
            if (buffers.has_gt_mask_left) mask_l.emplace(buffers.gt_mask_left.view());
            if (buffers.has_gt_mask_right) mask_r.emplace(buffers.gt_mask_right.view());
            eval::FrameTruth truth;
            truth.mask_left = mask_l ? &*mask_l : nullptr;
            truth.mask_right = mask_r ? &*mask_r : nullptr;
            truth.gt_curve = &f.gt_curve;
            const Eigen::MatrixX3d curve = rf->curve * p.result_scale;
            rec.score = eval::score_frame(*p.stereo, curve, truth);
            table.add(f.tier, rec.score, p.report_scale);
            const eval::FrameScore& s = rec.score;
            const double k = p.report_scale * to_mm;
            std::printf("  %s frame %6d  tier %d  reproj mean %s max %s px  coverage %s%%  3D mean %s max %s mm"
                        "  length err %s mm\n",
                        p.name.c_str(), f.index, f.tier, cell(s.reprojection_mean_px(), "%.2f").c_str(),
                        cell(s.reprojection_points ? s.reprojection_max_px : NAN, "%.2f").c_str(),
                        cell(100.0 * s.coverage(), "%.1f").c_str(),
                        cell(s.has_gt_curve ? k * s.model_to_gt_sum / static_cast<double>(s.model_points) : NAN, "%.3f")
                            .c_str(),
                        cell(s.has_gt_curve ? k * s.model_to_gt_max : NAN, "%.3f").c_str(),
                        cell(s.has_gt_curve ? k * std::abs(s.model_length - s.gt_length) : NAN, "%.2f").c_str());
            records.push_back(rec);

            if (!overlay_dir) continue;
            const eval::ProjectedCurve proj = eval::project_curve(*p.stereo, curve);
            for (int c = 0; c < 2; ++c) {
                to_rgb(c == 0 ? buffers.left : buffers.right, overlay);
                eval::draw_overlay(overlay.view(), c == 0 ? truth.mask_left : truth.mask_right,
                                   c == 0 ? proj.left : proj.right, proj.valid);
                char file[64];
                std::snprintf(file, sizeof file, "-%06d_%s.ppm", f.index, c == 0 ? "L" : "R");
                const std::string path = (fs::path(overlay_folder->build_path()) / (p.name + file)).string();
                if (auto w = write_pnm(path, overlay); !w) return fail(mode, w.error().message());
                ++overlays;
            }
        }
    }

    const eval::GroupScore& all = table.groups[0];
    std::printf("\n%s: %d frames of %zu sequence%s (%d scored, %d rejected); gt coverage radius %.0f px\n",
                mode.heading, all.frames, pairs.size(), pairs.size() == 1 ? "" : "s", all.scored, all.rejected,
                eval::kCoverageRadiusPx);
    print_table(table, to_mm);
    std::printf("images without gt mask: %d, with an empty gt mask: %d; scored frames without gt_curve: %d; "
                "curve points behind the cameras: %zu\n",
                all.images_without_mask, all.images_with_empty_mask, all.frames_without_gt_curve,
                all.points_behind_camera);
    if (mode.tracking) print_tracking(tracking, pairs);
    if (overlay_dir) std::printf("overlays: %d images in %s\n", overlays, overlay_dir->c_str());

    std::ostringstream js;
    js << "{\n  \"format\": \"" << mode.json_format << "\",\n  \"version\": 1,\n  \"coverage_radius_px\": "
       << num(eval::kCoverageRadiusPx) << ",\n  \"units\": \"" << to_string(report_unit) << "\",\n  \"pairs\": [";
    for (std::size_t k = 0; k < pairs.size(); ++k)
        js << (k ? "," : "") << "\n    {\"sequence\": " << json_string(pairs[k].seq_dir)
           << ", \"result\": " << json_string(pairs[k].result_path) << ", \"frames\": " << pairs[k].seq->frame_count()
           << "}";
    js << "\n  ],\n  \"groups\": {";
    constexpr std::size_t kOrder[] = {1, 2, 3, 4, 0};
    for (std::size_t n = 0; n < 5; ++n) {
        const std::size_t k = kOrder[n];
        js << (n ? "," : "") << "\n    \"" << eval::TierTable::kGroupNames[k]
           << "\": " << group_json(table.groups[k], to_mm, "    ");
    }
    js << "\n  },\n  \"frames\": [";
    for (std::size_t k = 0; k < records.size(); ++k)
        js << (k ? "," : "") << "\n    " << frame_json(records[k], to_mm);
    js << "\n  ]";
    if (mode.tracking) js << ",\n  \"tracking\": " << tracking_json(tracking, pairs);
    js << "\n}\n";
    if (auto w = write_output_file(*json_path, js.str(), "{"); !w) {
        std::fprintf(stderr, "%s: %s\n", mode.who, w.error().message().c_str());
        return kExitFailed;
    }
    if (overlay_folder) {
        if (auto c = overlay_folder->commit(); !c) {
            std::fprintf(stderr, "%s: --overlays: %s\n", mode.who, c.error().message().c_str());
            return kExitFailed;
        }
    }
    return kExitOk;
}

} // namespace

int run_eval_reconstruction(const Args& args) { return run_eval_results(args, kReconstruction); }
int run_eval_tracking(const Args& args) { return run_eval_results(args, kTracking); }

} // namespace sb::app
