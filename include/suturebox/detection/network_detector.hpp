#pragma once
// Module 1's learned detector: the thread U-Net (ONNX, run by OpenCV dnn) on
// fixed T x T tiles, behind ThreadDetector.
//
// Model contract (written by tools/train): an ONNX file with one input
// [B,3,T,T] float32, RGB in [0,1] (pixel * input_scale), one output
// [B,1,T,T] float32 sigmoid probabilities, and a sidecar YAML
// (cv::FileStorage), e.g. models/thread-unet.yml:
//
//   format: suturebox-detector   version: 1
//   onnx: thread-unet.onnx       (relative to the yml)
//   tile: 64   batch: 16   margin: 4
//   input_name: image   output_name: prob
//   input_scale: 0.00392156862745098   channel_order: RGB   (or BGR)
//   (other keys are informational and ignored)
//
// create() does all the allocation and all the checking: it reads the yml,
// checks the ONNX file's declared input shape against it (OpenCV runs a
// fully convolutional net on any tile size, so a model trained for other
// tiles would otherwise pass silently), loads the net, preallocates the
// input blob and the output, and runs one warm-up forward whose output must
// be [B,1,T,T]. Every problem comes back as a LoadError naming the file.
//
// Tiles (geometry in TilePlanner): each tile is read from the image (tiles
// always lie fully inside it), the net runs on full batches of B (unused
// slots repeat the batch's last tile, so every forward costs the same), and
// only each tile's inner region (margin px in from its edges, except at the
// image border) is written. Where inner regions overlap the output is the
// maximum probability: every inner region is a prediction with the full
// context the net was trained with (the margin already cut off the padded
// edge), so none is preferable, and the maximum does not depend on the order
// of the tiles (an incremental full pass equals a one-shot one, and tracking
// results do not depend on how the plan orders its tiles). Probabilities
// are written as round(p * 255).
//
// Strips (full_pass_rows > 0): the full pass runs on a second instance of
// the net, sized at create() for [1,3,rows,width] strips of the whole image
// width, top rows every rows - 2 margin (the last moved up to the bottom
// border), the inner rows merged like the tiles' inner regions. Tracking
// keeps the model's tiles. A strip has two edges where 64 px tiles have
// many, so less of the image is computed twice and less of it lies at a
// padded edge: on the tiers test split the full pass takes about 30% less
// time and scores a little higher (docs/detector.md).
//
// Allocation: this class allocates nothing after create(). OpenCV 4.6's
// Net::forward itself does: a fixed number of allocations per forward, the
// same for every call after the first (std::vector<Mat> temporaries in
// Net::Impl::forwardLayer, cv::Mat header copies of 4-D blobs, whose size
// and step arrays are malloc'ed when dims > 2, and parallel_for_ loop
// bodies). No form of forward avoids them, so with use_pool (the default)
// every forward runs inside a sb::diag::PoolAllocationScope and they are
// served by the preallocated allocation pool (diagnostics/alloc_counter.hpp),
// not by the heap, whenever a pool is reserved (pool_available()). The
// application reserves the pool once at start-up, *before* create(); create()
// reserves nothing, but runs its second warm-up forward inside the pool and
// reports what that forward needed (pool_bytes_per_forward()), and fails if
// the pool overflowed on it. Without a pool (none reserved, or a sanitizer
// build, where the pool does not exist) forward allocates from the heap as
// before. forward_allocation_probe() exists so tests and benchmarks can
// measure what one forward allocates from the heap (0 with the pool) and
// prove the detector adds nothing of its own (see tests/unit/detection).
//
// Threads: cv::setNumThreads(threads) is process-wide OpenCV state; create()
// sets it.
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/dnn.hpp>

#include "suturebox/core/load_error.hpp"
#include "suturebox/detection/detector.hpp"
#include "suturebox/detection/tile_planner.hpp"

namespace sb::detect {

struct NetworkDetectorConfig {
    std::string model_path;  ///< the sidecar yml (e.g. models/thread-unet.yml)
    int width = 1280;        ///< image size the detector runs on
    int height = 720;
    int threads = 1;         ///< cv::setNumThreads (OpenCV's pool; 1 = the calling thread only)
    int tracking_tiles = 32; ///< tiles per detect_along; rounded up to whole batches
    /// > 0: the full pass runs strips of the whole image width and this many
    /// rows, one per forward, on a second instance of the net, instead of
    /// the tile grid (0). The net is fully convolutional, so it runs on any
    /// input its strides divide (the warm-up forward says so at create()):
    /// a strip has fewer edges than tiles, so less of the image is computed
    /// twice, and a wide input runs faster per pixel.
    int full_pass_rows = 0;
    /// Run every forward inside a PoolAllocationScope when a pool is reserved
    /// (OpenCV dnn's per-forward allocations then come from the pool).
    bool use_pool = true;
};

/// What the sidecar yml says (paths resolved).
struct NetworkModelInfo {
    std::string yml_path;
    std::string onnx_path;
    int tile = 0;
    int batch = 0;
    int margin = 0;
    std::string input_name;
    std::string output_name;
    double input_scale = 0.0;
    bool bgr = false; ///< channel_order: BGR
    /// onnx_sha256: the ONNX file's SHA-256 as the export wrote it; the file
    /// is refused at start-up unless its digest is this one.
    std::string onnx_sha256;
};

class NetworkDetector final : public ThreadDetector {
public:
    static LoadResult<std::unique_ptr<NetworkDetector>> create(const NetworkDetectorConfig& config);

