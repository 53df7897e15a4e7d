#include "util/json_writer.h"

#include <cmath>
#include <cstdio>

#include "util/error.h"

namespace stria {
namespace {

std::string Number(double value) {
  if (!std::isfinite(value)) return "null";
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.9g", value);
  return buffer;
}

}  // namespace

std::string JsonQuote(const std::string& text) {
  std::string out = "\"";
  for (const char c : text) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      case '\r': out += "\\r"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char buffer[8];
          std::snprintf(buffer, sizeof(buffer), "\\u%04x", c);
          out += buffer;
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

void JsonWriter::Separate() {
  if (first_.empty()) return;
  if (!first_.back()) out_ += ",";
  out_ += "\n" + std::string(2 * first_.size(), ' ');
  first_.back() = false;
}

void JsonWriter::Key(const std::string& key) {
  STRIA_CHECK(!first_.empty()) << "a key outside any object";
  Separate();
  out_ += JsonQuote(key) + ": ";
}

JsonWriter& JsonWriter::BeginObject() {
  Separate();
  out_ += "{";
  first_.push_back(true);
  return *this;
}

JsonWriter& JsonWriter::BeginObject(const std::string& key) {
  Key(key);
  out_ += "{";
  first_.push_back(true);
  return *this;
}

JsonWriter& JsonWriter::Close(char bracket) {
  STRIA_CHECK(!first_.empty()) << "nothing to close";
  const bool empty = first_.back();
  first_.pop_back();
  if (!empty) out_ += "\n" + std::string(2 * first_.size(), ' ');
  out_ += bracket;
  return *this;
}

JsonWriter& JsonWriter::EndObject() { return Close('}'); }

JsonWriter& JsonWriter::BeginArray(const std::string& key) {
  Key(key);
  out_ += "[";
  first_.push_back(true);
  return *this;
}

JsonWriter& JsonWriter::EndArray() { return Close(']'); }

JsonWriter& JsonWriter::Add(const std::string& key, double value) {
  Key(key);
  out_ += Number(value);
  return *this;
}

JsonWriter& JsonWriter::Add(const std::string& key, int64_t value) {
  Key(key);
  out_ += std::to_string(value);
  return *this;
}

JsonWriter& JsonWriter::Add(const std::string& key, bool value) {
  Key(key);
  out_ += value ? "true" : "false";
  return *this;
}

JsonWriter& JsonWriter::Add(const std::string& key, const std::string& value) {
  Key(key);
  out_ += JsonQuote(value);
  return *this;
}

JsonWriter& JsonWriter::AddElement(double value) {
  Separate();
  out_ += Number(value);
  return *this;
}

std::string JsonWriter::str() const { return first_.empty() ? out_ + "\n" : out_; }

}  // namespace stria
