// Command-line flags for the stria subcommands: each command binds only the options it uses.
//   --name value, --name=value, boolean --name / --name=false, sizes as WxH; positional arguments in order.
#pragma once

#include <functional>
#include <string>
#include <vector>

namespace stria {

class FlagParser {
 public:
  // `synopsis` opens the help text: a one-line description and a working example.
  FlagParser(std::string command, std::string synopsis);

  void AddString(const std::string& name, std::string* value, const std::string& help);
  void AddInt(const std::string& name, int* value, const std::string& help);
  void AddDouble(const std::string& name, double* value, const std::string& help);
  void AddBool(const std::string& name, bool* value, const std::string& help);
  // A WxH size ("1024x768").
  void AddSize(const std::string& name, int* width, int* height, const std::string& help);
  void AddPositional(const std::string& name, std::string* value, const std::string& help, bool required = true);

  // Parses argv[first..argc). Returns false when --help was asked for (the help is printed to stdout).
  // Throws InputError for an unknown flag, a malformed value or a missing required argument or flag.
  bool Parse(int argc, char** argv, int first = 1);

  // Marks a flag as required (checked by Parse).
  void Require(const std::string& name);

  std::string Help() const;

 private:
  struct Flag {
    std::string name;
    std::string help;
    std::string default_text;
    bool is_bool = false;
    bool required = false;
    bool seen = false;
    std::function<void(const std::string&)> set;
  };
  struct Positional {
    std::string name;
    std::string help;
    bool required;
    std::string* value;
  };
  Flag* Find(const std::string& name);
  void Add(Flag flag);
  std::string command_;
  std::string synopsis_;
  std::vector<Flag> flags_;
  std::vector<Positional> positionals_;
};

}  // namespace stria
