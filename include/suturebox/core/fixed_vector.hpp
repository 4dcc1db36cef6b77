#pragma once
// FixedVector<T, N>: a vector whose capacity is part of its type and lives
// inline (in the spirit of ETL's etl::vector). It never allocates; pushing
// past capacity is an error value, not a reallocation, so every bound of the
// cycle is visible in a type.
#include <array>
#include <cassert>
#include <cstddef>

#include "suturebox/core/result.hpp"

namespace sb {

template <class T, std::size_t N>
class FixedVector {
public:
    using value_type = T;
    using iterator = T*;
    using const_iterator = const T*;

    static constexpr std::size_t capacity() noexcept { return N; }
    std::size_t size() const noexcept { return size_; }
    bool empty() const noexcept { return size_ == 0; }
    bool full() const noexcept { return size_ == N; }

    /// Appends `v`; fails with capacity_exceeded (and leaves the vector as it
    /// was) when full.
    Status push_back(const T& v) noexcept {
        if (size_ == N) return fail(Errc::capacity_exceeded, "FixedVector full");
        data_[size_++] = v;
        return {};
    }
    void pop_back() noexcept { assert(size_ > 0); --size_; }
    void clear() noexcept { size_ = 0; }
    /// Sets the size to `n` (new elements are value-initialised); fails when n > N.
    Status resize(std::size_t n) noexcept {
        if (n > N) return fail(Errc::capacity_exceeded, "FixedVector resize beyond capacity");
        for (std::size_t i = size_; i < n; ++i) data_[i] = T{};
        size_ = n;
        return {};
    }

    T& operator[](std::size_t i) noexcept { assert(i < size_); return data_[i]; }
    const T& operator[](std::size_t i) const noexcept { assert(i < size_); return data_[i]; }
    T& front() noexcept { return (*this)[0]; }
    T& back() noexcept { return (*this)[size_ - 1]; }
    const T& front() const noexcept { return (*this)[0]; }
    const T& back() const noexcept { return (*this)[size_ - 1]; }
    T* data() noexcept { return data_.data(); }
    const T* data() const noexcept { return data_.data(); }
    iterator begin() noexcept { return data_.data(); }
    iterator end() noexcept { return data_.data() + size_; }
    const_iterator begin() const noexcept { return data_.data(); }
    const_iterator end() const noexcept { return data_.data() + size_; }

private:
    std::array<T, N> data_{};
    std::size_t size_ = 0;
};

} // namespace sb
