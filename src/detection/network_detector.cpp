// The tiled U-Net detector on OpenCV dnn; see network_detector.hpp.
#include "suturebox/detection/network_detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>

#include "suturebox/diagnostics/alloc_counter.hpp"
#include "suturebox/io/detail/file_storage_util.hpp"
#include "suturebox/io/detail/int64_values.hpp"
#include "suturebox/io/file_access.hpp"
#include "suturebox/io/sha256.hpp"

namespace sb::detect {

namespace {

constexpr const char* kFormat = "suturebox-detector";
constexpr int kVersion = 1;
/// The largest input tensor of one batch the detector may allocate.
constexpr double kMaxBatchBytes = 256.0 * 1048576.0;
/// The most tiles one full frame may need (the committed model: 299).
constexpr long kMaxTilesPerFrame = 4096;
/// The largest ONNX file read.
constexpr std::size_t kMaxOnnxBytes = std::size_t{1} << 30;

// ---------------------------------------------------------------------------
// The ONNX file's declared input shape. OpenCV 4.6 has no API for it, so the
// few protobuf fields on the way are read here (start-up code): ModelProto
// .graph (7) -> GraphProto.input (11) -> ValueInfoProto {name (1), type (2)}
// -> TypeProto.tensor_type (1) -> {elem_type (1), shape (2)} ->
// TensorShapeProto.dim (1) -> Dimension {dim_value (1) | dim_param (2)}.

struct Pb {
    const unsigned char* p;
    const unsigned char* end;
    bool ok = true;

