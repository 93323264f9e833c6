#pragma once
// Typed exceptions. Invalid input and I/O failures throw; what() reads "<file>: <what is wrong>",
// with the line or element at fault inside <what>. Only the CLI catches them.
#include <stdexcept>
#include <string>

namespace treerecon {

class Error : public std::runtime_error {
 public:
  Error(std::string file, std::string detail);
  const std::string& file() const noexcept { return file_; }
  const std::string& detail() const noexcept { return detail_; }

 private:
  std::string file_;
  std::string detail_;
};

// The input is malformed or holds values we cannot use (NaN, cycles, lying headers, ...).
class InputError : public Error {
 public:
  using Error::Error;
};

// A file cannot be opened, read or written.
class IoError : public Error {
 public:
  using Error::Error;
};

// A bug in treerecon: a broken invariant that no input should be able to cause.
class InternalError : public Error {
 public:
  using Error::Error;
};

// The caller asked a long call to stop (Progress::cancel()); thrown at the next progress step.
class Cancelled : public Error {
 public:
  using Error::Error;
};

}  // namespace treerecon
