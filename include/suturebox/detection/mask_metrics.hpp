#pragma once
// Pixel-wise comparison of a predicted thread mask with a ground-truth mask:
// IoU, precision and recall as the paper's Table I reports them. Pixels >
// 127 are thread in both (the recording format's rule for gt masks).
#include <cstdint>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"

namespace sb::detect {

struct MaskCounts {
    std::int64_t true_positive = 0;
    std::int64_t false_positive = 0;
    std::int64_t false_negative = 0;

    MaskCounts& operator+=(const MaskCounts& o) noexcept {
        true_positive += o.true_positive;
        false_positive += o.false_positive;
        false_negative += o.false_negative;
        return *this;
    }
    /// An empty prediction of an empty truth is a perfect score (1), not 0/0.
    double iou() const noexcept { return ratio(true_positive, true_positive + false_positive + false_negative); }
    double precision() const noexcept { return ratio(true_positive, true_positive + false_positive); }
    double recall() const noexcept { return ratio(true_positive, true_positive + false_negative); }

private:
    static double ratio(std::int64_t num, std::int64_t den) noexcept {
        return den == 0 ? 1.0 : static_cast<double>(num) / static_cast<double>(den);
    }
};

/// Counts over two gray8 masks of one size; anything else is an error.
Result<MaskCounts> compare_masks(const ImageView& predicted, const ImageView& truth) noexcept;

} // namespace sb::detect
