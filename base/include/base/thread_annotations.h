// Lock annotations that clang's -Wthread-safety checks at compile time (the fuzz preset builds
// with clang and the warnings are errors there); GCC ignores them. A field written
// `T x GS_GUARDED_BY(mu_);` may be touched only while `mu_` is held, a function marked
// `GS_REQUIRES(mu_)` only be called with it held: the compiler names every access that is not.
//
// The analysis knows only annotated locks: base::Mutex, held by base::MutexLock (a scope), and
// base::CondVar to wait on one. Wait in a loop in the function that holds the lock
// (`while (!ready_) cv_.Wait(mu_);`): a predicate lambda is analysed as a function of its own,
// which holds nothing.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>

#if defined(__clang__)
#define GS_THREAD_ANNOTATION(x) __attribute__((x))
#else
#define GS_THREAD_ANNOTATION(x)
#endif

#define GS_CAPABILITY(x) GS_THREAD_ANNOTATION(capability(x))
#define GS_SCOPED_CAPABILITY GS_THREAD_ANNOTATION(scoped_lockable)
#define GS_GUARDED_BY(x) GS_THREAD_ANNOTATION(guarded_by(x))
#define GS_PT_GUARDED_BY(x) GS_THREAD_ANNOTATION(pt_guarded_by(x))
#define GS_ACQUIRED_BEFORE(...) GS_THREAD_ANNOTATION(acquired_before(__VA_ARGS__))
#define GS_REQUIRES(...) GS_THREAD_ANNOTATION(requires_capability(__VA_ARGS__))
#define GS_EXCLUDES(...) GS_THREAD_ANNOTATION(locks_excluded(__VA_ARGS__))
#define GS_ACQUIRE(...) GS_THREAD_ANNOTATION(acquire_capability(__VA_ARGS__))
#define GS_RELEASE(...) GS_THREAD_ANNOTATION(release_capability(__VA_ARGS__))
#define GS_TRY_ACQUIRE(...) GS_THREAD_ANNOTATION(try_acquire_capability(__VA_ARGS__))
#define GS_NO_THREAD_SAFETY_ANALYSIS GS_THREAD_ANNOTATION(no_thread_safety_analysis)

namespace base {

// std::mutex, as a capability the analysis tracks.
class GS_CAPABILITY("mutex") Mutex {
 public:
  Mutex() = default;
  Mutex(const Mutex&) = delete;
  Mutex& operator=(const Mutex&) = delete;
  void lock() GS_ACQUIRE() { mu_.lock(); }
  void unlock() GS_RELEASE() { mu_.unlock(); }
  bool try_lock() GS_TRY_ACQUIRE(true) { return mu_.try_lock(); }

 private:
  std::mutex mu_;
};

// Holds `mu` for its scope (std::unique_lock): Unlock() lets go early, Lock() takes it again.
class GS_SCOPED_CAPABILITY MutexLock {
 public:
  explicit MutexLock(Mutex& mu) GS_ACQUIRE(mu) : mu_(mu) { mu_.lock(); }
  ~MutexLock() GS_RELEASE() {
    if (held_) mu_.unlock();
  }
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;
  void Unlock() GS_RELEASE() {
    mu_.unlock();
    held_ = false;
  }
  void Lock() GS_ACQUIRE() {
    mu_.lock();
    held_ = true;
  }

 private:
  Mutex& mu_;
  bool held_ = true;
};

// A condition variable over a base::Mutex (std::condition_variable_any). Every wait is called
// with the mutex held, releases it while waiting and holds it again on return; wake-ups may be
// spurious, so wait in a loop over the condition.
class CondVar {
 public:
  void Wait(Mutex& mu) GS_REQUIRES(mu) { cv_.wait(mu); }
  template <class Rep, class Period>
  std::cv_status WaitFor(Mutex& mu, const std::chrono::duration<Rep, Period>& d) GS_REQUIRES(mu) {
    return cv_.wait_for(mu, d);
  }
  template <class Clock, class Duration>
  std::cv_status WaitUntil(Mutex& mu, const std::chrono::time_point<Clock, Duration>& t)
      GS_REQUIRES(mu) {
    return cv_.wait_until(mu, t);
  }
  void NotifyOne() { cv_.notify_one(); }
  void NotifyAll() { cv_.notify_all(); }

 private:
  std::condition_variable_any cv_;
};

}  // namespace base
