// Command-line flags for every tool: typed flags bound to variables (their
// current values are the defaults), --help text, and errors that name the flag.
//
//   lf::Flags f("lftool sphere stats", "Uniformity of a sphere subdivision.");
//   std::string gen = "2sp"; int level = 5; bool json = false;
//   f.Add("--generator", &gen, "2sp or spp");
//   f.Add("--level", &level, "subdivision level");
//   f.Add("--json", &json, "print one JSON object");
//   if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "common/util/status.h"

namespace lf {

class Flags {
 public:
  Flags(std::string command, std::string description);

  // `names` is "--long" or "-s,--long". Value flags take "--x V" or "--x=V".
  void Add(const std::string& names, std::string* out, const std::string& help);
  void Add(const std::string& names, int* out, const std::string& help);
  void Add(const std::string& names, int64_t* out, const std::string& help);
  void Add(const std::string& names, uint64_t* out, const std::string& help);
  void Add(const std::string& names, double* out, const std::string& help);
  void Add(const std::string& names, bool* out, const std::string& help);  // a switch
  // "X,Y,Z"
  void Add(const std::string& names, std::array<double, 3>* out, const std::string& help);
  // One of `choices`.
  void AddChoice(const std::string& names, std::string* out, std::vector<std::string> choices,
                 const std::string& help);
  void Require(const std::string& name);
  // Free-standing arguments (not starting with '-') are collected here.
  void AllowPositional(const std::string& label, std::vector<std::string>* out);
  // With AllowPositional: exactly `count` of them, else the error
  // "expected <what>, got N" (what: "one FILE.lfm").
  void RequirePositional(size_t count, const std::string& what);

  // Parses argv[first..argc). On --help sets help_requested(), on --version
  // version_requested().
  Status Parse(int argc, char** argv, int first = 1);
  // Parses; on --help prints usage to stdout and returns 0; on --version prints
  // VersionLine(the command's first word) and returns 0; on error prints the
  // error and a hint to stderr and returns 2; otherwise returns -1 (go on).
  int ParseOrExit(int argc, char** argv, int first = 1);

  bool help_requested() const { return help_; }
  bool version_requested() const { return version_; }
  bool WasSet(const std::string& name) const;
  std::string Usage() const;

 private:
  struct Flag {
    std::vector<std::string> names;
    std::string help, default_text, value_hint;
    bool takes_value = true;
    bool required = false;
    bool set = false;
    std::function<Status(const std::string&)> apply;
  };
  Flag& NewFlag(const std::string& names, const std::string& help);
  // An integer flag whose value must lie in [lo, hi]; `expected` names what
  // it takes in the error ("an integer").
  template <class T>
  void AddInteger(const std::string& names, T* out, const std::string& help, int64_t lo, int64_t hi,
                  const char* hint, const char* expected);
  Flag* Find(const std::string& name);
  const Flag* Find(const std::string& name) const;

  std::string command_, description_;
  std::vector<Flag> flags_;
  std::vector<std::string>* positional_ = nullptr;
  std::string positional_label_;
  size_t positional_count_ = SIZE_MAX;  // SIZE_MAX: any number
  std::string positional_what_;
  bool help_ = false;
  bool version_ = false;
};

// Strict number parsing (whole string, finite where it matters).
bool ParseInt64(const std::string& s, int64_t* out);
bool ParseDouble(const std::string& s, double* out);

}  // namespace lf
