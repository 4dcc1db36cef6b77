#pragma once
// Recorded stereo sequences (docs/recording-format.md): a folder SEQ with
// sequence.yml, a calibration file and one binary PNM per image.
//
// SequenceReader::open() validates everything that is cheap to check before a
// run starts: every key and type of sequence.yml, increasing indices and
// timestamps, the calibration (loaded with load_stereo_calibration), and the
// header and size on disk of every referenced image against the
// calibration's image size. read_frame() then fills buffers allocated once by
// make_buffers() and does not touch the heap (the replay camera driver calls
// it in the cycle); raw sequences (rectified: 0) are rectified on the way
// with the StereoRectifier built at open.
//
// SequenceWriter records a sequence in exactly that format, with the
// project's file naming (000000_L.ppm, ...).
#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "suturebox/core/image.hpp"
#include "suturebox/core/load_error.hpp"
#include "suturebox/core/units.hpp"
#include "suturebox/io/calibration_file.hpp"
#include "suturebox/io/file_access.hpp"

namespace sb {

class StereoRectifier;

inline constexpr const char* kSequenceFormat = "suture-seq";
inline constexpr int kSequenceVersion = 1;

/// One entry of sequence.yml's `frames`. Paths are as written in the file,
/// relative to SEQ; an absent optional image is an empty string.
struct SequenceFrame {
    int index = 0;
    std::int64_t t_ns = 0; ///< full 64 bits (see docs: OpenCV 4.6 truncates ints to 32)
    std::string left;
    std::string right;
    std::string det_left;
    std::string det_right;
    std::string gt_mask_left;
    std::string gt_mask_right;
    std::string uv_left;  ///< project extension: the same instant under UV light (simulator, LUV labels)
    std::string uv_right;
    std::string label_left;  ///< project extension: training label made from the UV image (suturebox label)
    std::string label_right;
    Eigen::MatrixX3d gt_curve;            ///< N x 3, head end first; 0 rows when absent
    std::optional<double> gt_tail_length; ///< absent when not recorded
    int tier = 0;                         ///< 1-4; 0 when absent
};

/// Everything sequence.yml says.
struct SequenceDescription {
    std::string calibration = "calib.yml"; ///< relative to SEQ
    bool rectified = true;
    LengthUnit units = LengthUnit::m;
    std::optional<Eigen::Matrix4d> T_world_camera;
    std::vector<SequenceFrame> frames;
};

/// The images of one frame, allocated once (SequenceReader::make_buffers)
/// with the sequence's geometry. The has_* flags say which optional images
/// the last read_frame() filled; buffers of optional images that no frame
/// of the sequence has stay empty.
struct SequenceFrameBuffers {
    ImageBuffer left;
    ImageBuffer right;
    ImageBuffer det_left;
    ImageBuffer det_right;
    ImageBuffer gt_mask_left;
    ImageBuffer gt_mask_right;
    ImageBuffer uv_left;  ///< same format as left/right
    ImageBuffer uv_right;
    ImageBuffer label_left; ///< gray8
    ImageBuffer label_right;
    bool has_det_left = false;
    bool has_det_right = false;
    bool has_gt_mask_left = false;
    bool has_gt_mask_right = false;
    bool has_uv_left = false;
    bool has_uv_right = false;
    bool has_label_left = false;
    bool has_label_right = false;
};

class SequenceReader {
public:
    /// Opens and validates SEQ (see the file comment). Start-up only.
    static LoadResult<SequenceReader> open(const std::string& seq_dir);

    SequenceReader(SequenceReader&&) noexcept;
    SequenceReader& operator=(SequenceReader&&) noexcept;
    ~SequenceReader();

    const std::string& directory() const noexcept { return dir_; }
    /// "SEQ/sequence.yml", as errors name it.
    const std::string& sequence_file() const noexcept { return yml_; }
    const SequenceDescription& description() const noexcept { return desc_; }
    const StereoCalibrationFile& calibration() const noexcept { return calib_; }
    std::size_t frame_count() const noexcept { return desc_.frames.size(); }
    const SequenceFrame& frame(std::size_t i) const { return desc_.frames[i]; }

