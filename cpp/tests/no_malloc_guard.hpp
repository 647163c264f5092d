// The allocation guard of the no-malloc tests: Eigen's allocations (EIGEN_RUNTIME_NO_MALLOC)
// and operator new are counted between nm::begin() and nm::end(). Include it first, in one
// translation unit per program (it replaces operator new).
#pragma once

#ifndef EIGEN_RUNTIME_NO_MALLOC
#error "a no-malloc test must be compiled with EIGEN_RUNTIME_NO_MALLOC"
#endif

#include <cstddef>
#include <cstdlib>
#include <new>
#include <string>

namespace nm {
void eigen_assert_failed(const char* expr, const char* file, int line) noexcept;
}
// Eigen reports a forbidden allocation through eigen_assert, which NDEBUG (Release) compiles
// away and which otherwise aborts the run. Record instead, so the guard works in every build
// type and failures are counted.
#define eigen_assert(x) \
  ((x) ? static_cast<void>(0) : ::nm::eigen_assert_failed(#x, __FILE__, __LINE__))

#include <Eigen/Core>

namespace nm {

int eigen_failures = 0;
std::string last_failure;  // assigned only outside the no-malloc region
const char* last_expr = nullptr;
bool counting_new = false;
long new_calls = 0;

void eigen_assert_failed(const char* expr, const char* /*file*/, int /*line*/) noexcept {
  ++eigen_failures;
  last_expr = expr;
}

void begin() {
  eigen_failures = 0;
  last_expr = nullptr;
  new_calls = 0;
  counting_new = true;
  Eigen::internal::set_is_malloc_allowed(false);
}

void end() {
  Eigen::internal::set_is_malloc_allowed(true);
  counting_new = false;
  last_failure = last_expr ? last_expr : "";
}

//! Allowed again until resume(), the counts kept: for a test's own bookkeeping that allocates
//! (snapshots of a dynamic-size state) between the calls under test.
void pause() {
  Eigen::internal::set_is_malloc_allowed(true);
  counting_new = false;
}

void resume() {
  counting_new = true;
  Eigen::internal::set_is_malloc_allowed(false);
}

}  // namespace nm

// Also count operator new, for allocations that bypass Eigen. (GCC 12 flags the replacement
// pair malloc/free as mismatched; it is the standard one.)
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void* operator new(std::size_t size) {
  if (nm::counting_new) ++nm::new_calls;
  if (void* p = std::malloc(size != 0 ? size : 1)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

//! Inside a doctest case, after nm::end(): neither Eigen nor operator new allocated.
#define CHECK_NO_ALLOCATION()                           \
  do {                                                  \
    INFO("last Eigen assertion: " << nm::last_failure); \
    CHECK(nm::eigen_failures == 0);                     \
    CHECK(nm::new_calls == 0);                          \
  } while (0)
