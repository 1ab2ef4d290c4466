#pragma once

// USARD_ASAN, USARD_TSAN and USARD_SANITIZED are defined where this file is
// compiled with AddressSanitizer or ThreadSanitizer. gcc says so with
// __SANITIZE_ADDRESS__ and __SANITIZE_THREAD__; clang 14 only through
// __has_feature.
#if defined(__SANITIZE_ADDRESS__)
#define USARD_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define USARD_ASAN 1
#endif
#endif

#if defined(__SANITIZE_THREAD__)
#define USARD_TSAN 1
#elif defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define USARD_TSAN 1
#endif
#endif

#if defined(USARD_ASAN) || defined(USARD_TSAN)
#define USARD_SANITIZED 1
#endif
