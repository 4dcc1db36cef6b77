// Pixel-wise mask comparison; see mask_metrics.hpp.
#include "suturebox/detection/mask_metrics.hpp"

namespace sb::detect {

Result<MaskCounts> compare_masks(const ImageView& predicted, const ImageView& truth) noexcept {
    if (predicted.empty() || truth.empty()) return fail(Errc::invalid_argument, "compare_masks: empty mask");
    if (predicted.format != PixelFormat::gray8 || truth.format != PixelFormat::gray8)
        return fail(Errc::invalid_argument, "compare_masks: masks must be gray8");
    if (predicted.width != truth.width || predicted.height != truth.height)
        return fail(Errc::invalid_argument, "compare_masks: masks differ in size");
    MaskCounts c;
    for (int y = 0; y < truth.height; ++y) {
        const std::uint8_t* p = predicted.row(y);
        const std::uint8_t* t = truth.row(y);
        for (int x = 0; x < truth.width; ++x) {
            const bool is_p = p[x] > 127, is_t = t[x] > 127;
            c.true_positive += is_p && is_t;
            c.false_positive += is_p && !is_t;
            c.false_negative += !is_p && is_t;
        }
    }
    return c;
}

} // namespace sb::detect
