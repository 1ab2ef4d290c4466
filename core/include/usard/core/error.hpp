#pragma once

#include <string>
#include <utility>

#include <tl/expected.hpp>

namespace usard {

/// What went wrong, in words an operator can act on. Used at every boundary
/// where a failure is reported instead of thrown.
struct Error {
  enum class Code {
    kInvalidArgument,
    kUnavailable,   ///< the device, file or peer is not there (yet)
    kIo,            ///< a system call failed
    kProtocol,      ///< bytes that do not follow the protocol
    kConfig,        ///< the configuration is wrong
    kNotSupported,  ///< asked for something this build does not have
    kInternal,
  };
  Code code{Code::kInternal};
  std::string message;

  static Error invalidArgument(std::string m) { return {Code::kInvalidArgument, std::move(m)}; }
  static Error unavailable(std::string m) { return {Code::kUnavailable, std::move(m)}; }
  static Error io(std::string m) { return {Code::kIo, std::move(m)}; }
  static Error protocol(std::string m) { return {Code::kProtocol, std::move(m)}; }
  static Error config(std::string m) { return {Code::kConfig, std::move(m)}; }
  static Error notSupported(std::string m) { return {Code::kNotSupported, std::move(m)}; }
  static Error internal(std::string m) { return {Code::kInternal, std::move(m)}; }
};

template <typename T>
using Expected = tl::expected<T, Error>;
using Status = tl::expected<void, Error>;

inline tl::unexpected<Error> fail(Error e) {
  return tl::unexpected<Error>(std::move(e));
}

}  // namespace usard
