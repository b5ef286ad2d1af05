#pragma once
/// @file errors.hpp
/// The tool's exit codes and its one-line error (main.cpp, sweep.cpp).

#include <cstdio>
#include <iostream>
#include <string>

namespace liebeam_cli {

inline constexpr int kExitOk = 0;
inline constexpr int kExitInternal = 1;      ///< I/O or internal error
inline constexpr int kExitBadInput = 2;      ///< config, option, time step
inline constexpr int kExitSolverFailure = 3;  ///< a step, an equilibrium, a sweep case
/// A run stopped by a signal exits 128 + its number (130 SIGINT, 143 SIGTERM).

/// x with 6 significant digits.
inline std::string number(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", x);
  return buf;
}

/// `s` on one line: newlines as spaces, no trailing blanks.
inline std::string one_line(std::string s) {
  for (char& c : s)
    if (c == '\n' || c == '\r') c = ' ';
  while (!s.empty() && s.back() == ' ') s.pop_back();
  return s;
}

/// Prints "liebeam: error: <message>" (one line, after stdout's pending
/// output) and returns `code`.
inline int error(const std::string& message, int code) {
  std::fflush(stdout);
  std::cerr << "liebeam: error: " << one_line(message) << std::endl;
  return code;
}

}  // namespace liebeam_cli
