// Line-oriented text as the tools' small input formats write it (bandwidth
// traces, Prometheus exposition text): numbered lines, surrounding blanks
// ignored, blank lines and '#' comment lines skipped.
#pragma once

#include <string>
#include <string_view>

#include "common/util/status.h"

namespace lf {

// `s` without leading and trailing spaces, tabs and carriage returns.
inline std::string Trim(std::string_view s) {
  const size_t a = s.find_first_not_of(" \t\r");
  if (a == std::string_view::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r");
  return std::string(s.substr(a, b - a + 1));
}

// Calls fn(line_no, line) for every line of `text` that is neither blank nor a
// comment ('#' first) once trimmed; `line` is trimmed, `line_no` counts every
// line from 1. Returns the first error fn returns, else Ok.
template <typename Fn>
Status ForEachContentLine(std::string_view text, Fn&& fn) {
  int line_no = 0;
  while (!text.empty()) {
    const size_t end = text.find('\n');
    const std::string line = Trim(text.substr(0, end));
    text = end == std::string_view::npos ? std::string_view{} : text.substr(end + 1);
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    LF_RETURN_IF_ERROR(fn(line_no, line));
  }
  return Status::Ok();
}

}  // namespace lf