    bool more() const { return ok && p < end; }
    std::uint64_t varint() {
        std::uint64_t v = 0;
        for (int shift = 0; shift < 64; shift += 7) {
            if (p >= end) break;
            const unsigned char b = *p++;
            v |= static_cast<std::uint64_t>(b & 0x7f) << shift;
            if (!(b & 0x80)) return v;
        }
        ok = false;
        return 0;
    }
    /// Reads one field's tag; for length-delimited fields `sub` is its payload.
    bool field(int& number, int& wire, Pb& sub) {
        const std::uint64_t tag = varint();
        number = static_cast<int>(tag >> 3);
        wire = static_cast<int>(tag & 7);
        switch (wire) {
            case 0: sub = Pb{p, p}; break; // caller reads the varint
            case 1: skip(8); break;
            case 5: skip(4); break;
            case 2: {
                const std::uint64_t n = varint();
                if (!ok || n > static_cast<std::uint64_t>(end - p)) return ok = false;
                sub = Pb{p, p + n};
                p += n;
                break;
            }
            default: return ok = false;
        }
        return ok;
    }
    void skip(std::size_t n) {
        if (n > static_cast<std::size_t>(end - p)) ok = false;
        else p += n;
    }
};

struct DeclaredInput {
    bool found = false;
    int elem_type = 0;           ///< 1 = float32
    std::vector<std::int64_t> dims; ///< -1 for a symbolic dimension
};

void read_tensor_type(Pb t, DeclaredInput& in) {
    int num = 0, wire = 0;
    Pb sub{nullptr, nullptr};
    while (t.more() && t.field(num, wire, sub)) {
        if (num == 1 && wire == 0) in.elem_type = static_cast<int>(t.varint());
        else if (wire == 0) t.varint();
        else if (num == 2 && wire == 2) {
            Pb shape = sub;
            while (shape.more() && shape.field(num, wire, sub)) {
                if (wire == 0) { shape.varint(); continue; }
                if (num != 1 || wire != 2) continue;
                Pb dim = sub;
                std::int64_t value = -1;
                while (dim.more() && dim.field(num, wire, sub)) {
                    if (wire == 0) {
                        const std::uint64_t v = dim.varint();
                        if (num == 1) value = static_cast<std::int64_t>(v);
                    }
                }
                in.dims.push_back(value);
            }
        }
    }
}

DeclaredInput declared_input(const std::string& bytes, const std::string& input_name) {
    DeclaredInput in;
    const auto* data = reinterpret_cast<const unsigned char*>(bytes.data());
    Pb model{data, data + bytes.size()};
    int num = 0, wire = 0;
    Pb graph{nullptr, nullptr};
    while (model.more() && model.field(num, wire, graph)) {
        if (wire == 0) { model.varint(); continue; }
        if (num != 7 || wire != 2) continue;
        Pb g = graph, value_info{nullptr, nullptr};
        while (g.more() && g.field(num, wire, value_info)) {
            if (wire == 0) { g.varint(); continue; }
            if (num != 11 || wire != 2) continue;
            Pb vi = value_info, sub{nullptr, nullptr};
            std::string name;
            DeclaredInput candidate;
            while (vi.more() && vi.field(num, wire, sub)) {
                if (wire == 0) { vi.varint(); continue; }
                if (num == 1 && wire == 2) name.assign(reinterpret_cast<const char*>(sub.p), static_cast<std::size_t>(sub.end - sub.p));
                if (num == 2 && wire == 2) {
                    Pb type = sub, tt{nullptr, nullptr};
                    while (type.more() && type.field(num, wire, tt)) {
                        if (wire == 0) { type.varint(); continue; }
                        if (num == 1 && wire == 2) read_tensor_type(tt, candidate);
                    }
                }
            }
            if (name == input_name) {
                candidate.found = true;
                return candidate;
            }
        }
    }
    return in;
}

std::string shape_text(const std::vector<std::int64_t>& dims) {
    std::string s = "[";
    for (std::size_t i = 0; i < dims.size(); ++i) {
        if (i > 0) s += ',';
        if (dims[i] < 0) s += '?';
        else s += std::to_string(dims[i]);
    }
    s += ']';
    return s;
}

std::string shape_text(const cv::Mat& m) {
    std::vector<std::int64_t> d;
    for (int i = 0; i < m.dims; ++i) d.push_back(m.size[i]);
    return shape_text(d);
}

// ---------------------------------------------------------------------------
// The sidecar yml.

LoadResult<NetworkModelInfo> read_model_yml(const std::string& path) {
    NetworkModelInfo info;
    info.yml_path = path;
    auto text = read_structured_text(path);
    if (!text) {
        LoadError e = text.error();
        if (e.problem == "cannot open: no such file") e.problem = "no such file (the detector model's yml)";
        return Unexpected<LoadError>{e};
    }
    cv::FileStorage fs;
    try {
        // Every integer through the 64-bit path: tile: 4294967360 is out of
        // range, not 64 (detail/int64_values.hpp).
        if (!fs.open(io_detail::protect_all_int_values(*text),
                     cv::FileStorage::READ | cv::FileStorage::MEMORY | cv::FileStorage::FORMAT_YAML))
            return load_fail(path, "", "cannot be opened as OpenCV YAML");
    } catch (const cv::Exception& e) {
        return load_fail(path, "", io_detail::describe_cv_exception(e));
    }
    const auto string_key = [&](const char* key, std::string& out) -> LoadResult<bool> {
        const cv::FileNode n = fs[key];
        if (!n.isString() || io_detail::is_tagged_int(n))
            return load_fail(path, key, "expected a string, got " + (n.isString() ? std::string("an int") : io_detail::type_name(n)));
        out = n.string();
        return true;
    };
    const auto int_key = [&](const char* key, int& out, int lo, int hi) -> LoadResult<bool> {
        const cv::FileNode n = fs[key];
        if (!io_detail::is_int(n)) return load_fail(path, key, "expected an integer, got " + io_detail::type_name(n));
        const auto v = io_detail::read_int64(n);
        if (!v) return load_fail(path, key, v.error());
        if (*v < lo || *v > hi)
            return load_fail(path, key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(*v));
        out = static_cast<int>(*v);
        return true;
    };
    std::string format, onnx, order;
    if (auto r = string_key("format", format); !r) return Unexpected(r.error());
    if (format != kFormat) return load_fail(path, "format", "expected \"" + std::string(kFormat) + "\", got \"" + format + "\"");
    int version = 0;
    if (auto r = int_key("version", version, kVersion, kVersion); !r) return Unexpected(r.error());
    if (auto r = string_key("onnx", onnx); !r) return Unexpected(r.error());
    if (auto r = int_key("tile", info.tile, 3, 4096); !r) return Unexpected(r.error());
    if (auto r = int_key("batch", info.batch, 1, 1024); !r) return Unexpected(r.error());
    if (auto r = int_key("margin", info.margin, 0, 2048); !r) return Unexpected(r.error());
    // The margin sizes the work: a tile contributes only its inner
    // tile - 2 margin square, so margin <= tile / 4 keeps a frame within 4x
    // the tiles of no overlap (margin 30 on 64 tiles planned 58,000 a frame).
    if (info.margin > info.tile / 4)
        return load_fail(path, "margin", "must be at most tile / 4 (" + std::to_string(info.tile / 4) + " for tile " +
                                             std::to_string(info.tile) + "), got " + std::to_string(info.margin) +
                                             ": a larger margin multiplies the tiles a frame needs");
    // One batch's input tensor (float32, 3 channels) bounds the memory.
    const double batch_bytes = 4.0 * 3.0 * info.batch * static_cast<double>(info.tile) * info.tile;
    if (batch_bytes > kMaxBatchBytes)
        return load_fail(path, "batch", "batch x 3 x tile x tile float32 is " + std::to_string(batch_bytes / 1048576.0) +
                                            " MiB, more than the " + std::to_string(kMaxBatchBytes / 1048576.0) + " allowed");
    if (auto r = string_key("input_name", info.input_name); !r) return Unexpected(r.error());
    if (auto r = string_key("output_name", info.output_name); !r) return Unexpected(r.error());
    const cv::FileNode scale = fs["input_scale"];
    if (io_detail::is_tagged_int(scale)) {
        const auto v = io_detail::read_int64(scale);
        info.input_scale = v ? static_cast<double>(*v) : -1.0;
    } else if (scale.isReal() || scale.isInt()) {
        info.input_scale = static_cast<double>(scale);
    } else {
        return load_fail(path, "input_scale", "expected a number, got " + io_detail::type_name(scale));
    }
    // Pixels are 0-255: a scale above 1 only saturates the network's input.
    if (!(info.input_scale > 0.0 && info.input_scale <= 1.0))
        return load_fail(path, "input_scale", "must be in (0, 1] (1/255 for inputs in [0,1]), got " + std::to_string(info.input_scale));
    if (auto r = string_key("channel_order", order); !r) return Unexpected(r.error());
    if (order != "RGB" && order != "BGR") return load_fail(path, "channel_order", "expected RGB or BGR, got \"" + order + "\"");
    info.bgr = order == "BGR";
    if (auto r = string_key("onnx_sha256", info.onnx_sha256); !r)
        return load_fail(path, "onnx_sha256",
                         r.error().problem + ": the SHA-256 of the ONNX file (64 hex digits, `sha256sum` prints it; "
                                             "tools/train/export.py writes it), so that a changed file is refused");
    const bool hex = info.onnx_sha256.size() == 64 &&
                     info.onnx_sha256.find_first_not_of("0123456789abcdef") == std::string::npos;
    if (!hex) return load_fail(path, "onnx_sha256", "expected 64 lower-case hex digits, got \"" + info.onnx_sha256 + "\"");
    const std::filesystem::path onnx_path(onnx);
    info.onnx_path = (onnx_path.is_absolute() ? onnx_path : std::filesystem::path(path).parent_path() / onnx_path).string();
    return info;
}

LoadResult<bool> check_declared_input(const NetworkModelInfo& info) {
    auto read = read_input_file(info.onnx_path, kMaxOnnxBytes);
    if (!read) {
        LoadError e = read.error();
        e.problem += " (named by " + info.yml_path + ", key onnx)";
        return Unexpected<LoadError>{e};
    }
    const std::string& bytes = *read;
    // Before anything reads the graph: the file must be the model its sidecar
    // (and model card) describes, byte for byte.
    if (const std::string digest = sha256_hex(bytes); digest != info.onnx_sha256)
        return load_fail(info.onnx_path, "",
                         "its SHA-256 is " + digest + " but " + info.yml_path + " (onnx_sha256) says " +
                             info.onnx_sha256 + ": not the model its sidecar describes; restore the file or export "
                                                "the model again (tools/train/export.py)");
    const DeclaredInput in = declared_input(bytes, info.input_name);
    if (!in.found)
        return load_fail(info.onnx_path, info.input_name,
                         "the model has no graph input of this name (input_name in " + info.yml_path + ")");
    if (in.elem_type != 1) return load_fail(info.onnx_path, info.input_name, "the input must be float32 (ONNX elem_type 1), got elem_type " + std::to_string(in.elem_type));
    const std::vector<std::int64_t> want{info.batch, 3, info.tile, info.tile};
    bool match = in.dims.size() == 4;
    for (std::size_t i = 0; match && i < 4; ++i) match = in.dims[i] == want[i] || (i == 0 && in.dims[i] < 0);
    if (!match)
        return load_fail(info.onnx_path, info.input_name,
                         "declared input shape " + shape_text(in.dims) + " does not match " + shape_text(want) +
                             " ([batch,3,tile,tile] from " + info.yml_path + ")");
    return true;
}

std::uint8_t to_byte(float p) noexcept {
    if (!(p > 0.0f)) return 0; // also NaN
    if (p >= 1.0f) return 255;
    return static_cast<std::uint8_t>(p * 255.0f + 0.5f);
}

/// The w x h window of `rgb` at (x0, y0) as one input of the net: three
/// float planes of w x h from `planes`, pixel * scale, in the model's
/// channel order.
void fill_planes(const ImageView& rgb, int x0, int y0, int w, int h, float scale, bool bgr, float* planes) noexcept {
    const std::size_t plane = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
    float* r = planes + static_cast<std::size_t>(bgr ? 2 : 0) * plane;
    float* g = planes + plane;
    float* b = planes + static_cast<std::size_t>(bgr ? 0 : 2) * plane;
    for (int y = 0; y < h; ++y) {
        const std::uint8_t* p = rgb.row(y0 + y) + 3 * x0;
        const std::size_t row = static_cast<std::size_t>(y) * static_cast<std::size_t>(w);
        for (int x = 0; x < w; ++x, p += 3) {
            r[row + static_cast<std::size_t>(x)] = static_cast<float>(p[0]) * scale;
            g[row + static_cast<std::size_t>(x)] = static_cast<float>(p[1]) * scale;
            b[row + static_cast<std::size_t>(x)] = static_cast<float>(p[2]) * scale;
        }
    }
}

/// Merges the region `in` (image coordinates) of one output plane, whose
/// pixel (0, 0) lies at image (ox, oy) and whose rows are `stride` floats,
/// into `out` by maximum, and marks it observed.
void merge_region(const float* plane, std::size_t stride, int ox, int oy, const PixelRect& in, const DetectionView& out) noexcept {
    for (int y = in.y0; y < in.y1; ++y) {
        const float* src = plane + static_cast<std::size_t>(y - oy) * stride - ox;
        std::uint8_t* dst = out.probability.row(y);
        std::uint8_t* obs = out.observed.row(y);
        for (int x = in.x0; x < in.x1; ++x) {
            dst[x] = std::max(dst[x], to_byte(src[x]));
            obs[x] = 255;
        }
    }
}

} // namespace

NetworkDetector::NetworkDetector(NetworkModelInfo info, TilePlanner planner, int width, int height)
    : info_(std::move(info)), planner_(std::move(planner)), width_(width), height_(height) {}

LoadResult<std::unique_ptr<NetworkDetector>> NetworkDetector::create(const NetworkDetectorConfig& config) {
    auto info = read_model_yml(config.model_path);
    if (!info) return Unexpected(info.error());
    const std::string& yml = config.model_path;
    if (config.threads < 1) return load_fail(yml, "", "threads must be >= 1");
    if (config.tracking_tiles < 1) return load_fail(yml, "", "tracking_tiles must be >= 1");
    if (config.width < info->tile || config.height < info->tile)
        return load_fail(yml, "tile", "the image (" + std::to_string(config.width) + "x" + std::to_string(config.height) +
                                          ") is smaller than one tile (" + std::to_string(info->tile) + ")");
    {
        const long inner = info->tile - 2L * info->margin;
        const long tiles = (config.width + inner - 1) / inner * ((config.height + inner - 1) / inner);
        if (tiles > kMaxTilesPerFrame)
            return load_fail(yml, "tile", "a " + std::to_string(config.width) + "x" + std::to_string(config.height) +
                                              " frame needs " + std::to_string(tiles) + " tiles of " +
                                              std::to_string(info->tile) + " (margin " + std::to_string(info->margin) +
                                              "), more than the " + std::to_string(kMaxTilesPerFrame) + " allowed");
    }
    if (auto r = check_declared_input(*info); !r) return Unexpected(r.error());
    if (config.full_pass_rows < 0 || config.full_pass_rows > config.height ||
        (config.full_pass_rows > 0 && config.full_pass_rows - 2 * info->margin < 3))
        return load_fail(yml, "", "full_pass_rows must be 0 (tiles) or a strip height from 2 * margin + 3 (" +
                                      std::to_string(2 * info->margin + 3) + ") to the image height (" +
                                      std::to_string(config.height) + "), got " + std::to_string(config.full_pass_rows));

    const int tracking = (config.tracking_tiles + info->batch - 1) / info->batch * info->batch;
    auto planner = TilePlanner::create(TileGeometry{config.width, config.height, info->tile, info->margin}, tracking);
    if (!planner) return load_fail(yml, "", planner.error().reason);

    std::unique_ptr<NetworkDetector> d(new NetworkDetector(std::move(*info), std::move(*planner), config.width, config.height));
    d->use_pool_ = config.use_pool;
    const NetworkModelInfo& m = d->info_;
    try {
        cv::setNumThreads(config.threads);
        d->net_ = cv::dnn::readNetFromONNX(m.onnx_path);
        if (d->net_.empty()) return load_fail(m.onnx_path, "", "OpenCV dnn loaded an empty network");
        d->net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
        d->net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
    } catch (const cv::Exception& e) {
        return load_fail(m.onnx_path, "", "OpenCV dnn cannot read the model: " + e.msg);
    }
    const int shape[4] = {m.batch, 3, m.tile, m.tile};
    d->blob_.create(4, shape, CV_32F);
    d->blob_.setTo(cv::Scalar(0.5));
    d->outputs_.resize(1);
    try {
        // Warm-up: the first forward allocates the net's buffers (on the
        // heap, at start-up: they live as long as the net, and would only
        // take room in the pool).
        d->net_.setInput(d->blob_, m.input_name);
        d->net_.forward(d->outputs_, m.output_name);
    } catch (const cv::Exception& e) {
        return load_fail(m.onnx_path, "",
                         "the warm-up forward on a " + shape_text(d->blob_) + " input (" + m.input_name + ") -> " + m.output_name +
                             " failed; does the model match " + yml + "? OpenCV: " + e.msg);
    }
    const cv::Mat& out = d->outputs_.size() == 1 ? d->outputs_[0] : cv::Mat();
    const bool shape_ok = out.dims == 4 && out.size[0] == m.batch && out.size[1] == 1 && out.size[2] == m.tile &&
                          out.size[3] == m.tile && out.type() == CV_32F && out.isContinuous();
    if (!shape_ok)
        return load_fail(m.onnx_path, m.output_name,
                         "output shape " + shape_text(out) + " is not [" + std::to_string(m.batch) + ",1," + std::to_string(m.tile) +
                             "," + std::to_string(m.tile) + "] float32");
    if (config.full_pass_rows > 0) {
        // The strips: top rows every rows - 2 margin, the last moved up to end
        // on the bottom border (as the tile grid does along each axis).
        const int rows = config.full_pass_rows, step = rows - 2 * m.margin;
        d->strips_ = rows;
        for (int y = 0;; y += step) {
            y = std::min(y, config.height - rows);
            d->strip_rows_.push_back(y);
            if (y + rows >= config.height) break;
        }
        const int strip_shape[4] = {1, 3, rows, config.width};
        d->strip_blob_.create(4, strip_shape, CV_32F);
        d->strip_blob_.setTo(cv::Scalar(0.5));
        d->strip_outputs_.resize(1);
        try {
            d->strip_net_ = cv::dnn::readNetFromONNX(m.onnx_path);
            if (d->strip_net_.empty()) return load_fail(m.onnx_path, "", "OpenCV dnn loaded an empty network");
            d->strip_net_.setPreferableBackend(cv::dnn::DNN_BACKEND_OPENCV);
            d->strip_net_.setPreferableTarget(cv::dnn::DNN_TARGET_CPU);
            // Warm-up on the strip's shape: the net's buffers for it, at start-up.
            d->strip_net_.setInput(d->strip_blob_, m.input_name);
            d->strip_net_.forward(d->strip_outputs_, m.output_name);
        } catch (const cv::Exception& e) {
            return load_fail(m.onnx_path, "",
                             "the full pass's warm-up forward on a " + shape_text(d->strip_blob_) +
                                 " strip failed; the net's strides must divide the image width and full_pass_rows (" +
                                 std::to_string(rows) + "). OpenCV: " + e.msg);
        }
        const cv::Mat& so = d->strip_outputs_.size() == 1 ? d->strip_outputs_[0] : cv::Mat();
        if (!(so.dims == 4 && so.size[0] == 1 && so.size[1] == 1 && so.size[2] == rows && so.size[3] == config.width &&
              so.type() == CV_32F && so.isContinuous()))
            return load_fail(m.onnx_path, m.output_name,
                             "the full pass's output shape " + shape_text(so) + " is not [1,1," + std::to_string(rows) + "," +
                                 std::to_string(config.width) + "] float32 (the net's strides must divide the strip)");
    }
    if (d->uses_pool()) {
        // Second warm-up, in the pool: what a steady-state forward needs (the
        // larger of the tile and the strip forward: they never overlap). (The
        // peak is reset: start-up code, run before other pool users start.)
        const auto pooled_warm_up = [&](cv::dnn::Net& net, const cv::Mat& blob, std::vector<cv::Mat>& outputs) -> LoadResult<bool> {
            sb::diag::reset_pool_peak();
            const auto before = sb::diag::pool_stats();
            if (auto s = d->forward(net, blob, outputs); !s)
                return load_fail(m.onnx_path, "", std::string("the pooled warm-up forward failed: ") + s.error().reason);
            const auto after = sb::diag::pool_stats();
            d->pool_bytes_per_forward_ = std::max(d->pool_bytes_per_forward_, after.peak_bytes_in_use - before.bytes_in_use);
            if (after.overflows != before.overflows)
                return load_fail(m.onnx_path, "",
                                 "the allocation pool could not serve a forward (" + std::to_string(after.overflows - before.overflows) +
                                     " allocations went to the heap; pool " + std::to_string(after.reserved_bytes) + " bytes, " +
                                     std::to_string(after.carved_bytes) + " carved, " + std::to_string(after.bytes_in_use) +
                                     " in use): reserve a larger pool at start-up, or set use_pool false");
            return true;
        };
        if (auto r = pooled_warm_up(d->net_, d->blob_, d->outputs_); !r) return Unexpected(r.error());
        if (d->strips_ > 0)
            if (auto r = pooled_warm_up(d->strip_net_, d->strip_blob_, d->strip_outputs_); !r) return Unexpected(r.error());
        d->forwards_ = 0;
    }
    return d;
}

Status NetworkDetector::check_views(const ImageView& rgb, const DetectionView& out) const noexcept {
    if (rgb.empty() || rgb.format != PixelFormat::rgb8 || rgb.width != width_ || rgb.height != height_ ||
        rgb.stride < static_cast<std::size_t>(3 * width_))
        return fail(Errc::invalid_argument, "NetworkDetector: expected an rgb8 image of the detector's size");
    const auto gray_ok = [&](const ImageView& v) {
        return !v.empty() && v.format == PixelFormat::gray8 && v.width == width_ && v.height == height_ &&
               v.stride >= static_cast<std::size_t>(width_);
    };
    if (!gray_ok(out.probability) || !gray_ok(out.observed))
        return fail(Errc::invalid_argument, "NetworkDetector: probability and observed must be gray8 of the detector's size");
    return {};
}

void NetworkDetector::clear(const DetectionView& out) noexcept {
    for (int y = 0; y < out.probability.height; ++y) {
        std::memset(out.probability.row(y), 0, static_cast<std::size_t>(out.probability.width));
        std::memset(out.observed.row(y), 0, static_cast<std::size_t>(out.observed.width));
    }
}

bool NetworkDetector::uses_pool() const noexcept { return use_pool_ && sb::diag::pool_available(); }

Status NetworkDetector::forward(cv::dnn::Net& net, const cv::Mat& blob, std::vector<cv::Mat>& outputs) noexcept {
    if (uses_pool()) {
        const std::uint64_t overflows = sb::diag::pool_overflow_count();
        Status s;
        {
            const sb::diag::PoolAllocationScope pool; // OpenCV's per-forward allocations come from the pool
            s = forward_unpooled(net, blob, outputs);
        }
        // What the pool could not serve went to the heap, inside the cycle:
        // a fault of the start-up's sizing, never a silent fallback.
        if (s && sb::diag::pool_overflow_count() != overflows) {
            ++pool_overflowed_forwards_;
            return fail(Errc::capacity_exceeded,
                        "NetworkDetector: the allocation pool overflowed during a forward (OpenCV dnn took memory from the "
                        "heap inside the cycle): reserve a larger pool at start-up");
        }
        return s;
    }
    return forward_unpooled(net, blob, outputs);
}

Status NetworkDetector::forward_unpooled(cv::dnn::Net& net, const cv::Mat& blob, std::vector<cv::Mat>& outputs) noexcept {
    try {
        // setInput copies into the input layer's buffer (same shape: no
        // reallocation); forward(std::vector<Mat>&, name) hands back the
        // output blob OpenCV keeps in place (outputs[0] keeps its data).
        net.setInput(blob, info_.input_name);
        net.forward(outputs, info_.output_name);
    } catch (const cv::Exception&) {
        return fail(Errc::device_fault, "NetworkDetector: OpenCV dnn forward failed");
    } catch (...) {
        return fail(Errc::device_fault, "NetworkDetector: forward threw");
    }
    ++forwards_;
    return {};
}

Status NetworkDetector::forward_allocation_probe() noexcept {
    const std::uint64_t before = forwards_;
    auto s = forward(net_, blob_, outputs_);
    forwards_ = before;
    return s;
}

Status NetworkDetector::run_batch(const ImageView& rgb, const TileOrigin* tiles, int count, const DetectionView& out) noexcept {
    const int t = info_.tile, b = info_.batch;
    const float scale = static_cast<float>(info_.input_scale);
    const std::size_t plane = static_cast<std::size_t>(t) * static_cast<std::size_t>(t);
    float* base = blob_.ptr<float>();
    for (int k = 0; k < b; ++k) {
        const TileOrigin& o = tiles[std::min(k, count - 1)];
        fill_planes(rgb, o.x, o.y, t, t, scale, info_.bgr, base + static_cast<std::size_t>(k) * 3 * plane);
    }
    if (auto s = forward(net_, blob_, outputs_); !s) return s;
    const cv::Mat& prob = outputs_[0];
    if (prob.dims != 4 || prob.size[0] != b || prob.size[2] != t || prob.size[3] != t)
        return fail(Errc::device_fault, "NetworkDetector: the forward's output changed shape");
    const float* pb = prob.ptr<float>();
    for (int k = 0; k < std::min(count, b); ++k)
        merge_region(pb + static_cast<std::size_t>(k) * plane, static_cast<std::size_t>(t), tiles[k].x, tiles[k].y,
                     planner_.inner_region(tiles[k]), out);
    return {};
}

Status NetworkDetector::run_strip(const ImageView& rgb, int y0, const DetectionView& out) noexcept {
    const int rows = strips_, w = width_;
    fill_planes(rgb, 0, y0, w, rows, static_cast<float>(info_.input_scale), info_.bgr, strip_blob_.ptr<float>());
    if (auto s = forward(strip_net_, strip_blob_, strip_outputs_); !s) return s;
    const cv::Mat& prob = strip_outputs_[0];
    if (prob.dims != 4 || prob.size[0] != 1 || prob.size[2] != rows || prob.size[3] != w)
        return fail(Errc::device_fault, "NetworkDetector: the full pass's forward output changed shape");
    // The inner rows: margin rows in from the strip's edges, except at the
    // image's top and bottom; every column (a strip spans the image).
    const int m = info_.margin;
    const PixelRect in{0, y0 == 0 ? 0 : y0 + m, w, y0 + rows >= height_ ? height_ : y0 + rows - m};
    merge_region(prob.ptr<float>(), static_cast<std::size_t>(w), 0, y0, in, out);
    return {};
}

Status NetworkDetector::begin_full(const ImageView& rgb, const DetectionView& out) noexcept {
    next_full_tile_ = -1;
    if (auto s = check_views(rgb, out); !s) return s;
    clear(out);
    pending_rgb_ = rgb;
    pending_out_ = out;
    next_full_tile_ = 0;
    return {};
}

Result<bool> NetworkDetector::advance_full(int max_batches) noexcept {
    if (next_full_tile_ < 0) return fail(Errc::not_ready, "NetworkDetector: advance_full without begin_full");
    if (strips_ > 0) {
        const int n = static_cast<int>(strip_rows_.size());
        for (int i = 0; i < max_batches && next_full_tile_ < n; ++i, ++next_full_tile_)
            if (auto s = run_strip(pending_rgb_, strip_rows_[static_cast<std::size_t>(next_full_tile_)], pending_out_); !s) {
                next_full_tile_ = -1;
                return Unexpected(s.error());
            }
        if (next_full_tile_ < n) return false;
        next_full_tile_ = -1;
        return true;
    }
    const auto& grid = planner_.grid();
    const int n = static_cast<int>(grid.size());
    for (int i = 0; i < max_batches && next_full_tile_ < n; ++i) {
        const int count = std::min(info_.batch, n - next_full_tile_);
        if (auto s = run_batch(pending_rgb_, grid.data() + next_full_tile_, count, pending_out_); !s) {
            next_full_tile_ = -1;
            return Unexpected(s.error());
        }
        next_full_tile_ += count;
    }
    if (next_full_tile_ < n) return false;
    next_full_tile_ = -1;
    return true;
}

Status NetworkDetector::detect_full(const ImageView& rgb, const DetectionView& out) noexcept {
    if (auto s = begin_full(rgb, out); !s) return s;
    auto done = advance_full(std::numeric_limits<int>::max());
    if (!done) return Unexpected(done.error());
    return {};
}

Status NetworkDetector::detect_along(const ImageView& rgb, const PixelPolyline& predicted, const DetectionView& out) noexcept {
    next_full_tile_ = -1;
    if (auto s = check_views(rgb, out); !s) return s;
    if (predicted.count < 0 || (predicted.count > 0 && predicted.xy == nullptr))
        return fail(Errc::invalid_argument, "NetworkDetector: polyline with points but no data");
    clear(out);
    const auto& tiles = planner_.plan_along(predicted.xy, predicted.count);
    const int n = static_cast<int>(tiles.size()); // a whole number of batches
    for (int first = 0; first < n; first += info_.batch)
        if (auto s = run_batch(rgb, tiles.data() + first, std::min(info_.batch, n - first), out); !s) return s;
    return {};
}

} // namespace sb::detect
