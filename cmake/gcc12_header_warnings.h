// Force-included first into every C++ translation unit when the compiler is GCC 12 (top-level
// CMakeLists.txt). GCC 12 at -O3 (the release and aarch64 presets; -march=native adds AVX-512)
// reports warnings whose locations lie inside third-party headers, for calls that are correct:
//   -Wrestrict                  libstdc++ basic_string::_M_replace, "literal" + std::string&&
//                               (GCC PR 105329; still in 12.3)
//   -Wstringop-overflow         libstdc++ vector::insert of a range at the end (std::copy's
//                               memmove "into a region of size 0"; ByteWriter::raw)
//   -W(maybe-)uninitialized     avx512fintrin.h's _mm512_undefined_*() (`__m512 __Y = __Y;`),
//                               inlined through Eigen's AVX-512 packet code (GCC PR 105593)
//   -Waggressive-loop-optimizations  Eigen 3.4's AVX-512 GEMV tail loops ("iteration
//                               2305843009213693951 invokes undefined behavior", BlasUtil.h)
// GCC applies a diagnostic pragma by the location of the warning, so the pragmas below cover the
// text of these headers only: they are included here before any of our code, and a later
// #include of them is a no-op. Our own code keeps every warning as an error (checked: an
// uninitialised local or an overlapping memcpy in our source still fails the build).
// docs/experiments/2026-12-13-fixed_point.md "Release build".
#pragma once
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ == 12
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wrestrict"
#pragma GCC diagnostic ignored "-Wstringop-overflow"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Waggressive-loop-optimizations"
#include <string>
#include <vector>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif
#if __has_include(<Eigen/Core>)  // only on the include path of targets that link Eigen
#include <Eigen/Core>
#endif
#pragma GCC diagnostic pop
#endif
