#pragma once
// The detector interface of module 1: one RGB image in, a per-pixel thread
// probability out, plus which pixels were actually looked at. The learned
// U-Net and the paper's colour-threshold baseline both sit behind it, so the
// tracer, the tracker and the evaluation do not care which one runs.
//
// "Not observed" is not "background": in tracking mode the network only
// looks at tiles along the thread's predicted projection, and a pixel outside
// them says nothing about the thread. Consumers must read `observed`.
#include <cstdint>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"

namespace sb::detect {

/// Where one detector writes its answer for one image. Both views are gray8
/// of the detector's image size, owned by the caller (allocated at start-up).
struct DetectionView {
    ImageView probability; ///< thread probability x 255 (the recording format's det_ maps)
    ImageView observed;    ///< 255 where the detector looked, 0 where it did not
};

/// A predicted image-space polyline of the thread (from the previous 3D
/// model, projected): points in pixels, in order along the thread. Points
/// may lie outside the image; the detector clips.
struct PixelPolyline {
    const float* xy = nullptr; ///< x0, y0, x1, y1, ...
    int count = 0;             ///< number of points
};

class ThreadDetector {
public:
    virtual ~ThreadDetector() = default;

    virtual const char* name() const noexcept = 0;
    virtual int width() const noexcept = 0;
    virtual int height() const noexcept = 0;

    /// Looks at every pixel of `rgb` (rgb8, the detector's size). Used for
    /// initialisation and by the offline tools; its cost is the full frame.
    virtual Status detect_full(const ImageView& rgb, const DetectionView& out) noexcept = 0;

    /// Tracking mode: looks only near `predicted`, at a cost fixed by the
    /// detector's configuration, not by the polyline. Pixels it did not look
    /// at get observed = 0 and probability = 0.
    virtual Status detect_along(const ImageView& rgb, const PixelPolyline& predicted, const DetectionView& out) noexcept = 0;
};

} // namespace sb::detect