    const char* name() const noexcept override { return "unet"; }
    int width() const noexcept override { return width_; }
    int height() const noexcept override { return height_; }

    Status detect_full(const ImageView& rgb, const DetectionView& out) noexcept override;
    Status detect_along(const ImageView& rgb, const PixelPolyline& predicted, const DetectionView& out) noexcept override;

    /// Incremental full pass, to spread the initialisation over cycles:
    /// begin_full checks the views, clears `out` and remembers them;
    /// advance_full runs up to `max_batches` forwards and returns true once
    /// every tile is done. `rgb` and the views must stay valid and `rgb`
    /// unchanged until then (the detector reads it at each advance);
    /// detect_full or detect_along in between abandons the pass.
    Status begin_full(const ImageView& rgb, const DetectionView& out) noexcept;
    Result<bool> advance_full(int max_batches) noexcept;

    const NetworkModelInfo& model() const noexcept { return info_; }
    const TilePlanner& planner() const noexcept { return planner_; }
    /// Forwards of one full pass: strips, or batches of the tile grid.
    int full_batches() const noexcept {
        return strips_ ? static_cast<int>(strip_rows_.size()) : batches_for(static_cast<int>(planner_.grid().size()));
    }
    /// The full pass's strips (0 rows: it runs the tile grid) and their top rows.
    int full_pass_rows() const noexcept { return strips_; }
    const std::vector<int>& strip_rows() const noexcept { return strip_rows_; }
    int tracking_tiles() const noexcept { return planner_.along_budget(); }
    int tracking_batches() const noexcept { return batches_for(tracking_tiles()); }
    /// Forwards run since create() (the warm-up excluded).
    std::uint64_t forwards() const noexcept { return forwards_; }
    /// Forwards refused because the allocation pool overflowed during them
    /// (their allocations went to the heap): each is an error of the call.
    std::uint64_t pool_overflowed_forwards() const noexcept { return pool_overflowed_forwards_; }
    /// Coverage of the last detect_along's polyline (budget exhaustion).
    const AlongPlanReport& last_along() const noexcept { return planner_.along_report(); }

    /// One forward of the current input blob, nothing written: for tests and
    /// benchmarks measuring what OpenCV's forward alone allocates or costs
    /// (in the pool when the detector uses it, like every forward).
    Status forward_allocation_probe() noexcept;

    /// True when forwards run inside a PoolAllocationScope (use_pool and a pool reserved).
    bool uses_pool() const noexcept;
    /// Pool bytes one forward needed at create(): the rise of the pool's
    /// high-water mark (peak bytes in use, by size class) over a warm-up
    /// forward; 0 when create() found no pool. Size the pool as the sum of
    /// its users' needs plus sb::diag::kPoolClassSlackBytes.
    std::size_t pool_bytes_per_forward() const noexcept { return pool_bytes_per_forward_; }

    NetworkDetector(const NetworkDetector&) = delete;
    NetworkDetector& operator=(const NetworkDetector&) = delete;
    ~NetworkDetector() override = default;

private:
    NetworkDetector(NetworkModelInfo info, TilePlanner planner, int width, int height);
    int batches_for(int tiles) const noexcept { return (tiles + info_.batch - 1) / info_.batch; }
    Status check_views(const ImageView& rgb, const DetectionView& out) const noexcept;
    static void clear(const DetectionView& out) noexcept;
    /// Runs the tiles [first, first + batch) of `tiles` (the last repeated
    /// past the end) and merges their inner regions into `out`.
    Status run_batch(const ImageView& rgb, const TileOrigin* tiles, int count, const DetectionView& out) noexcept;
    /// Runs the full-pass strip whose top row is `y0` and writes its inner rows.
    Status run_strip(const ImageView& rgb, int y0, const DetectionView& out) noexcept;
    /// One forward of `blob` through `net` into `outputs` (pooled like every forward).
    Status forward(cv::dnn::Net& net, const cv::Mat& blob, std::vector<cv::Mat>& outputs) noexcept;
    Status forward_unpooled(cv::dnn::Net& net, const cv::Mat& blob, std::vector<cv::Mat>& outputs) noexcept;

    NetworkModelInfo info_;
    TilePlanner planner_;
    int width_ = 0;
    int height_ = 0;
    cv::dnn::Net net_;
    cv::Mat blob_;                 ///< [B,3,T,T] float32, preallocated
    std::vector<cv::Mat> outputs_; ///< forward's output ([B,1,T,T]); OpenCV keeps it in place
    // The full pass in strips (strips_ rows; 0: the tile grid).
    int strips_ = 0;
    std::vector<int> strip_rows_;       ///< top row of each strip, top to bottom
    cv::dnn::Net strip_net_;            ///< a second instance, its buffers sized for a strip
    cv::Mat strip_blob_;                ///< [1,3,rows,width] float32, preallocated
    std::vector<cv::Mat> strip_outputs_;
    std::uint64_t forwards_ = 0;
    std::uint64_t pool_overflowed_forwards_ = 0;
    bool use_pool_ = true;
    std::size_t pool_bytes_per_forward_ = 0;
    // Incremental full pass.
    ImageView pending_rgb_;
    DetectionView pending_out_;
    int next_full_tile_ = -1; ///< -1: no pass in progress (a strip index with strips)
};

} // namespace sb::detect