    /// Image size, from the calibration (never from the images).
    int width() const noexcept { return calib_.calibration.width; }
    int height() const noexcept { return calib_.calibration.height; }
    /// Format of the left/right images: rgb8 for P6 files, gray8 for P5.
    /// The whole sequence shares one format (checked at open).
    PixelFormat image_format() const noexcept { return format_; }

    /// Allocates buffers for read_frame(). Start-up only.
    SequenceFrameBuffers make_buffers() const;

    /// Reads frame `i` into `out` (rectifying raw sequences). No heap
    /// allocation on success; errors name sequence.yml, the frame's key and
    /// the image file. Not thread-safe (raw sequences use a scratch buffer).
    Result<void, LoadError> read_frame(std::size_t i, SequenceFrameBuffers& out);

private:
    struct Paths;
    SequenceReader();

    Result<void, LoadError> check_images(const std::string& calib_path);
    Result<void, LoadError> read_image(std::size_t i, const char* key, const std::string& path, int camera,
                                       ImageBuffer& dst);

    std::string dir_;
    std::string yml_;
    SequenceDescription desc_;
    StereoCalibrationFile calib_;
    PixelFormat format_ = PixelFormat::rgb8;
    std::vector<Paths> paths_;                     ///< full paths, per frame, computed at open
    std::unique_ptr<StereoRectifier> rectifier_;   ///< only for raw sequences
    ImageBuffer raw_image_;                        ///< raw-sequence scratch for RGB images (empty for gray ones)
    ImageBuffer raw_mask_;                         ///< raw-sequence scratch, gray8: maps and gray images
};

/// Parses and validates SEQ/sequence.yml alone (keys, types, order; no file
/// access beyond it). SequenceReader::open() starts with this.
LoadResult<SequenceDescription> read_sequence_yml(const std::string& path);

/// Writes `desc` as sequence.yml (format suture-seq, version 1) after the
/// same checks the reader makes on keys and order. For converters of other
/// people's data whose images already exist.
Result<void, LoadError> write_sequence_yml(const std::string& path, const SequenceDescription& desc);

/// Records a sequence: images as they come, sequence.yml at finish().
class SequenceWriter {
public:
    /// The images of one frame. Empty views are absent optional images.
    struct FrameImages {
        ImageView left;
        ImageView right;
        ImageView det_left;
        ImageView det_right;
        ImageView gt_mask_left;
        ImageView gt_mask_right;
        ImageView uv_left;  ///< the sequence's image format, like left/right
        ImageView uv_right;
        ImageView label_left; ///< gray8
        ImageView label_right;
    };

    /// Starts SEQ as an output folder (file_access.hpp: built beside SEQ and
    /// renamed into place by finish(); an existing SEQ is replaced only if
    /// suturebox wrote everything in it, else refused by name) and writes
    /// the calibration as calib.yml. `units` must be the calibration's units.
    static LoadResult<SequenceWriter> create(const std::string& seq_dir, const StereoCalibrationFile& calibration,
                                             bool rectified, LengthUnit units,
                                             const std::optional<Eigen::Matrix4d>& T_world_camera = std::nullopt);

    /// Writes the frame's images as <index>_L.ppm, <index>_R.ppm (.pgm for
    /// gray), <index>_det_L.pgm, <index>_gt_L.pgm, <index>_uv_L.ppm, ... and remembers `meta`
    /// (its path fields are replaced by those names). Refuses a frame whose
    /// index or t_ns does not increase, or whose images disagree with the
    /// calibration's size or the sequence's format.
    Result<void, LoadError> append(const SequenceFrame& meta, const FrameImages& images);

    /// Writes sequence.yml and moves the folder into place. Nothing may be
    /// appended after it. Without finish(), the partial folder is removed.
    Result<void, LoadError> finish();

    const SequenceDescription& description() const noexcept { return desc_; }

private:
    SequenceWriter() = default;
    Result<void, LoadError> write_image(const std::string& key, const ImageView& img, const std::string& name,
                                        bool gray_only, std::string& field);

    std::optional<OutputFolder> folder_;
    std::string dir_;  ///< where files go: the build folder until finish()
    std::string name_; ///< SEQ as given, for messages
    int width_ = 0;
    int height_ = 0;
    std::optional<PixelFormat> format_;
    SequenceDescription desc_;
};

} // namespace sb
