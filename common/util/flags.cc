#include "common/util/flags.h"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <sstream>

#include "common/util/version.h"

namespace lf {

bool ParseInt64(const std::string& s, int64_t* out) {
  if (s.empty()) return false;
  errno = 0;
  char* end = nullptr;
  long long v = std::strtoll(s.c_str(), &end, 10);
  if (errno != 0 || end != s.c_str() + s.size()) return false;
  *out = v;
  return true;
}

bool ParseDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  errno = 0;
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (errno == ERANGE && !std::isinf(v)) errno = 0;  // denormals are fine
  if (errno != 0 || end != s.c_str() + s.size()) return false;
  *out = v;
  return true;
}

namespace {

std::vector<std::string> SplitNames(const std::string& names) {
  std::vector<std::string> out;
  std::stringstream ss(names);
  std::string item;
  while (std::getline(ss, item, ',')) out.push_back(item);
  return out;
}

std::string FormatDouble(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace

Flags::Flags(std::string command, std::string description)
    : command_(std::move(command)), description_(std::move(description)) {}

Flags::Flag& Flags::NewFlag(const std::string& names, const std::string& help) {
  Flag f;
  f.names = SplitNames(names);
  f.help = help;
  flags_.push_back(std::move(f));
  return flags_.back();
}

void Flags::Add(const std::string& names, std::string* out, const std::string& help) {
  Flag& f = NewFlag(names, help);
  f.default_text = *out;
  f.value_hint = "TEXT";
  f.apply = [out](const std::string& v) { *out = v; return Status::Ok(); };
}

template <class T>
void Flags::AddInteger(const std::string& names, T* out, const std::string& help, int64_t lo, int64_t hi,
                       const char* hint, const char* expected) {
  Flag& f = NewFlag(names, help);
  f.default_text = std::to_string(*out);
  f.value_hint = hint;
  std::string n = f.names.back();
  f.apply = [out, n, lo, hi, expected](const std::string& v) {
    int64_t x;
    if (!ParseInt64(v, &x) || x < lo || x > hi)
      return Status::InvalidArgument(n + ": expected " + expected + ", got '" + v + "'");
    *out = static_cast<T>(x);
    return Status::Ok();
  };
}

void Flags::Add(const std::string& names, int* out, const std::string& help) {
  AddInteger(names, out, help, std::numeric_limits<int>::min(), std::numeric_limits<int>::max(), "INT",
             "an integer");
}

void Flags::Add(const std::string& names, int64_t* out, const std::string& help) {
  AddInteger(names, out, help, std::numeric_limits<int64_t>::min(), std::numeric_limits<int64_t>::max(), "INT",
             "an integer");
}

void Flags::Add(const std::string& names, uint64_t* out, const std::string& help) {
  AddInteger(names, out, help, 0, std::numeric_limits<int64_t>::max(), "N", "a non-negative integer");
}

void Flags::Add(const std::string& names, double* out, const std::string& help) {
  Flag& f = NewFlag(names, help);
  f.default_text = FormatDouble(*out);
  f.value_hint = "NUM";
  std::string n = f.names.back();
  f.apply = [out, n](const std::string& v) {
    if (!ParseDouble(v, out)) return Status::InvalidArgument(n + ": expected a number, got '" + v + "'");
    return Status::Ok();
  };
}

void Flags::Add(const std::string& names, bool* out, const std::string& help) {
  Flag& f = NewFlag(names, help);
  f.takes_value = false;
  f.apply = [out](const std::string&) { *out = true; return Status::Ok(); };
}

void Flags::Add(const std::string& names, std::array<double, 3>* out, const std::string& help) {
  Flag& f = NewFlag(names, help);
  f.default_text = FormatDouble((*out)[0]) + "," + FormatDouble((*out)[1]) + "," + FormatDouble((*out)[2]);
  f.value_hint = "X,Y,Z";
  std::string n = f.names.back();
  f.apply = [out, n](const std::string& v) {
    auto parts = SplitNames(v);
    std::array<double, 3> r{};
    if (parts.size() != 3) return Status::InvalidArgument(n + ": expected X,Y,Z, got '" + v + "'");
    for (int i = 0; i < 3; ++i)
      if (!ParseDouble(parts[i], &r[i]) || !std::isfinite(r[i]))
        return Status::InvalidArgument(n + ": expected three finite numbers X,Y,Z, got '" + v + "'");
    *out = r;
    return Status::Ok();
  };
}

void Flags::AddChoice(const std::string& names, std::string* out, std::vector<std::string> choices,
                      const std::string& help) {
  Flag& f = NewFlag(names, help);
  f.default_text = *out;
  std::string hint;
  for (auto& c : choices) hint += (hint.empty() ? "" : "|") + c;
  f.value_hint = hint;
  std::string n = f.names.back();
  f.apply = [out, n, choices, hint](const std::string& v) {
    for (auto& c : choices)
      if (c == v) {
        *out = v;
        return Status::Ok();
      }
    return Status::InvalidArgument(n + ": expected one of " + hint + ", got '" + v + "'");
  };
}

void Flags::Require(const std::string& name) {
  if (Flag* f = Find(name)) f->required = true;
}

void Flags::AllowPositional(const std::string& label, std::vector<std::string>* out) {
  positional_label_ = label;
  positional_ = out;
}

void Flags::RequirePositional(size_t count, const std::string& what) {
  positional_count_ = count;
  positional_what_ = what;
}

Flags::Flag* Flags::Find(const std::string& name) {
  for (auto& f : flags_)
    for (auto& n : f.names)
      if (n == name) return &f;
  return nullptr;
}
const Flags::Flag* Flags::Find(const std::string& name) const {
  return const_cast<Flags*>(this)->Find(name);
}

bool Flags::WasSet(const std::string& name) const {
  const Flag* f = Find(name);
  return f && f->set;
}

Status Flags::Parse(int argc, char** argv, int first) {
  for (int i = first; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      help_ = true;
      return Status::Ok();
    }
    if (a == "--version") {
      version_ = true;
      return Status::Ok();
    }
    if (a.size() < 2 || a[0] != '-' || (a[0] == '-' && a.size() > 1 && (std::isdigit(static_cast<unsigned char>(a[1])) || a[1] == '.'))) {
      if (positional_) {
        positional_->push_back(a);
        continue;
      }
      return Status::InvalidArgument("unexpected argument '" + a + "'");
    }
    std::string name = a, value;
    bool has_inline = false;
    if (auto eq = a.find('='); eq != std::string::npos && a.rfind("--", 0) == 0) {
      name = a.substr(0, eq);
      value = a.substr(eq + 1);
      has_inline = true;
    }
    Flag* f = Find(name);
    if (!f) return Status::InvalidArgument("unknown flag " + name);
    if (f->takes_value && !has_inline) {
      if (i + 1 >= argc) return Status::InvalidArgument(name + ": missing value");
      value = argv[++i];
    } else if (!f->takes_value && has_inline) {
      return Status::InvalidArgument(name + ": takes no value");
    }
    LF_RETURN_IF_ERROR(f->apply(value));
    f->set = true;
  }
  for (auto& f : flags_)
    if (f.required && !f.set) return Status::InvalidArgument("missing required flag " + f.names.back());
  if (positional_ && positional_count_ != SIZE_MAX && positional_->size() != positional_count_)
    return Status::InvalidArgument("expected " + positional_what_ + ", got " + std::to_string(positional_->size()));
  return Status::Ok();
}

int Flags::ParseOrExit(int argc, char** argv, int first) {
  Status s = Parse(argc, argv, first);
  if (help_) {
    std::fputs(Usage().c_str(), stdout);
    return 0;
  }
  if (version_) {
    std::printf("%s\n", VersionLine(command_.substr(0, command_.find(' '))).c_str());
    return 0;
  }
  if (!s.ok()) {
    std::fprintf(stderr, "%s: %s\n(run '%s --help' for usage)\n", command_.c_str(), s.message().c_str(),
                 command_.c_str());
    return 2;
  }
  return -1;
}

std::string Flags::Usage() const {
  std::string u = "Usage: " + command_ + " [flags]";
  if (positional_) u += " " + positional_label_;
  u += "\n\n" + description_ + "\n\nFlags:\n";
  for (auto& f : flags_) {
    std::string left = "  ";
    for (size_t k = 0; k < f.names.size(); ++k) left += (k ? ", " : "") + f.names[k];
    if (f.takes_value) left += " " + f.value_hint;
    if (left.size() < 30) left.resize(30, ' ');
    else left += "\n" + std::string(30, ' ');
    std::string right = f.help;
    if (f.required) right += " (required)";
    else if (f.takes_value && !f.default_text.empty()) right += " [default: " + f.default_text + "]";
    u += left + right + "\n";
  }
  u += "  -h, --help                  show this help\n";
  u += "  --version                   print the version\n";
  return u;
}

}  // namespace lf
