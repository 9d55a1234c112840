// Guard rails for invariants the code relies on.
//
//   GS_ASSERT(cond, "what must hold")   an invariant a caller cannot break by input (input gets
//                                       a Status). Checked in the debug, asan and tsan builds
//                                       (GS_ENABLE_ASSERTS), compiled out of release, where it
//                                       costs nothing in the engine's hot loops.
//   GS_VALIDATE(cond, "what must hold") an expensive check of the engine's state (a scan over
//                                       every particle or contact). Checked only where
//                                       GS_ENABLE_VALIDATE is defined (the asan build), so that
//                                       the sanitizer run walks the state while release and tsan
//                                       builds keep their speed.
//
// A failed check prints "file:line: assertion failed: cond (what must hold)" to stderr and
// aborts: a broken invariant is a bug, and continuing would write wrong numbers to a campaign.
// The condition is not evaluated when the check is off, so it must have no side effect.
#pragma once

namespace base {
[[noreturn]] void AssertionFailed(const char* file, int line, const char* condition,
                                  const char* what);
}  // namespace base

#define GS_CHECK_IMPL_(cond, what)                \
  (static_cast<bool>(cond) ? static_cast<void>(0) \
                           : ::base::AssertionFailed(__FILE__, __LINE__, #cond, what))
#define GS_UNCHECKED_(cond, what) static_cast<void>(sizeof(static_cast<bool>(cond)))

#if !defined(NDEBUG) || defined(GS_ENABLE_ASSERTS)
#define GS_ASSERT(cond, what) GS_CHECK_IMPL_(cond, what)
#else
#define GS_ASSERT(cond, what) GS_UNCHECKED_(cond, what)
#endif

#if defined(GS_ENABLE_VALIDATE)
#define GS_VALIDATE(cond, what) GS_CHECK_IMPL_(cond, what)
#else
#define GS_VALIDATE(cond, what) GS_UNCHECKED_(cond, what)
#endif
