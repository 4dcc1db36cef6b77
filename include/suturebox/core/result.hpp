#pragma once
// Result<T, E>: a value or an error, never both, never an exception.
// A small std::expected stand-in (C++23's is not in every toolchain we ship
// for). It does not allocate; T and E live inline.
#include <cassert>
#include <new>
#include <type_traits>
#include <utility>

#include "suturebox/core/error.hpp"

namespace sb {

template <class E>
struct Unexpected {
    E error;
};
template <class E>
Unexpected(E) -> Unexpected<E>;

/// Build the error side of a Result: `return fail(Errc::singular, "why");`
inline Unexpected<Error> fail(Errc code, const char* reason) noexcept {
    return Unexpected<Error>{Error{code, reason}};
}

template <class T, class E = Error>
class [[nodiscard]] Result {
public:
    Result(const T& v) : has_value_(true) { new (&storage_.value) T(v); }
    Result(T&& v) : has_value_(true) { new (&storage_.value) T(std::move(v)); }
    template <class G>
    Result(Unexpected<G> u) : has_value_(false) {
        new (&storage_.error) E(std::move(u.error));
    }
    Result(const Result& o) : has_value_(o.has_value_) {
        if (has_value_) new (&storage_.value) T(o.storage_.value);
        else new (&storage_.error) E(o.storage_.error);
    }
    Result(Result&& o) noexcept(std::is_nothrow_move_constructible_v<T>) : has_value_(o.has_value_) {
        if (has_value_) new (&storage_.value) T(std::move(o.storage_.value));
        else new (&storage_.error) E(std::move(o.storage_.error));
    }
    Result& operator=(Result o) {
        this->~Result();
        new (this) Result(std::move(o));
        return *this;
    }
    ~Result() {
        if (has_value_) storage_.value.~T();
        else storage_.error.~E();
    }

    bool has_value() const noexcept { return has_value_; }
    explicit operator bool() const noexcept { return has_value_; }

    T& value() & { assert(has_value_); return storage_.value; }
    const T& value() const& { assert(has_value_); return storage_.value; }
    T&& value() && { assert(has_value_); return std::move(storage_.value); }
    T& operator*() & { return value(); }
    const T& operator*() const& { return value(); }
    T* operator->() { return &value(); }
    const T* operator->() const { return &value(); }

    const E& error() const& { assert(!has_value_); return storage_.error; }
    E& error() & { assert(!has_value_); return storage_.error; }

private:
    union Storage {
        Storage() {}
        ~Storage() {}
        T value;
        E error;
    } storage_;
    bool has_value_;
};

/// Result of an operation that yields nothing but may fail.
template <class E>
class [[nodiscard]] Result<void, E> {
public:
    Result() = default;
    template <class G>
    Result(Unexpected<G> u) : error_(std::move(u.error)), has_value_(false) {}
    bool has_value() const noexcept { return has_value_; }
    explicit operator bool() const noexcept { return has_value_; }
    const E& error() const { assert(!has_value_); return error_; }

private:
    E error_{};
    bool has_value_ = true;
};

using Status = Result<void, Error>;

} // namespace sb
