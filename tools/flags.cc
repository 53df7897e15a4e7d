#include "flags.h"

#include <cstdio>
#include <optional>
#include <sstream>

#include "util/error.h"
#include "util/parse.h"

namespace stria {
namespace {

std::string Where(const std::string& command, const std::string& name) { return "stria " + command + " --" + name; }

double DoubleOrThrow(const std::string& where, const std::string& text) {
  const std::optional<double> value = ParseDouble(text);
  if (!value) ThrowInputError(where, "'" + text + "' is not a number");
  return *value;
}

int IntOrThrow(const std::string& where, const std::string& text) {
  const std::optional<int> value = ParseInt(text);
  if (!value) ThrowInputError(where, "'" + text + "' is not an integer");
  return *value;
}

std::string ToText(double value) {
  std::ostringstream out;
  out << value;
  return out.str();
}

}  // namespace

FlagParser::FlagParser(std::string command, std::string synopsis)
    : command_(std::move(command)), synopsis_(std::move(synopsis)) {}

void FlagParser::Add(Flag flag) { flags_.push_back(std::move(flag)); }

FlagParser::Flag* FlagParser::Find(const std::string& name) {
  for (Flag& flag : flags_) {
    if (flag.name == name) return &flag;
  }
  return nullptr;
}

void FlagParser::AddString(const std::string& name, std::string* value, const std::string& help) {
  Add({name, help, *value, false, false, false, [value](const std::string& text) { *value = text; }});
}

void FlagParser::AddInt(const std::string& name, int* value, const std::string& help) {
  const std::string where = Where(command_, name);
  Add({name, help, std::to_string(*value), false, false, false,
       [value, where](const std::string& text) { *value = IntOrThrow(where, text); }});
}

void FlagParser::AddDouble(const std::string& name, double* value, const std::string& help) {
  const std::string where = Where(command_, name);
  Add({name, help, ToText(*value), false, false, false,
       [value, where](const std::string& text) { *value = DoubleOrThrow(where, text); }});
}

void FlagParser::AddBool(const std::string& name, bool* value, const std::string& help) {
  const std::string where = Where(command_, name);
  Add({name, help, *value ? "true" : "false", true, false, false, [value, where](const std::string& text) {
         if (text == "true" || text == "1" || text == "yes") {
           *value = true;
         } else if (text == "false" || text == "0" || text == "no") {
           *value = false;
         } else {
           ThrowInputError(where, "'" + text + "' is not true or false");
         }
       }});
}

void FlagParser::AddSize(const std::string& name, int* width, int* height, const std::string& help) {
  const std::string where = Where(command_, name);
  const std::string default_text =
      *width > 0 ? std::to_string(*width) + "x" + std::to_string(*height) : std::string();
  Add({name, help, default_text, false, false, false, [width, height, where](const std::string& text) {
         const size_t x = text.find('x');
         if (x == std::string::npos) ThrowInputError(where, "'" + text + "' is not a size like 1024x768");
         *width = IntOrThrow(where, text.substr(0, x));
         *height = IntOrThrow(where, text.substr(x + 1));
         if (*width <= 0 || *height <= 0) ThrowInputError(where, "'" + text + "' must be positive");
       }});
}

void FlagParser::AddPositional(const std::string& name, std::string* value, const std::string& help,
                               bool required) {
  positionals_.push_back({name, help, required, value});
}

void FlagParser::Require(const std::string& name) {
  Flag* flag = Find(name);
  STRIA_CHECK(flag != nullptr) << name;
  flag->required = true;
}

bool FlagParser::Parse(int argc, char** argv, int first) {
  size_t next_positional = 0;
  for (int i = first; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      std::fputs(Help().c_str(), stdout);
      return false;
    }
    if (arg.size() > 2 && arg.compare(0, 2, "--") == 0) {
      std::string name = arg.substr(2);
      std::string value;
      bool has_value = false;
      const size_t equals = name.find('=');
      if (equals != std::string::npos) {
        value = name.substr(equals + 1);
        name = name.substr(0, equals);
        has_value = true;
      }
      Flag* flag = Find(name);
      if (flag == nullptr) {
        ThrowInputError("stria " + command_, "unknown flag --" + name,
                        "Run 'stria " + command_ + " --help' for the flags it takes");
      }
      if (!has_value) {
        if (flag->is_bool) {
          value = "true";
        } else {
          if (i + 1 >= argc) ThrowInputError(Where(command_, name), "needs a value");
          value = argv[++i];
        }
      }
      flag->set(value);
      flag->seen = true;
      continue;
    }
    if (next_positional >= positionals_.size()) {
      ThrowInputError("stria " + command_, "unexpected argument '" + arg + "'",
                      "Run 'stria " + command_ + " --help'");
    }
    *positionals_[next_positional++].value = arg;
  }
  for (size_t i = next_positional; i < positionals_.size(); ++i) {
    if (positionals_[i].required) {
      ThrowInputError("stria " + command_, "missing argument " + positionals_[i].name,
                      "Run 'stria " + command_ + " --help' for an example");
    }
  }
  for (const Flag& flag : flags_) {
    if (flag.required && !flag.seen) {
      ThrowInputError("stria " + command_, "missing flag --" + flag.name,
                      "Run 'stria " + command_ + " --help' for an example");
    }
  }
  return true;
}

std::string FlagParser::Help() const {
  std::ostringstream out;
  out << synopsis_ << "\n";
  if (!positionals_.empty()) {
    out << "\nArguments:\n";
    for (const Positional& p : positionals_) {
      out << "  " << p.name << (p.required ? "" : " (optional)") << "\n      " << p.help << "\n";
    }
  }
  out << "\nFlags:\n";
  for (const Flag& flag : flags_) {
    out << "  --" << flag.name;
    if (!flag.is_bool) out << " VALUE";
    if (flag.required) {
      out << " (required)";
    } else if (!flag.default_text.empty()) {
      out << " (default " << flag.default_text << ")";
    }
    out << "\n      " << flag.help << "\n";
  }
  out << "  --help\n      Show this text.\n";
  return out.str();
}

}  // namespace stria
