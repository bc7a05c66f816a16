#pragma once
// A small std::expected for C++20 (Debian bookworm ships neither std::expected nor tl-expected).
// Holds either a value of T or an error of E. Accessing the wrong alternative is a programming
// error and aborts (value() on an error, error() on a value): callers test `has_value()` / `if (r)`.
// expected<void, E> holds nothing on success.

#include <cstdio>
#include <cstdlib>
#include <type_traits>
#include <utility>
#include <variant>

namespace facet {

template <typename E>
class unexpected {
 public:
  explicit unexpected(E e) : error_(std::move(e)) {}
  const E& error() const& { return error_; }
  E& error() & { return error_; }
  E&& error() && { return std::move(error_); }

 private:
  E error_;
};

namespace detail {
[[noreturn]] inline void bad_expected_access(const char* what) {
  std::fprintf(stderr, "facet::expected: %s\n", what);
  std::abort();
}
}  // namespace detail

template <typename T, typename E>
class [[nodiscard]] expected {
 public:
  using value_type = T;
  using error_type = E;

  expected() requires std::is_default_constructible_v<T> : v_(std::in_place_index<0>) {}
  expected(const T& v) : v_(std::in_place_index<0>, v) {}                    // NOLINT
  expected(T&& v) : v_(std::in_place_index<0>, std::move(v)) {}             // NOLINT
  template <typename U>
    requires(std::is_constructible_v<T, U&&> && !std::is_same_v<std::decay_t<U>, T> &&
             !std::is_same_v<std::decay_t<U>, expected> &&
             !std::is_same_v<std::decay_t<U>, unexpected<E>>)
  expected(U&& v) : v_(std::in_place_index<0>, T(std::forward<U>(v))) {}     // NOLINT
  expected(const unexpected<E>& u) : v_(std::in_place_index<1>, u.error()) {}  // NOLINT
  expected(unexpected<E>&& u) : v_(std::in_place_index<1>, std::move(u).error()) {}  // NOLINT

  bool has_value() const { return v_.index() == 0; }
  explicit operator bool() const { return has_value(); }

  T& value() & { check_value(); return std::get<0>(v_); }
  const T& value() const& { check_value(); return std::get<0>(v_); }
  T&& value() && { check_value(); return std::get<0>(std::move(v_)); }
  T& operator*() & { return value(); }
  const T& operator*() const& { return value(); }
  T&& operator*() && { return std::move(*this).value(); }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }

  const E& error() const& { check_error(); return std::get<1>(v_); }
  E& error() & { check_error(); return std::get<1>(v_); }
  E&& error() && { check_error(); return std::get<1>(std::move(v_)); }

  template <typename U>
  T value_or(U&& fallback) const& {
    return has_value() ? std::get<0>(v_) : static_cast<T>(std::forward<U>(fallback));
  }

 private:
  void check_value() const {
    if (!has_value()) detail::bad_expected_access("value() called on an error");
  }
  void check_error() const {
    if (has_value()) detail::bad_expected_access("error() called on a value");
  }
  std::variant<T, E> v_;
};

template <typename E>
class [[nodiscard]] expected<void, E> {
 public:
  using value_type = void;
  using error_type = E;

  expected() = default;
  expected(const unexpected<E>& u) : err_(u.error()), ok_(false) {}             // NOLINT
  expected(unexpected<E>&& u) : err_(std::move(u).error()), ok_(false) {}       // NOLINT

  bool has_value() const { return ok_; }
  explicit operator bool() const { return ok_; }
  void value() const {
    if (!ok_) detail::bad_expected_access("value() called on an error");
  }
  const E& error() const& {
    if (ok_) detail::bad_expected_access("error() called on a value");
    return err_;
  }
  E&& error() && {
    if (ok_) detail::bad_expected_access("error() called on a value");
    return std::move(err_);
  }

 private:
  E err_{};
  bool ok_ = true;
};

}  // namespace facet
